"""The seed paper's experiments (section 3, Figures 12-16) on the simulated device, and beyond.

`run_experiment` moves the hand forth and back over the stroke while the device renders one
pattern, as the operator did in the paper, and returns the traces and the force error.
`reproduce(quick)` runs every panel of Figures 12-16 for the three hand sets at 50 and
100 mm/s, the sweep beyond the paper's optimum (D > 1000 rad/s, m_md < 0.5 kg), the effect of
the hand coupling, the handle-mode sensitivity, and the frequency response of the closed loop
against the analytic G_f(s) of Eq. 42. `write_figures` draws the PNGs.

The operator. The hand is the passive arm of lever/human.py driven by an intended position.
Driven by the planned path x_p(t) itself, the soft, lightly damped arms (k_h = 175-300 N/m)
would lag a 10 N pattern by 30-60 mm and overshoot the reversals into the end stops. So the
operator plans his intent with an inverse model of his own arm (an internal model, as in human
motor control): the intent x_i solves k_h x_i + b_h x_i' = m_h a_p + b_h v_p + k_h x_ph - f_h,
with f_h = f_expected - m_md a_p the force he expects from the device and x_ph = x_p - f_h /
k_grip; f_expected is the slowly varying part of the pattern (friction smoothed over the
reversal, -F_c sat(2 v_p / speed); the return force; the graininess' mean). Bumps and grain
ripple are felt, not planned for. The measured force is still the real interaction force. This is the operator pushing harder where he knows the
lever resists; the measured force is still the real interaction force.

Stability criterion (the sweep's `stable`): both
  (1) linear: every pole of the linearised closed loop (lever/analysis.LinearModel) has a
      negative real part, and
  (2) simulated: over the run, the force error's content above 50 Hz (beyond what the patterns
      produce at these speeds) has an rms below 0.5 N, and the motor command is at its limit
      in less than 1 % of the ticks, not counting +-20 ms around end-stop contacts (a hand
      overshooting into a stop saturates the motor without any instability).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from cosim.contracts.messages import Bump, Friction, Graininess, HapticScene, ReturnForce
from lever import kernel as K
from lever.analysis import LinearModel, paper_Gf, simulated_response
from lever.control import ControlParams
from lever.device import DeviceParams, SimLever
from lever.human import HANDS, HandParams, back_and_forth_m
from lever.patterns import return_force_N

# Section 3 parameter list: friction F_c = 10 N, F_s = 10.2 N, b_v = 0, delta_v = 5 mm/s,
# K_vs = 10 N/mm; bump F_b_max = 10 N, p_b = 75 mm, w_b = 4 mm; graininess 10 N, w_g = 4 mm;
# "the general force level was 10 N" (the CRF). Zones and the CRF onset are not given: the
# grain zone is 30-120 mm, the CRF acts beyond mid-stroke (75 mm), so the hand crosses its step.
SCENES: dict[str, HapticScene] = {
    "free": HapticScene(),
    "return": HapticScene(return_force=ReturnForce(force_N=10.0, onset_m=0.075)),
    "friction": HapticScene(friction=Friction()),
    "bump": HapticScene(bumps=(Bump(center_m=0.075, width_m=0.004, max_N=10.0),)),
    "graininess": HapticScene(
        graininess=Graininess(max_N=10.0, width_m=0.004, start_m=0.03, end_m=0.12)
    ),
}

PANELS: list[tuple[str, str, float, float]] = [
    ("12a", "return", 100.0, 1.8),
    ("12b", "return", 1000.0, 1.8),
    ("13a", "friction", 100.0, 1.8),
    ("13b", "friction", 1000.0, 1.8),
    ("14a", "bump", 1000.0, 1.8),
    ("14b", "bump", 1000.0, 0.5),
    ("15a", "graininess", 1000.0, 1.8),
    ("15b", "graininess", 1000.0, 0.5),
    ("16a", "return", 1000.0, 0.5),
    ("16b", "friction", 1000.0, 0.5),
]
"""(figure, pattern, D_rad_s, m_md_kg) of every panel of Figures 12-16."""

LOW_M, HIGH_M = 0.04, 0.11
"""Planned travel of the operator's hand; the lightly damped arms overshoot it by 10-40 mm at
100 mm/s, and the margin keeps them off the end stops in most runs."""
REVERSAL_S = 0.5
"""Duration of each reversal of the planned motion (sinusoidal velocity)."""
HF_CUTOFF_HZ = 50.0
HF_RMS_LIMIT_N = 0.5
SAT_FRACTION_LIMIT = 0.01


def expected_force_N(scene: HapticScene, x_m: float, v_m_s: float, speed_m_s: float) -> float:
    """The slowly varying pattern force the operator expects at his planned position/velocity.

    Friction smoothed over the reversal, the return force, and the graininess' mean (-F_g_max in
    its zone); the bump and the grain ripple are what he feels, not what he plans for.
    """
    f = 0.0
    if scene.friction is not None:
        s = max(-1.0, min(1.0, 2.0 * v_m_s / speed_m_s))
        f -= scene.friction.coulomb_N * s
    g = scene.graininess
    if g is not None:  # the grain mean, -F_g_max, ramped in over two grains at the zone edges
        ramp = 2.0 * g.width_m
        w = min(1.0, max(0.0, (x_m - g.start_m) / ramp), max(0.0, (g.end_m - x_m) / ramp))
        f -= g.max_N * w
    r = scene.return_force
    if r is not None:
        f += return_force_N(x_m, r.force_N, r.onset_m, 0.01)
    return f


def run_experiment(
    pattern: str,
    D_rad_s: float,
    m_md_kg: float,
    hand: HandParams,
    speed_m_s: float,
    duration_s: float,
    device: DeviceParams | None = None,
    seed: int = 0,
    keep_trace: bool = False,
) -> dict[str, Any]:
    """One forth-and-back run with one pattern; metrics over the run after the first 0.5 s."""
    device = device or DeviceParams()
    control = ControlParams(D_rad_s=D_rad_s, desired_mass_kg=m_md_kg)
    scene = SCENES[pattern]
    lev = SimLever(device, control, hand, seed=seed, position0_m=LOW_M)
    chunk = 100
    T = device.control_period_s
    n_chunks = round(duration_s / (chunk * T))
    tr = np.zeros((n_chunks * chunk, K.TRACE_COLS))
    mh, bh, kh = hand.mass_kg, hand.damping_N_s_m, max(hand.stiffness_N_m, 1e-9)
    k_grip = hand.grip_stiffness_N_m if hand.coupling == "grip" else math.inf
    dt = chunk * T
    x_i = LOW_M
    v_prev = 0.0
    for c in range(n_chunks):
        t_end = (c + 1) * dt
        x_p, v_p = back_and_forth_m(t_end, LOW_M, HIGH_M, speed_m_s, REVERSAL_S)
        a_p = (v_p - v_prev) / dt
        v_prev = v_p
        # the force the hand expects from the device: the pattern minus the apparent inertia
        f_h = expected_force_N(scene, x_p, v_p, speed_m_s) - m_md_kg * a_p
        x_ph = x_p - f_h / k_grip  # where the hand must be for the handle to be at x_p
        # arm inverse model: k_h x_i + b_h x_i' = m_h a + b_h v + k_h x_ph - f_h
        target = x_ph + (mh * a_p + bh * v_p - f_h) / kh
        x_i = target + (x_i - target) * math.exp(-kh * dt / bh) if bh > 0 else target
        lev.set_scene(scene)
        lev.advance(chunk, x_i, tr[c * chunk : (c + 1) * chunk])
    skip = round(0.5 / T)
    err = tr[skip:, K.TR_FREF] - tr[skip:, K.TR_FMEAS]
    rms = float(np.sqrt(np.mean(err**2)))
    peak = float(np.max(np.abs(err)))
    hf = _highpass_rms(err, T, HF_CUTOFF_HZ)
    x1 = tr[skip:, K.TR_X1]
    at_stop = (x1 < 0.0) | (x1 > device.stroke_m)
    near_stop = np.convolve(at_stop, np.ones(401), mode="same") > 0  # +-20 ms around contact
    saturated = np.abs(tr[skip:, K.TR_FCMD]) >= device.force_peak_N * 0.999
    sat = float(np.mean(saturated & ~near_stop))
    out: dict[str, Any] = {
        "rms_error_N": round(rms, 4),
        "peak_error_N": round(peak, 3),
        "hf_error_rms_N": round(hf, 4),
        "saturated_fraction": round(sat, 4),
        "end_stop_fraction": round(float(np.mean(at_stop)), 4),
        "sim_stable": bool(hf < HF_RMS_LIMIT_N and sat < SAT_FRACTION_LIMIT),
    }
    if keep_trace:
        out["trace"] = tr
    return out


def _highpass_rms(x: np.ndarray, T: float, cutoff_Hz: float) -> float:
    """Rms of the part of x above cutoff_Hz (FFT brick-wall, on the mean-removed signal)."""
    x = x - np.mean(x)
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), T)
    X[f < cutoff_Hz] = 0.0
    y = np.fft.irfft(X, len(x))
    return float(np.sqrt(np.mean(y**2)))


def linear_stable(device: DeviceParams, D_rad_s: float, m_md_kg: float, hand: HandParams) -> bool:
    lm = LinearModel(device, ControlParams(D_rad_s=D_rad_s, desired_mass_kg=m_md_kg), hand)
    return lm.max_real_pole() < 0.0


def reproduce(quick: bool = False, device: DeviceParams | None = None) -> dict[str, Any]:
    """Every figure of section 3 and the studies beyond it, as one JSON-able dict."""
    device = device or DeviceParams()
    duration = 3.0 if quick else 8.0
    humans = ["a", "b", "c"]
    speeds = [0.05] if quick else [0.05, 0.10]
    panels = []
    for fig, pattern, D, mmd in PANELS:
        for human in humans:
            for speed in speeds:
                r = run_experiment(pattern, D, mmd, HANDS[human], speed, duration, device)
                panels.append(
                    {
                        "figure": fig,
                        "pattern": pattern,
                        "D_rad_s": D,
                        "m_md_kg": mmd,
                        "speed_m_s": speed,
                        "human": human,
                        "rms_error_N": r["rms_error_N"],
                        "peak_error_N": r["peak_error_N"],
                        "stable": r["sim_stable"] and linear_stable(device, D, mmd, HANDS[human]),
                    }
                )
    sweep = []
    Ds = [1000.0, 2000.0] if quick else [1000.0, 1500.0, 2000.0, 3000.0]
    mmds = [0.5, 0.25] if quick else [0.5, 0.4, 0.3, 0.2]
    for human in humans:
        for D in Ds:
            for mmd in mmds:
                r = run_experiment(
                    "friction", D, mmd, HANDS[human], 0.05, min(duration, 3.0), device
                )
                lin = linear_stable(device, D, mmd, HANDS[human])
                sweep.append(
                    {
                        "D_rad_s": D,
                        "m_md_kg": mmd,
                        "human": human,
                        "stable": bool(lin and r["sim_stable"]),
                        "linear_stable": lin,
                        "rms_error_N": r["rms_error_N"],
                        "hf_error_rms_N": r["hf_error_rms_N"],
                    }
                )
    coupling = []
    grips: list[float | None] = [None, 3000.0, 10_000.0, 30_000.0]
    for human in humans:
        for k_grip in grips:
            hand = (
                HANDS[human].with_coupling("rigid")
                if k_grip is None
                else replace(HANDS[human], coupling="grip", grip_stiffness_N_m=k_grip)
            )
            for pattern in ("friction", "graininess"):
                for D, mmd in ((100.0, 1.8), (1000.0, 1.8), (1000.0, 0.5)):
                    r = run_experiment(pattern, D, mmd, hand, 0.05, min(duration, 3.0), device)
                    lin = linear_stable(device, D, mmd, hand)
                    coupling.append(
                        {
                            "human": human,
                            "coupling": hand.coupling,
                            "grip_stiffness_N_m": k_grip,
                            "pattern": pattern,
                            "D_rad_s": D,
                            "m_md_kg": mmd,
                            "stable": bool(lin and r["sim_stable"]),
                            "rms_error_N": r["rms_error_N"],
                        }
                    )
    return {
        "device": {
            "handle_mass_kg": device.handle_mass_kg,
            "handle_stiffness_N_m": device.handle_stiffness_N_m,
            "hand_coupling_default": HANDS["a"].coupling,
        },
        "panels": panels,
        "sweep": sweep,
        "coupling": coupling,
        "handle_sensitivity": handle_sensitivity(device, quick),
        "transfer_function": transfer_function(device, quick),
    }


def handle_sensitivity(device: DeviceParams, quick: bool = False) -> list[dict[str, Any]]:
    """Lowest linearly stable m_md at D = 1000 rad/s vs the two unknown handle figures (hand a)."""
    out = []
    mmds = [1.8, 1.2, 1.0, 0.8, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05]
    masses = [0.05, 0.10, 0.15]
    stiffs = [2e5, 5e5, 1e6] if quick else [1e5, 2e5, 5e5, 1e6, 2e6]
    for m2 in masses:
        for ks in stiffs:
            dev = replace(device, handle_mass_kg=m2, handle_stiffness_N_m=ks)
            lowest = None
            for mmd in mmds:
                if linear_stable(dev, 1000.0, mmd, HANDS["a"]):
                    lowest = mmd
                else:
                    break
            out.append(
                {"handle_mass_kg": m2, "handle_stiffness_N_m": ks, "min_stable_m_md_kg": lowest}
            )
    return out


TF_CONTROL = ControlParams(D_rad_s=1000.0, desired_mass_kg=1.8)
TF_HAND = "a"


def tf_device(device: DeviceParams) -> DeviceParams:
    """The device in its linear regime: no Coulomb friction/stiction (the only hard nonlinearity
    a small sine meets), everything else as built."""
    return replace(device, coulomb_N=0.0, stiction_N=0.0)


def transfer_function(device: DeviceParams, quick: bool = False) -> dict[str, Any]:
    """|G_f| and phase: Eq. 42 (paper), the linearised device, and the simulated kernel.

    Rigid hand (the paper's assumption f_h = Z_h x), hand set (a), D = 1000, m_md = 1.8.
    """
    hand = HANDS[TF_HAND].with_coupling("rigid")
    dev = tf_device(device)
    freqs = (
        np.array([0.5, 2.0, 8.0, 30.0])
        if quick
        else np.array([0.5, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0, 60.0, 120.0])
    )
    sim = simulated_response(freqs, dev, TF_CONTROL, hand)["hand"]
    fine = np.geomspace(0.1, 300.0, 200)
    s = 2j * np.pi * fine
    paper = paper_Gf(s, TF_CONTROL, hand)
    lin = LinearModel(dev, TF_CONTROL, hand).response(fine, "hand")

    def mag_phase(z: np.ndarray) -> tuple[list[float], list[float]]:
        return (
            [round(float(v), 5) for v in np.abs(z)],
            [round(float(v), 3) for v in np.degrees(np.unwrap(np.angle(z)))],
        )

    m_p, ph_p = mag_phase(paper)
    m_l, ph_l = mag_phase(lin)
    m_s, ph_s = mag_phase(sim)
    return {
        "human": TF_HAND,
        "coupling": "rigid",
        "D_rad_s": TF_CONTROL.D_rad_s,
        "m_md_kg": TF_CONTROL.desired_mass_kg,
        "freq_Hz": [round(float(f), 4) for f in fine],
        "paper_mag": m_p,
        "paper_phase_deg": ph_p,
        "linear_mag": m_l,
        "linear_phase_deg": ph_l,
        "sim_freq_Hz": [float(f) for f in freqs],
        "sim_mag": m_s,
        "sim_phase_deg": ph_s,
    }


# ---- figures ---------------------------------------------------------------------------------
def write_figures(out_dir: str, quick: bool = False, result: dict | None = None) -> list[str]:
    """Figures 12-16 (hand a, 50 mm/s) as PNGs, plus the transfer-function plot; returns paths."""
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    device = DeviceParams()
    duration = 3.0 if quick else 8.0
    paths = []
    for fig_no in ("12", "13", "14", "15", "16"):
        panels = [p for p in PANELS if p[0].startswith(fig_no)]
        fig, axes = plt.subplots(3, 2, figsize=(12, 7), sharex=True)
        for col, (name, pattern, D, mmd) in enumerate(panels):
            r = run_experiment(pattern, D, mmd, HANDS["a"], 0.05, duration, device, keep_trace=True)
            tr = r["trace"][::10]
            t = tr[:, K.TR_T]
            ax = axes[0, col]
            ax.plot(t, tr[:, K.TR_V] * 1000.0, color="tab:blue", lw=0.8)
            ax.set_ylabel("velocity (mm/s)")
            ax.set_title(f"Fig. {name}: {pattern}, D = {D:g} rad/s, m_md = {mmd:g} kg")
            ax = axes[1, col]
            ax.plot(t, tr[:, K.TR_FREF], color="tab:green", lw=0.8, label="reference")
            ax.plot(t, tr[:, K.TR_FMEAS], color="tab:pink", lw=0.6, label="measured")
            ax.set_ylabel("force (N)")
            ax.legend(loc="upper right", fontsize=7)
            ax = axes[2, col]
            if fig_no == "16":
                ax.plot(t, tr[:, K.TR_FCMD], color="tab:red", lw=0.6)
                ax.set_ylabel("motor force (N)")
            else:
                ax.plot(t, tr[:, K.TR_FREF] - tr[:, K.TR_FMEAS], color="tab:pink", lw=0.6)
                ax.set_ylabel("force error (N)")
            ax.set_xlabel("time (s)")
            ax.text(
                0.01,
                0.95,
                f"rms error {r['rms_error_N']:.3f} N, peak {r['peak_error_N']:.2f} N",
                transform=ax.transAxes,
                fontsize=7,
                va="top",
            )
        fig.suptitle(
            f"Simulated device, hand (a), grip coupling, 50 mm/s (seed paper Fig. {fig_no})"
        )
        fig.tight_layout()
        path = os.path.join(out_dir, f"fig{fig_no}.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    tf = (result or {}).get("transfer_function") or transfer_function(device, quick)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    a1.loglog(tf["freq_Hz"], tf["paper_mag"], "k-", label="Eq. 42 (paper, ideal)")
    a1.loglog(tf["freq_Hz"], tf["linear_mag"], "b--", label="linearised device (parasitics)")
    a1.loglog(tf["sim_freq_Hz"], tf["sim_mag"], "ro", label="simulated kernel")
    a1.set_ylabel("|F_h / F_r|")
    a1.legend(fontsize=8)
    a1.set_title(
        f"Closed loop G_f: hand ({tf['human']}) rigid, D = {tf['D_rad_s']:g} rad/s, "
        f"m_md = {tf['m_md_kg']:g} kg"
    )
    a2.semilogx(tf["freq_Hz"], tf["paper_phase_deg"], "k-")
    a2.semilogx(tf["freq_Hz"], tf["linear_phase_deg"], "b--")
    a2.semilogx(tf["sim_freq_Hz"], tf["sim_phase_deg"], "ro")
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    fig.tight_layout()
    path = os.path.join(out_dir, "transfer_function.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    paths.append(path)
    return paths
