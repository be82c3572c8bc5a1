"""The simulated device's sensors and actuator: encoder, MT velocity, force ADC, I^2 t, level ramp."""

import math

import numpy as np
import pytest

from cosim.contracts.messages import HapticScene, ReturnForce
from lever import faults
from lever import kernel as K
from lever.device import HANDS, ControlParams, DeviceParams, SimLever

SAFE = ControlParams(D_rad_s=1000.0, desired_mass_kg=1.8)


def _run(lev, n, intent, scene=None):
    tr = np.zeros((n, K.TRACE_COLS))
    for c in range(n // 100):
        if scene is not None:
            lev.set_scene(scene)
        lev.advance(100, intent, tr[c * 100 : (c + 1) * 100])
    return tr


def test_encoder_quantises_to_its_resolution():
    dev = DeviceParams()
    lev = SimLever(dev, SAFE, HANDS["c"], position0_m=0.03)
    tr = _run(lev, 3000, 0.06, HapticScene())
    counts = tr[:, K.TR_X] / dev.encoder_resolution_m
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    # and it follows the true carriage position within one count
    assert np.all(np.abs(tr[1:, K.TR_X] - tr[:-1, K.TR_X1]) <= 2 * dev.encoder_resolution_m + 1e-12)


def test_mt_velocity_matches_true_speed_and_decays_at_rest():
    """Constant speed: the MT estimate (after its 1 ms filter settles) equals the true speed."""
    dev = DeviceParams(coulomb_N=0.0, stiction_N=0.0)
    lev = SimLever(dev, SAFE, HANDS["c"].with_coupling("rigid"), position0_m=0.02)
    # drive the intent at 40 mm/s for 2 s so the lever moves steadily
    tr = np.zeros((20000, K.TRACE_COLS))
    for c in range(200):
        lev.set_scene(HapticScene())
        lev.advance(100, 0.02 + 0.04 * (c + 1) * 0.01, tr[c * 100 : (c + 1) * 100])
    true_v = np.gradient(tr[:, K.TR_X1], 1e-4)
    sl = slice(15000, 20000)
    # the filtered estimate lags the truth by ~ tau + T: compare against the delayed truth
    lag = 11
    assert np.allclose(tr[sl, K.TR_V], true_v[sl.start - lag : sl.stop - lag], atol=2e-4)
    assert np.mean(tr[sl, K.TR_V]) == pytest.approx(0.04, rel=0.02)


def test_force_sample_is_12_bit_and_clips_with_a_flag():
    dev = DeviceParams()
    lsb = 2 * dev.force_range_N / 4096
    assert dev.adc_lsb_N == pytest.approx(lsb)
    lev = SimLever(dev, SAFE, HANDS["c"], position0_m=0.075)
    tr = _run(lev, 500, 0.075, HapticScene(return_force=ReturnForce(force_N=5.0)))
    codes = tr[:, K.TR_FMEAS] / lsb
    assert np.allclose(codes, np.round(codes))
    # a hand pushing hard into the idle stop: more than the ADC range
    lev2 = SimLever(dev, SAFE, HANDS["c"], position0_m=0.002)
    for _ in range(50):
        lev2.set_scene(HapticScene())
        lev2.advance(100, -0.5)  # intent 0.5 m behind the stop: ~150 N of arm spring
    st = lev2.state()  # the stop holds the lever, the handle pushes the hand forward
    assert st.force_meas_N == pytest.approx(dev.force_range_N - lsb)
    assert st.faults & faults.FORCE_SENSOR_CLIPPED
    assert st.faults & faults.END_STOP


def test_i2t_folds_back_to_continuous_force_after_peak_time():
    """A sustained demand above the peak: 60 N for (F_p^2 - F_c^2) t_p / (F_p^2 - F_c^2) = 1 s."""
    dev = DeviceParams()
    lev = SimLever(
        dev, ControlParams(D_rad_s=1000.0, desired_mass_kg=0.5), HANDS["b"], position0_m=0.149
    )
    tr = np.zeros((25000, K.TRACE_COLS))
    for c in range(250):  # the arm presses the lever into the full-power stop with ~80 N;
        lev.set_scene(HapticScene())  # the control, asked for 0 N, pushes at its limit
        lev.advance(100, 0.149 + 0.45 * min(1.0, (c + 1) / 50), tr[c * 100 : (c + 1) * 100])
    cmd = np.abs(tr[:, K.TR_FCMD])
    assert cmd.max() == dev.force_peak_N
    first_peak = int(np.argmax(cmd >= dev.force_peak_N))
    fold = int(np.argmax(cmd[first_peak:] <= dev.force_continuous_N + 1e-9)) + first_peak
    # at 60 N the budget lasts (F_p^2 - F_c^2) t_p / (60^2 - F_c^2) = 1 s; the command stays
    # at or below the peak before, and at the continuous force after (within the 2 s run)
    assert (fold - first_peak) * 1e-4 == pytest.approx(1.0, abs=0.02)
    assert np.all(cmd[fold:] <= dev.force_continuous_N + 1e-9)


def test_level_change_ramps_at_the_set_rate():
    dev = DeviceParams(level_ramp_N_s=200.0)
    lev = SimLever(dev, SAFE, HANDS["c"], position0_m=0.075)
    tr = _run(lev, 300, 0.075, HapticScene(return_force=ReturnForce(force_N=10.0)))
    # 200 N/s: -2 N after 10 ms, the full -10 N after 50 ms
    assert tr[99, K.TR_FREF] == pytest.approx(-2.0, abs=1e-9)
    assert tr[499 - 200, K.TR_FREF] == pytest.approx(-6.0, abs=1e-9)
    lev2 = SimLever(DeviceParams(level_ramp_N_s=math.inf), SAFE, HANDS["c"], position0_m=0.075)
    tr2 = _run(lev2, 100, 0.075, HapticScene(return_force=ReturnForce(force_N=10.0)))
    assert tr2[0, K.TR_FREF] == -10.0


def test_gravity_is_compensated_by_the_force_control():
    """Inclined stroke, no pattern: the control's robust term cancels the weight of everything
    inboard of the force sensor (a disturbance f_dist of Eq. 11); the handle outboard of it
    is the hand's to hold."""
    dev = DeviceParams(incline_rad=math.radians(30.0), coulomb_N=0.0, stiction_N=0.0)
    lev = SimLever(dev, SAFE, HANDS["c"], position0_m=0.075)
    _run(lev, 20000, 0.075, HapticScene())
    st = lev.state()
    g = 9.80665 * 0.5
    assert abs(st.force_meas_N) < 0.05
    assert st.motor_force_N == pytest.approx(dev.carriage_mass_kg * g, rel=0.02)
    assert lev.hand_force_N == pytest.approx(-dev.handle_mass_kg * g, abs=0.05)
