"""The 10 kHz lever loop: sensors, patterns, SMC force control and the plant, compiled once.

`run_ticks(s, p, rng, n, intent0_m, intent1_m, trace)` advances the simulated device by `n`
control periods. Plain scalar code compiled by numba (`cache=True`): no I/O, no clock, no
allocation; all state lives in the float64 array `s`, all parameters in the float64 array `p`
(their indices: the tables of lever/kernel_layout.py, written out as lever/kernel_index.py;
lever/device.py fills them from the parameter dataclasses and the scene), the noise
generator's state in the uint64 array `rng`. `trace` is an (m, TRACE_COLS) array: when
m >= n the tick values are written to it (for the experiments and tests), else ignored.

One control period T (0.1 ms):
  1. sample the sensors at t_k: encoder count (0.1 um), force through the 200 Hz prefilter, noise
     and the 12-bit ADC; MT velocity from the encoder edges and the 1 ms first-order filter;
  2. the patterns (lever/patterns.py) give the force reference f_r; scene levels are ramped at a
     bounded rate; the scene watchdog fades them to neutral when the scene stops coming;
  3. the SMC law (lever/control.py) gives the motor force command, clamped to the motor limit
     (peak; folded back to continuous when the amplifier's I^2 t budget (F_peak^2 - F_cont^2)
     t_peak is spent, until half of it has recovered), anti-windup, safety checks;
  4. the command computed at t_k is applied at t_{k+1} and held for T (one-sample delay + ZOH),
     so during [t_k, t_{k+1}) the amplifier gets the command of t_{k-1};
  5. the plant is integrated over [t_k, t_{k+1}) in `nsub` substeps (semi-implicit Euler):
     current loop lag, carriage (forcer) mass with Coulomb/viscous friction and end stops,
     handle/sensor compliance, handle mass, hand (rigid or through the grip), gravity.
"""

from __future__ import annotations

import hashlib
import math
import os
import time

import numpy as np

from cosim.contracts.jit import njit
from lever import faults as F
from lever.control import smc_force_N
from lever.kernel_index import *  # noqa: F403 - the flat index names (K.P_T ...), generated
from lever.kernel_index import MAX_BUMPS, N_P, N_S, TR, TRACE_COLS, P, S
from lever.patterns import bump_force_N, friction_force_N, graininess_force_N, return_force_N


def _inlined_sources_sha256() -> str:
    """sha256 of this file and of the modules the kernel inlines (its index constants,
    patterns, control, faults).

    numba's on-disk cache checks only this file (its contents in numba 0.68, its timestamp and
    size in older releases); the digest goes into the cache key
    instead (a closure cell of `run_ticks`, which numba hashes with the bytecode), so an edit of
    any inlined module compiles afresh and nothing is deleted at import."""
    here = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha256()
    for name in ("kernel.py", "kernel_index.py", "patterns.py", "control.py", "faults.py"):
        with open(os.path.join(here, name), "rb") as f:
            h.update(f.read())
    return h.hexdigest()


EMPTY_TRACE = np.zeros((0, TRACE_COLS))


