"""The haptic patterns of the seed paper (Hace 2019, section 2.3) as pure scalar functions.

Each pattern is a function of the measured position `x_m`, the estimated velocity `v_m_s` and,
for friction only, its own small state (stuck flag and stuck position), passed in and returned.
They are compiled with numba and called from the 10 kHz kernel (lever/kernel.py); the tests
call the very same compiled functions.

Sign convention. Every function returns the force reference `f_r` of the force control: the
force the handle should exert ON THE HAND, + towards full power (the convention of
cosim/contracts/messages.py and of f_h in the paper's Eq. 10, where m_m x'' = f_m - f_h). The paper writes
its pattern laws as the resistance the pilot feels (Eq. 2 gives F_f = +F_c for v > delta_v; Eq. 8
gives F_b = +F_b_max at x = p_b - w_b, the slope resisting the climb): the force on the hand is
minus that. So here the bump gives -F_b_max at p_b - w_b and +F_b_max at p_b + w_b (the paper's
"F_b = +-F_b_max at p_b -+ w_b", read as a resistance), friction gives -F_c for v > delta_v, and
graininess and the return force are <= 0 (towards idle).

Magnitudes (`*_N` arguments) are >= 0; the kernel ramps them at a bounded rate when the scene
changes (lever/kernel.py), so the functions themselves are memory-less in their levels.
"""

from __future__ import annotations

import math

from cosim.contracts.jit import njit


@njit(cache=True)
def friction_force_N(
    x_m: float,
    v_m_s: float,
    stuck: float,
    anchor_m: float,
    coulomb_N: float,
    stiction_N: float,
    viscous_N_s_m: float,
    band_m_s: float,
    spring_N_m: float,
) -> tuple[float, float, float]:
    """Karnopp friction with viscous term and a virtual spring in the stuck state (Eqs. 2-3).

    Returns (f_r, stuck, anchor_m). The state is the stuck flag and the anchor of the virtual
    spring K_vs; the spring force F_vs = -K_vs (x - anchor) stands in for the applied force F_a
    of Eq. 2 (F_a ~ F_vs), so no applied-force measurement is needed.

    - Sliding (|v| > delta_v): f_r = -(F_c sgn v + b_v v); it never drives the lever. The anchor
      is dragged F_c / K_vs behind the lever.
    - Entering the stuck state: the first sample with |v| <= delta_v. The spring is attached at
      the paper's stuck position x_stuck = x, preloaded with the friction the hand was pushing
      against (anchor = x_stuck -+ F_c / K_vs, 0.1 mm at 10 N and 10 N/mm): in Eq. 2 the stuck
      friction *is* the applied force, and at the instant of sticking that is the sliding
      friction. Without the preload the reference steps from F_c to 0 at every stick.
    - Stuck: f_r = F_vs, limited to +-F_s; if the hand stretches the spring past F_s / K_vs the
      anchor is dragged along and the force stays at F_s, which is Eq. 2's max/min(F_s, F_a).
    - Break-away: Eq. 2 leaves the stuck state when the applied force exceeds F_s. With F_a ~
      F_vs that is: the spring is at its limit F_s, opposing the motion, and |v| > delta_v. A
      velocity above the band alone (the rendered spring ringing with the hand's mass) does not
      break away: that would step the force by up to F_s + F_c and excite the device's handle
      mode (docs/lever.md).
    """
    f = -spring_N_m * (x_m - anchor_m)
    if stuck == 0.0:
        if abs(v_m_s) > band_m_s:
            if v_m_s > 0.0:
                anchor_m = x_m - coulomb_N / spring_N_m
                return -(coulomb_N + viscous_N_s_m * v_m_s), stuck, anchor_m
            anchor_m = x_m + coulomb_N / spring_N_m
            return coulomb_N - viscous_N_s_m * v_m_s, stuck, anchor_m
        stuck = 1.0  # sticks: the preloaded spring holds the force (continuous)
    if f >= stiction_N:
        f = stiction_N
        anchor_m = x_m + stiction_N / spring_N_m
    elif f <= -stiction_N:
        f = -stiction_N
        anchor_m = x_m - stiction_N / spring_N_m
    if abs(v_m_s) > band_m_s and abs(f) >= stiction_N and f * v_m_s < 0.0:
        stuck = 0.0  # break-away: sliding from the next sample on (|F_s - F_c| step only)
        if v_m_s > 0.0:
            anchor_m = x_m - coulomb_N / spring_N_m
            return -(coulomb_N + viscous_N_s_m * v_m_s), stuck, anchor_m
        anchor_m = x_m + coulomb_N / spring_N_m
        return coulomb_N - viscous_N_s_m * v_m_s, stuck, anchor_m
    return f, stuck, anchor_m


@njit(cache=True)
def bump_force_N(x_m: float, center_m: float, width_m: float, max_N: float) -> float:
    """Gaussian bump by the lateral force field (Eqs. 4-8), as the force on the hand.

    f_r = +F_b_max u exp((1 - u^2) / 2), u = (x - p_b) / w_b: zero at the peak, -F_b_max at
    p_b - w_b (pushing back while the hand climbs), +F_b_max at p_b + w_b (pushing it down the far
    side). Beyond 8 widths the force (< 1e-12 F_b_max) is returned as exactly 0.
    """
    u = (x_m - center_m) / width_m
    if u > 8.0 or u < -8.0:
        return 0.0
    return max_N * u * math.exp(0.5 * (1.0 - u * u))


@njit(cache=True)
def graininess_force_N(
    x_m: float, max_N: float, width_m: float, start_m: float, end_m: float
) -> float:
    """Biased sinusoidal grain (Eq. 9): a force towards idle that never pulls towards power.

    f_r = -F_g_max (1 - cos(2 pi (x - start) / w_g)): the paper's F_g_max (1 + sin(2 pi x / w_g)),
    a pure function of position, shifted by a quarter grain so that it is 0 at the zone start,
    and, like the paper's, biased so that it never changes sign (0..2 F_g_max): it resists the
    hand moving towards full power and never pulls it there. The zone is rounded down to whole
    grains, so the force is continuous at both zone edges.
    """
    if x_m < start_m or width_m <= 0.0:
        return 0.0
    n_grains = math.floor((end_m - start_m) / width_m)
    if x_m > start_m + n_grains * width_m:
        return 0.0
    return -max_N * (1.0 - math.cos(2.0 * math.pi * (x_m - start_m) / width_m))


@njit(cache=True)
def return_force_N(x_m: float, force_N: float, onset_m: float, onset_width_m: float) -> float:
    """Constant return force (section 2.3.4): -F_crf (towards idle) for x >= onset_m.

    Below the onset it rises linearly over `onset_width_m` (x from onset - width to onset), so
    crossing the onset is not a force step; onset_m <= 0 means the whole stroke.
    """
    if x_m >= onset_m:
        return -force_N
    if onset_width_m <= 0.0 or x_m <= onset_m - onset_width_m:
        return 0.0
    return -force_N * (x_m - (onset_m - onset_width_m)) / onset_width_m
