"""The bounds of every value of a haptic scene (docs/lever-protocol.md, "Bounds of a scene").

A scene with any value outside its bounds is rejected whole by a device: it is not a scene
and does not feed the scene watchdog. The bounds are wide (tens to thousands of times the
values the cue logic sends) but finite, so that nothing a valid scene asks for can overflow a
device's arithmetic: with at most `MAX_BUMPS_BOUND` bumps every sum of pattern forces stays
below 1e5 N, and a grain or bump width of at least `WIDTH_RANGE_M[0]` over positions within
`POSITION_RANGE_M` gives at most 2e5 grains (a float64 and a float32 both hold that exactly).
Without them a device that follows only "width > 0" and "force >= 0" was crashed by a grain
width of 1e-320 m (the zone's grain count overflows to infinity), and three bumps of 1.7e308 N
sum to infinity.

The values, with what they are wide of:
  forces (F_c, F_s, F_b_max, F_g_max, F_crf): 0 to 10,000 N (the paper's levels: 10 N; the
      protocol's largest `force_limit_N`: 500 N; the checker asks 3 x the limit);
  viscous b_v: 0 to 10,000 N s/m (at the protocol's 5 m/s: 50 kN, still finite);
  spring K_vs: above 0 to 1e7 N/m (the paper: 1e4 N/m, 10 N/mm);
  stuck band delta_v: 1e-5 to 10 m/s (the paper: 5 mm/s);
  widths w_b, w_g: 1e-4 to 10 m (0.1 mm to 10 m; the paper: 4 mm);
  positions (bump centre, grain start and end, return-force onset): -10 to 10 m (a stroke is
      at most 1 m; a border beyond the stroke is legal and means "not reached").
"""

from __future__ import annotations

from cosim.contracts.messages import HapticScene

FORCE_RANGE_N = (0.0, 1e4)
VISCOUS_RANGE_N_S_M = (0.0, 1e4)
SPRING_RANGE_N_M = (0.0, 1e7)
"""Exclusive at 0: a stuck state needs a spring."""
STUCK_BAND_RANGE_M_S = (1e-5, 10.0)
WIDTH_RANGE_M = (1e-4, 10.0)
POSITION_RANGE_M = (-10.0, 10.0)
MAX_BUMPS_BOUND = 8
"""No device renders more bumps than this (its own `max_bumps` may be lower)."""


def _within(name: str, value: float, lo: float, hi: float, unit: str, lo_open: bool = False) -> str:
    ok = (lo < value if lo_open else lo <= value) and value <= hi
    if ok:
        return ""
    left = "(" if lo_open else "["
    return f"{name}={value!r} outside {left}{lo:g}, {hi:g}] {unit}"


def bound_problems(scene: HapticScene) -> list[str]:
    """Every value of `scene` outside its bounds, as "field=value outside [lo, hi] unit"
    (empty: the scene is within bounds). NaN is outside every bound."""
    out: list[str] = []

    def check(name: str, value: float, rng: tuple[float, float], unit: str, lo_open=False):
        why = _within(name, value, rng[0], rng[1], unit, lo_open)
        if why:
            out.append(why)

    f = scene.friction
    if f is not None:
        check("friction.coulomb_N", f.coulomb_N, FORCE_RANGE_N, "N")
        check("friction.stiction_N", f.stiction_N, FORCE_RANGE_N, "N")
        check("friction.viscous_N_s_m", f.viscous_N_s_m, VISCOUS_RANGE_N_S_M, "N s/m")
        check("friction.stuck_band_m_s", f.stuck_band_m_s, STUCK_BAND_RANGE_M_S, "m/s")
        check("friction.spring_N_m", f.spring_N_m, SPRING_RANGE_N_M, "N/m", lo_open=True)
    if len(scene.bumps) > MAX_BUMPS_BOUND:
        out.append(f"{len(scene.bumps)} bumps, at most {MAX_BUMPS_BOUND}")
    for i, b in enumerate(scene.bumps):
        check(f"bumps[{i}].center_m", b.center_m, POSITION_RANGE_M, "m")
        check(f"bumps[{i}].width_m", b.width_m, WIDTH_RANGE_M, "m")
        check(f"bumps[{i}].max_N", b.max_N, FORCE_RANGE_N, "N")
    g = scene.graininess
    if g is not None:
        check("graininess.max_N", g.max_N, FORCE_RANGE_N, "N")
        check("graininess.width_m", g.width_m, WIDTH_RANGE_M, "m")
        check("graininess.start_m", g.start_m, POSITION_RANGE_M, "m")
        check("graininess.end_m", g.end_m, POSITION_RANGE_M, "m")
        if not g.end_m >= g.start_m:
            out.append(f"graininess.end_m={g.end_m!r} below start_m={g.start_m!r}")
    r = scene.return_force
    if r is not None:
        check("return_force.force_N", r.force_N, FORCE_RANGE_N, "N")
        check("return_force.onset_m", r.onset_m, POSITION_RANGE_M, "m")
    return out