def new_arrays(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zeroed state and parameter arrays and a seeded noise generator state."""
    rng = np.zeros(1, dtype=np.uint64)
    # splitmix64 of the seed, so that nearby seeds give unrelated streams (never 0)
    z = (int(seed) + 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z ^= z >> 31
    rng[0] = z or 1
    return np.zeros(N_S), np.zeros(N_P), rng


@njit(cache=True, inline="always")
def _gauss(rng: np.ndarray) -> float:
    """Approximately standard normal: Irwin-Hall sum of four 16-bit uniforms of one xorshift64*."""
    x = rng[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng[0] = x
    r = x * np.uint64(2685821657736338717)
    m = np.uint64(0xFFFF)
    u = (
        float(r >> np.uint64(48))
        + float((r >> np.uint64(32)) & m)
        + float((r >> np.uint64(16)) & m)
        + float(r & m)
    )
    return (u / 65536.0 - 2.0) * 1.7320508075688772


@njit(cache=True, inline="always")
def _ramp(level: float, target: float, step: float) -> float:
    d = target - level
    if d > step:
        return level + step
    if d < -step:
        return level - step
    return target


def _build_run_ticks(inlined_key: int):
    """The compiled kernel, its cache keyed by `inlined_key` (see `_inlined_sources_sha256`)."""

    @njit(cache=True)
    def run_ticks(
        s: np.ndarray,
        p: np.ndarray,
        rng: np.ndarray,
        n: int,
        intent0_m: float,
        intent1_m: float,
        trace: np.ndarray,
    ) -> None:
        """Advance the device by `n` control periods (see the module docstring)."""
        _ = inlined_key  # a closure cell: numba hashes its value into the cache key
        T = p[P.T]
        nsub = int(p[P.NSUB])
        dt = T / nsub
        m1 = p[P.M1]
        m2 = p[P.M2]
        ks = p[P.KS]
        bs = p[P.BS]
        fc_mech = p[P.FC_MECH]
        fs_mech = p[P.FS_MECH]
        bv_mech = p[P.BV_MECH]
        mech_stick = fc_mech > 0.0 or fs_mech > 0.0
        g1 = p[P.G1]
        g2 = p[P.G2]
        stroke = p[P.STROKE]
        kstop = p[P.KSTOP]
        bstop = p[P.BSTOP]
        a_cur = p[P.ALPHA_CUR]
        f_peak = p[P.F_PEAK]
        f_cont = p[P.F_CONT]
        i2t_max = p[P.I2T_MAX]
        q = p[P.ENC_Q]
        a_pf = p[P.ALPHA_PF]
        lsb = p[P.ADC_LSB]
        adc_min = p[P.ADC_MIN]
        adc_max = p[P.ADC_MAX]
        noise = p[P.NOISE]
        a_v = p[P.ALPHA_V]
        mm = p[P.MM]
        D = p[P.D]
        mmd = p[P.MMD]
        bmd = p[P.BMD]
        mh = p[P.MH]
        bh = p[P.BH]
        kh = p[P.KH]
        rigid = p[P.RIGID] != 0.0
        kg = p[P.KG]
        bg = p[P.BG]
        m2h = m2 + mh
        inv_m1 = 1.0 / m1
        inv_m2 = 1.0 / m2
        inv_mh = 1.0 / mh
        inv_m2h = 1.0 / m2h
        inv_q = 1.0 / q
        inv_lsb = 1.0 / lsb
        dv = p[P.DV]
        kvs = p[P.KVS]
        gr_w = p[P.GR_W]
        gr_start = p[P.GR_START]
        gr_end = p[P.GR_END]
        ret_onset = p[P.RET_ONSET]
        ret_w = p[P.RET_W]
        ramp = p[P.RAMP] * T
        ramp_bv = p[P.RAMP_BV] * T
        timeout = p[P.TIMEOUT]
        watchdog = p[P.WATCHDOG] != 0.0
        exc_amp = p[P.EXC_AMP]
        exc_w = p[P.EXC_W]
        inj_f = p[P.INJ_FORCE]
        inj_x = p[P.INJ_POS]
        write_trace = trace.shape[0] >= n

        tick = s[S.TICK]
        x1 = s[S.X1]
        v1 = s[S.V1]
        x2 = s[S.X2]
        v2 = s[S.V2]
        xh = s[S.XH]
        vh = s[S.VH]
        fcur = s[S.FCUR]
        ypf = s[S.YPF]
        mstuck = s[S.MSTUCK] != 0.0
        enc = s[S.ENC]
        t_edge = s[S.T_EDGE]
        ref_enc = s[S.REF_ENC]
        ref_t = s[S.REF_T]
        vmt = s[S.VMT]
        vf = s[S.VF]
        f_cmd_prev = s[S.FCMD]
        integ = s[S.INTEG]
        i2t = s[S.I2T]
        fold = s[S.FOLD] != 0.0
        latched = np.int64(s[S.FAULTS]) & F.LATCHED
        seen = np.int64(s[S.FAULTS_SEEN])
        pstuck = s[S.PSTUCK]
        pxstuck = s[S.PXSTUCK]
        lv_fc = s[S.FC]
        lv_fs = s[S.FS]
        lv_bv = s[S.BVF]
        lv_b = s[S.BUMP : S.BUMP + MAX_BUMPS]  # the bump levels, a view: updated in place
        bump_c = p[P.BUMP_C : P.BUMP_C + MAX_BUMPS]
        bump_w = p[P.BUMP_W : P.BUMP_W + MAX_BUMPS]
        bump_t = p[P.BUMP_F_T : P.BUMP_F_T + MAX_BUMPS]
        lv_gr = s[S.GR]
        lv_ret = s[S.RET]
        age = s[S.AGE]
        fade = s[S.FADE]
        fade_bv = s[S.FADE_BV]
        neutral = s[S.NEUTRAL] != 0.0
        f_hand = s[S.FHAND]
        x_meas = s[S.XMEAS]
        f_meas = s[S.FMEAS]
        f_r = s[S.FREF]
        acc_c = s[S.ACCC]
        f_app = s[S.FAPP]

        fl = latched | (np.int64(s[S.FAULTS]) & ~F.LATCHED)
        vi = (intent1_m - intent0_m) / (n * T) if n > 0 else 0.0
        t_sub_scale = 1.0 / (n * nsub) if n > 0 else 0.0

        for k in range(n):
            t = tick * T
            bits = np.int64(0)

            # ---- 1. sensors at t_k ----------------------------------------------------------------
            x_meas = enc * q
            if inj_x == 1.0:
                x_meas = math.nan
            elif inj_x == 2.0:
                x_meas = math.inf
            f_raw = ypf + noise * _gauss(rng) if noise > 0.0 else ypf
            f_meas = math.floor(f_raw * inv_lsb + 0.5) * lsb
            if f_meas >= adc_max:
                f_meas = adc_max
                bits |= F.FORCE_SENSOR_CLIPPED
            elif f_meas <= adc_min:
                f_meas = adc_min
                bits |= F.FORCE_SENSOR_CLIPPED
            if inj_f == 1.0:
                f_meas = math.nan
            elif inj_f == 2.0:
                f_meas = math.inf
            # MT velocity: counts between the reference edge and the latest edge over their exact time
            if enc != ref_enc:
                if t_edge > ref_t:
                    vmt = (enc - ref_enc) * q / (t_edge - ref_t)
                ref_enc = enc
                ref_t = t_edge
            else:
                elapsed = t - ref_t
                if elapsed > 0.0:
                    bound = q / elapsed
                    if vmt > bound:
                        vmt = bound
                    elif vmt < -bound:
                        vmt = -bound
            vf = a_v * vf + (1.0 - a_v) * vmt
            sensors_ok = math.isfinite(x_meas) and math.isfinite(f_meas) and math.isfinite(vf)
            if not sensors_ok:
                latched |= F.SENSOR_NONFINITE | F.MOTOR_DISABLED

            # ---- 2. scene levels and patterns -----------------------------------------------------
            age += 1.0
            timed_out = neutral or (watchdog and age > timeout)
            if timed_out:
                if not neutral:
                    bits |= F.SCENE_TIMEOUT
                if fade == 0.0:
                    top = max(lv_fc, lv_fs, lv_gr, lv_ret)
                    for i in range(MAX_BUMPS):
                        top = max(top, lv_b[i])
                    fade = max(top / p[P.FADE_S], 1e-9)
                    fade_bv = max(lv_bv / p[P.FADE_S], 1e-9)
                st = max(ramp, fade * T)
                st_bv = max(ramp_bv, fade_bv * T)
                lv_fc = _ramp(lv_fc, 0.0, st)
                lv_fs = _ramp(lv_fs, 0.0, st)
                lv_bv = _ramp(lv_bv, 0.0, st_bv)
                for i in range(MAX_BUMPS):
                    lv_b[i] = _ramp(lv_b[i], 0.0, st)
                lv_gr = _ramp(lv_gr, 0.0, st)
                lv_ret = _ramp(lv_ret, 0.0, st)
            else:
                lv_fc = _ramp(lv_fc, p[P.FC_T], ramp)
                lv_fs = _ramp(lv_fs, p[P.FS_T], ramp)
                lv_bv = _ramp(lv_bv, p[P.BVF_T], ramp_bv)
                for i in range(MAX_BUMPS):
                    lv_b[i] = _ramp(lv_b[i], bump_t[i], ramp)
                lv_gr = _ramp(lv_gr, p[P.GR_F_T], ramp)
                lv_ret = _ramp(lv_ret, p[P.RET_F_T], ramp)

            if sensors_ok:
                f_r = 0.0
                if lv_fc > 0.0 or lv_fs > 0.0 or lv_bv > 0.0:
                    ff, pstuck, pxstuck = friction_force_N(
                        x_meas, vf, pstuck, pxstuck, lv_fc, lv_fs, lv_bv, dv, kvs
                    )
                    f_r += ff
                else:
                    pstuck = 1.0
                    pxstuck = x_meas
                for i in range(MAX_BUMPS):  # in slot order, as the sum always was
                    if lv_b[i] > 0.0:
                        f_r += bump_force_N(x_meas, bump_c[i], bump_w[i], lv_b[i])
                if lv_gr > 0.0:
                    f_r += graininess_force_N(x_meas, lv_gr, gr_w, gr_start, gr_end)
                if lv_ret > 0.0:
                    f_r += return_force_N(x_meas, lv_ret, ret_onset, ret_w)
                if exc_amp != 0.0:
                    f_r += exc_amp * math.sin(exc_w * t)
                # The rendered sum never exceeds the continuous force limit (docs/lever-protocol.md).
                if f_r > f_cont:
                    f_r = f_cont
                    bits |= F.FORCE_LIMITED
                elif f_r < -f_cont:
                    f_r = -f_cont
                    bits |= F.FORCE_LIMITED
            else:
                f_r = 0.0

            # ---- 3. force control, limits, safety -------------------------------------------------
            if latched & F.MOTOR_DISABLED:
                f_cmd = 0.0
                integ = vf if math.isfinite(vf) else 0.0
                acc_c = 0.0
            else:
                f_cmd, integ, acc_c = smc_force_N(f_r, f_meas, vf, integ, mm, D, mmd, bmd, T)
                if not math.isfinite(f_cmd):
                    latched |= F.MOTOR_DISABLED
                    f_cmd = 0.0
                    integ = vf
                if i2t >= i2t_max:
                    fold = True
                elif i2t <= 0.5 * i2t_max:
                    fold = False
                limit = f_peak
                if fold:
                    limit = f_cont
                    bits |= F.I2T_FOLDBACK
                if f_cmd > limit or f_cmd < -limit:
                    f_cmd = limit if f_cmd > 0.0 else -limit
                    bits |= F.FORCE_LIMITED
                    integ = vf + (f_cmd / mm - acc_c) / D  # back-calculation anti-windup
            i2t += (f_cmd * f_cmd - f_cont * f_cont) * T
            if i2t < 0.0:
                i2t = 0.0

            # ---- 4. one-sample delay + zero-order hold --------------------------------------------
            f_app = f_cmd_prev
            f_cmd_prev = f_cmd
            if f_app > f_peak:  # the limit holds always, whatever the command path
                f_app = f_peak
            elif f_app < -f_peak:
                f_app = -f_peak

            # ---- 5. plant over [t_k, t_k+1) -------------------------------------------------------
            for j in range(nsub):
                frac = (k * nsub + j + 1) * t_sub_scale
                xi = intent0_m + (intent1_m - intent0_m) * frac
                fcur += (f_app - fcur) * a_cur
                fsens = ks * (x1 - x2) + bs * (v1 - v2)
                fstop = 0.0
                if x1 < 0.0:
                    fstop = -kstop * x1 - bstop * v1
                    if fstop < 0.0:
                        fstop = 0.0
                    bits |= F.END_STOP
                elif x1 > stroke:
                    fstop = -kstop * (x1 - stroke) - bstop * v1
                    if fstop > 0.0:
                        fstop = 0.0
                    bits |= F.END_STOP
                fnet1 = fcur - fsens + fstop - g1
                if mech_stick:
                    if mstuck:
                        if fnet1 > fs_mech:
                            mstuck = False
                            a1 = (fnet1 - fc_mech) * inv_m1
                        elif fnet1 < -fs_mech:
                            mstuck = False
                            a1 = (fnet1 + fc_mech) * inv_m1
                        else:
                            a1 = 0.0
                            v1 = 0.0
                    elif v1 > 0.0:
                        a1 = (fnet1 - fc_mech - bv_mech * v1) * inv_m1
                    else:
                        a1 = (fnet1 + fc_mech - bv_mech * v1) * inv_m1
                    v1n = v1 + a1 * dt
                    if not mstuck and v1n * v1 < 0.0:
                        v1n = 0.0
                        mstuck = True
                    v1 = v1n
                else:
                    v1 += (fnet1 - bv_mech * v1) * inv_m1 * dt
                if rigid:
                    farm = bh * (v2 - vi) + kh * (x2 - xi)
                    a2 = (fsens - farm - g2) * inv_m2h
                    f_hand = farm + mh * a2
                    v2 += a2 * dt
                    x2 += v2 * dt
                    xh = x2
                    vh = v2
                else:
                    fg = kg * (x2 - xh) + bg * (v2 - vh)
                    a2 = (fsens - fg - g2) * inv_m2
                    ah = (fg - bh * (vh - vi) - kh * (xh - xi)) * inv_mh
                    f_hand = fg
                    v2 += a2 * dt
                    vh += ah * dt
                    x2 += v2 * dt
                    xh += vh * dt
                x1_old = x1
                x1 += v1 * dt
                ypf += (fsens - ypf) * a_pf
                # encoder edges, with the time of the last one (interpolated in the substep)
                c = math.floor(x1 * inv_q)
                if c != enc:
                    level = c * q if c > enc else (c + 1.0) * q
                    dx = x1 - x1_old
                    w = (level - x1_old) / dx if dx != 0.0 else 1.0
                    t_edge = t + (j + w) * dt
                    enc = c

            fl = latched | bits
            seen |= fl
            if write_trace:
                trace[k, TR.T] = t
                trace[k, TR.X] = x_meas
                trace[k, TR.V] = vf
                trace[k, TR.FREF] = f_r
                trace[k, TR.FMEAS] = f_meas
                trace[k, TR.FCMD] = f_cmd
                trace[k, TR.FMOT] = fcur
                trace[k, TR.FHAND] = f_hand
                trace[k, TR.XI] = intent0_m + (intent1_m - intent0_m) * (k + 1) / n
                trace[k, TR.X1] = x1
            tick += 1.0

        s[S.TICK] = tick
        s[S.X1] = x1
        s[S.V1] = v1
        s[S.X2] = x2
        s[S.V2] = v2
        s[S.XH] = xh
        s[S.VH] = vh
        s[S.FCUR] = fcur
        s[S.YPF] = ypf
        s[S.MSTUCK] = 1.0 if mstuck else 0.0
        s[S.ENC] = enc
        s[S.T_EDGE] = t_edge
        s[S.REF_ENC] = ref_enc
        s[S.REF_T] = ref_t
        s[S.VMT] = vmt
        s[S.VF] = vf
        s[S.FMEAS] = f_meas
        s[S.XMEAS] = x_meas
        s[S.FREF] = f_r
        s[S.FCMD] = f_cmd_prev
        s[S.FAPP] = f_app
        s[S.INTEG] = integ
        s[S.I2T] = i2t
        s[S.FOLD] = 1.0 if fold else 0.0
        s[S.FAULTS] = float(fl)
        s[S.FAULTS_SEEN] = float(seen)
        s[S.PSTUCK] = pstuck
        s[S.PXSTUCK] = pxstuck
        s[S.FC] = lv_fc
        s[S.FS] = lv_fs
        s[S.BVF] = lv_bv
        s[S.GR] = lv_gr
        s[S.RET] = lv_ret
        s[S.AGE] = age
        s[S.FADE] = fade
        s[S.FADE_BV] = fade_bv
        s[S.XI] = intent1_m if n > 0 else s[S.XI]
        s[S.FHAND] = f_hand
        s[S.ACCC] = acc_c

    return run_ticks


run_ticks = _build_run_ticks(int(_inlined_sources_sha256()[:15], 16))


def load() -> float:
    """Load (or, the first time after an edit, compile) `run_ticks` now, with the argument types
    every caller uses, instead of at its first call; returns the seconds it took (0 when it is
    already loaded). A benchmark calls this before its timing, and `compiled_versions()` after
    it to show that nothing was loaded or compiled inside."""
    if compiled_versions():
        return 0.0
    t0 = time.perf_counter()
    s, p, rng = new_arrays(0)
    p[:] = 1.0  # no zero masses: the set-up before the tick loop divides by them
    run_ticks(s, p, rng, 0, 0.0, 0.0, EMPTY_TRACE)  # zero ticks: only the dispatch
    return time.perf_counter() - t0


def compiled_versions() -> int:
    """How many compiled versions of `run_ticks` this process holds (1 once loaded)."""
    return len(run_ticks.overloads)
