"""Lever controller: one exchange = scene to the device, 100 ticks, state; the device's watchdog stays fed."""

from __future__ import annotations

import pytest

from cosim.contracts.messages import LeverIntent, PowertrainState
from lever.controller import LeverController
from lever.cues import CueLogic
from lever.device import DeviceParams, SimLever


def pt(t_s=0.0, **kw) -> PowertrainState:
    base = dict(
        t_s=t_s,
        powerd_W=0.0,
        powera_W=200e3,
        power_shaft_W=50e3,
        ice_power_W=60e3,
        generator_power_W=55e3,
        battery_power_W=0.0,
        motor_power_W=52e3,
        ice_available_W=100e3,
        soc_norm=0.8,
        bat_stat="normal",
        charging=False,
        regenerating=False,
        flow_case="a",
        fuel_kg=30.0,
        battery_temp_K=300.0,
    )
    base.update(kw)
    return PowertrainState(**base)


class CountingDevice:
    """A stand-in device that records when scenes are set and how many ticks ran."""

    def __init__(self):
        self.ticks = 0
        self.set_at: list[int] = []
        self.intents: list[float] = []

    def set_scene(self, scene):
        self.set_at.append(self.ticks)

    def advance(self, n_ticks, intent_m):
        self.ticks += n_ticks
        self.intents.append(intent_m)

    def state(self, t_s=0.0, seq=0, step=-1):
        from cosim.contracts.messages import LeverState

        return LeverState(
            seq=seq,
            t_s=t_s,
            position_m=0.05,
            velocity_m_s=0.0,
            force_meas_N=0.0,
            force_ref_N=0.0,
            motor_force_N=0.0,
            step=step,
        )


def test_one_exchange_runs_100_ticks_and_labels_the_state():
    dev = SimLever(seed=0)
    ctl = LeverController(CueLogic(), dev)
    scene, state = ctl.exchange(7, 0.07, pt(0.07), LeverIntent(position_m=0.02), True)
    assert dev.tick == 100
    assert state.step == 7 and state.t_s == pytest.approx(0.08)
    assert scene.cues == ("ice_only_friction",)
    assert ctl.last_scene is scene and ctl.last_state is state


def test_unchanged_scene_is_not_reset_but_the_watchdog_is_fed():
    dev = CountingDevice()
    ctl = LeverController(CueLogic(), dev)
    timeout_ticks = DeviceParams().scene_timeout_s * 10_000
    scenes = []
    for k in range(200):  # 2 s of an unchanged powertrain
        s, _ = ctl.exchange(k, k * 0.01, pt(k * 0.01), None, True)
        scenes.append(s)
    assert len({s.seq for s in scenes}) == 1  # one scene, reissued
    assert len(dev.set_at) < 200 / 2  # most exchanges skip set_scene
    gaps = [b - a for a, b in zip(dev.set_at, [*dev.set_at[1:], dev.ticks], strict=True)]
    assert max(gaps) < timeout_ticks  # never long enough for the device to fade
    # a change goes to the device at once
    n = len(dev.set_at)
    ctl.exchange(200, 2.0, pt(2.0, battery_power_W=40e3), None, True)
    assert len(dev.set_at) == n + 1 and dev.set_at[-1] == 200 * 100


def test_the_hand_keeps_its_last_intent_without_a_new_one():
    dev = CountingDevice()
    ctl = LeverController(CueLogic(), dev)
    ctl.exchange(0, 0.0, pt(), LeverIntent(position_m=0.03), True)
    ctl.exchange(1, 0.01, pt(0.01), None, True)
    assert dev.intents == [0.03, 0.03]


def test_no_powertrain_state_gives_the_neutral_scene():
    ctl = LeverController(CueLogic(), CountingDevice())
    scene, _ = ctl.exchange(0, 0.0, None, None, True)
    assert scene.cues == () and scene.friction.coulomb_N == 5.0


def test_real_device_renders_the_scene_the_cues_give():
    """A wall from the cue logic pushes a lever held beyond powera back: the force is real."""
    dev = SimLever(seed=1, position0_m=0.10)
    ctl = LeverController(CueLogic(), dev)
    state = None
    for k in range(100):  # 1 s with powera at 120 kW (wall at 0.096 m), the hand intends 0.12 m
        _, state = ctl.exchange(
            k, k * 0.01, pt(k * 0.01, powera_W=120e3), LeverIntent(position_m=0.12), True
        )
    wall_m = CueLogic().lever_map.position_m(120e3)
    # the wall (14 N) plus friction beat the arm's spring (243 N/m x 24 mm = 6 N): the lever
    # is pushed back to the wall's onset, far short of the hand's intent
    assert abs(state.position_m - wall_m) < 0.003
    assert state.force_meas_N < -3.0  # the handle pushes back towards idle, measured
