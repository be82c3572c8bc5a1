"""The SMC force control law (Eqs. 33, 38) sample by sample, and parameter validation messages."""

import pytest

from cosim.contracts.errors import ParameterError
from lever.control import ControlParams, smc_force_N
from lever.device import DeviceParams
from lever.human import HandParams


def test_one_sample_is_eq33_and_eq38():
    T, mm, D, mmd, bmd = 1e-4, 1.8, 1000.0, 0.5, 2.0
    fr, fh, v, integ = 3.0, 1.0, 0.02, 0.015
    acc_c = (fr - fh) / mmd - bmd / mmd * v  # Eq. 33
    integ_new = integ + acc_c * T
    fm = mm * (acc_c + D * (integ_new - v))  # Eq. 38
    out = smc_force_N(fr, fh, v, integ, mm, D, mmd, bmd, T)
    assert out == pytest.approx((fm, integ_new, acc_c))


def test_steady_state_force_is_reference_plus_disturbance():
    """Against constant forces the loop settles with f_m = f_h + f_dist (x'' = 0) and the
    velocity offset of Eq. 40's G_as: x' = -(f_h + f_dist) / (m_m D) (f_meas = f_r here)."""
    T, mm, D, mmd = 1e-4, 1.8, 1000.0, 0.5
    v, integ = 0.0, 0.0
    fdist, fr = 2.0, 5.0
    for _ in range(20000):
        fm, integ, _ = smc_force_N(fr, fr, v, integ, mm, D, mmd, 0.0, T)
        v += (fm - fr - fdist) / mm * T  # plant: m x'' = f_m - f_h - f_dist, f_h = f_r
    assert fm == pytest.approx(fr + fdist, rel=1e-3)
    assert v == pytest.approx(-(fr + fdist) / (mm * D), rel=1e-3)


@pytest.mark.parametrize(
    "factory,name",
    [
        (lambda: ControlParams(mass_kg=0.0), "mass_kg"),
        (lambda: ControlParams(D_rad_s=-1.0), "D_rad_s"),
        (lambda: ControlParams(desired_mass_kg=0.0), "desired_mass_kg"),
        (lambda: DeviceParams(mass_kg=-1.8), "mass_kg"),
        (lambda: DeviceParams(encoder_resolution_m=0.0), "encoder_resolution_m"),
        (lambda: DeviceParams(force_peak_N=10.0), "force_peak_N"),
        (lambda: DeviceParams(handle_mass_kg=2.0), "handle_mass_kg"),
        (lambda: DeviceParams(plant_substeps=0), "plant_substeps"),
        (lambda: HandParams(0.0, 17.0, 243.0), "mass_kg"),
        (lambda: HandParams(11.6, 17.0, 243.0, coupling="glue"), "coupling"),
    ],
)
def test_invalid_parameters_named(factory, name):
    with pytest.raises(ParameterError, match=name):
        factory()
