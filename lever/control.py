"""The chattering-free SMC impedance force control of the seed paper (section 2.4, Eqs. 33, 38).

Control acceleration (Eq. 33), from the desired impedance Z_md = m_md s^2 + b_md s (Eq. 21):

    x''_c = (f_r - f_h) / m_md - k_v x',     k_v = b_md / m_md

Force control (Eq. 38), the robustifying term integrating the auxiliary sliding variable
sigma_a = x'' - x''_c (Eq. 32) without an acceleration measurement:

    f_m = m_m [ x''_c + D ( integral(x''_c dt) - x' ) ]

`smc_force_N` is one sample of it, written as plain scalar code so the kernel (lever/kernel.py)
inlines the same function the tests call. The integral is the forward sum of x''_c over the
control period (the DSP's accumulator); anti-windup on motor saturation is the kernel's.
"""

from __future__ import annotations

from dataclasses import dataclass

from cosim.contracts.errors import require
from cosim.contracts.jit import njit


@dataclass(frozen=True, slots=True)
class ControlParams:
    """Gains of the force control (seed paper, Table 1; defaults: the optimum of Figure 16)."""

    mass_kg: float = 1.8
    """m_m: nominal mass of the moving part used by the control (Table 1: 1.8 kg, from CAD)."""
    D_rad_s: float = 1000.0
    """D: robustifying gain of the inner loop (Table 1: 100-1000; optimum 1000 rad/s)."""
    desired_mass_kg: float = 0.5
    """m_md: desired (apparent) mass (Table 1: 1.8-0.5; optimum 0.5 kg)."""
    desired_damping_N_s_m: float = 0.0
    """b_md: desired damping (Table 1: 0, so no damping is added to the force feedback)."""

    def __post_init__(self) -> None:
        require(self.mass_kg > 0, "mass_kg", self.mass_kg, "> 0 (nominal mass m_m)")
        require(self.D_rad_s > 0, "D_rad_s", self.D_rad_s, "> 0 (robustifying gain D)")
        require(
            self.desired_mass_kg > 0,
            "desired_mass_kg",
            self.desired_mass_kg,
            "> 0 (desired mass m_md)",
        )
        require(
            self.desired_damping_N_s_m >= 0,
            "desired_damping_N_s_m",
            self.desired_damping_N_s_m,
            ">= 0 (desired damping b_md)",
        )

    @property
    def k_v_1_s(self) -> float:
        """Velocity feedback gain k_v = b_md / m_md (Eq. 33)."""
        return self.desired_damping_N_s_m / self.desired_mass_kg


@njit(cache=True)
def smc_force_N(
    f_ref_N: float,
    f_meas_N: float,
    v_m_s: float,
    integral_m_s: float,
    mass_kg: float,
    D_rad_s: float,
    desired_mass_kg: float,
    desired_damping_N_s_m: float,
    T_s: float,
) -> tuple[float, float, float]:
    """One control sample of Eqs. 33 and 38.

    Returns (f_m, integral(x''_c dt) after this sample, x''_c). `integral_m_s` is the running
    integral of the control acceleration (a velocity); f_m is the unclamped motor force.
    """
    acc_c = (f_ref_N - f_meas_N) / desired_mass_kg - desired_damping_N_s_m / desired_mass_kg * v_m_s
    integral_m_s = integral_m_s + acc_c * T_s
    f_m = mass_kg * (acc_c + D_rad_s * (integral_m_s - v_m_s))
    return f_m, integral_m_s, acc_c
