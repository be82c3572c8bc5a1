"""SimLever's interface: advance/state/set_scene, the scene watchdog, NaN safety, force limit, determinism."""

import math

import numpy as np
import pytest

from cosim.contracts.errors import ParameterError, UserError
from cosim.contracts.messages import Bump, Friction, HapticScene, LeverState, ReturnForce
from lever import faults
from lever import kernel as K
from lever.device import HANDS, ControlParams, DeviceParams, SimLever

SAFE = ControlParams(D_rad_s=1000.0, desired_mass_kg=1.8)


def test_state_and_tick_counting():
    lev = SimLever(position0_m=0.05, control=SAFE)
    lev.set_scene(HapticScene(friction=Friction()))
    lev.advance(100, 0.05)
    st = lev.state(seq=3, step=7)
    assert isinstance(st, LeverState)
    assert lev.tick == 100
    assert st.t_s == pytest.approx(0.01)
    assert st.seq == 3 and st.step == 7
    assert st.position_m == pytest.approx(0.05, abs=1e-3)


def test_hand_moves_the_lever_towards_the_intent():
    lev = SimLever(position0_m=0.02, control=SAFE, hand=HANDS["c"])
    for _ in range(300):
        lev.set_scene(HapticScene())
        lev.advance(100, 0.08)
    assert lev.state().position_m == pytest.approx(0.08, abs=2e-3)


def test_return_force_pushes_lever_to_idle_without_hand_intent_change():
    """With a return force and the hand's intent held, the hand deflects towards idle by F/k_h."""
    hand = HANDS["c"]
    lev = SimLever(position0_m=0.075, control=SAFE, hand=hand)
    scene = HapticScene(return_force=ReturnForce(force_N=6.0))
    for _ in range(400):
        lev.set_scene(scene)
        lev.advance(100, 0.075)
    st = lev.state()
    assert st.force_ref_N == pytest.approx(-6.0)
    assert st.force_meas_N == pytest.approx(-6.0, abs=0.3)
    # static balance: arm and grip springs in series hold the pattern force (the device's own
    # friction is compensated by the control)
    compliance_m_N = 1.0 / hand.stiffness_N_m + 1.0 / hand.grip_stiffness_N_m
    assert st.position_m == pytest.approx(0.075 - 6.0 * compliance_m_N, abs=5e-4)


def test_watchdog_fades_to_neutral_within_100_ms():
    lev = SimLever(position0_m=0.075, control=SAFE)
    lev.set_scene(HapticScene(return_force=ReturnForce(force_N=10.0)))
    lev.advance(300, 0.075)  # 30 ms: within the timeout, level ramping
    assert lev.state().force_ref_N < -1.0
    lev.advance(700, 0.075)  # no scene for 100 ms in total
    st = lev.state()
    assert st.force_ref_N == pytest.approx(0.0, abs=1e-9)
    assert st.faults & faults.SCENE_TIMEOUT


def test_scene_none_fades_to_neutral():
    lev = SimLever(position0_m=0.075, control=SAFE, device=DeviceParams(level_ramp_N_s=math.inf))
    lev.set_scene(HapticScene(return_force=ReturnForce(force_N=10.0)))
    lev.advance(10, 0.075)
    assert lev.state().force_ref_N == -10.0
    lev.set_scene(None)
    lev.advance(int(0.05 / 1e-4) + 1, 0.075)
    assert lev.state().force_ref_N == 0.0


@pytest.mark.parametrize("which,value", [("force", "nan"), ("force", "inf"), ("position", "nan")])
def test_nonfinite_sensor_zeroes_motor_and_latches(which, value):
    lev = SimLever(position0_m=0.075, control=SAFE)
    lev.set_scene(HapticScene(return_force=ReturnForce(force_N=10.0)))
    lev.advance(500, 0.075)
    lev.inject_sensor_fault(**{which: value})
    tr = np.zeros((200, K.TRACE_COLS))
    lev.set_scene(HapticScene(return_force=ReturnForce(force_N=10.0)))
    lev.advance(200, 0.075, tr)
    assert np.all(tr[:, K.TR_FCMD] == 0.0)
    st = lev.state()
    assert st.faults & faults.SENSOR_NONFINITE and st.faults & faults.MOTOR_DISABLED
    assert math.isfinite(st.position_m) and math.isfinite(st.force_meas_N)
    lev.inject_sensor_fault()
    lev.advance(100, 0.075)
    assert lev.faults & faults.MOTOR_DISABLED  # latched until cleared
    lev.clear_faults()
    lev.set_scene(HapticScene(return_force=ReturnForce(force_N=10.0)))
    lev.advance(100, 0.075)
    assert not lev.faults & faults.LATCHED


def test_motor_force_never_exceeds_its_limit():
    """An unstable gain choice drives the command into saturation; the motor stays within limit."""
    dev = DeviceParams()
    lev = SimLever(dev, ControlParams(D_rad_s=5000.0, desired_mass_kg=0.1), position0_m=0.075)
    tr = np.zeros((100, K.TRACE_COLS))
    peak_cmd = peak_mot = 0.0
    for _ in range(30):
        lev.set_scene(HapticScene(friction=Friction(), bumps=(Bump(),)))
        lev.advance(100, 0.09, tr)
        peak_cmd = max(peak_cmd, np.abs(tr[:, K.TR_FCMD]).max())
        peak_mot = max(peak_mot, np.abs(tr[:, K.TR_FMOT]).max())
    assert peak_cmd <= dev.force_peak_N
    assert peak_mot <= dev.force_peak_N
    assert peak_cmd == dev.force_peak_N  # it did saturate: the limit was exercised


def test_same_seed_same_run():
    def run(seed):
        lev = SimLever(seed=seed, position0_m=0.02, control=SAFE)
        out = []
        for i in range(50):
            lev.set_scene(HapticScene(friction=Friction()))
            lev.advance(100, 0.02 + 0.001 * i)
            out.append(lev.state())
        return out

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_bad_input_named():
    with pytest.raises(ParameterError, match="position0_m"):
        SimLever(position0_m=0.2)
    with pytest.raises(ParameterError, match=r"bumps\[0\].width_m"):
        SimLever().set_scene(HapticScene(bumps=(Bump(width_m=0.0),)))
    with pytest.raises(UserError, match="intent_m"):
        SimLever().advance(10, math.nan)
