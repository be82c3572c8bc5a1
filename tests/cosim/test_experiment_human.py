"""A human-in-the-loop trial: the runner flies it in real time with no model pilot in the host,
the lever moved from outside (a stand-in person behind the lever link, where the web slider's
intent would arrive), reads responses from the lever position and records the same metrics as
a model trial."""

from __future__ import annotations

from cosim.contracts.messages import LeverIntent
from cosim.experiments.definition import METRICS, parse_experiment
from cosim.experiments.trials import run_human_trial, trial_scenario
from cosim.host.lever_link import InProcessLink, make_controller

EXP = """
name = "human"
seed = 3
repetitions = 1
scenario = "ice-failure-climb"
max_time_s = 20.0
[factors]
cues = [true, false]
"""


class PersonLink:
    """The lever controller in-process, with a person's intent: push forward at 50 mm/s (a
    link of its own, so the host treats it as one that can be lost: the fail-safe is on)."""

    bus = None
    lost_count = 0
    healthy = True

    def __init__(self, scenario) -> None:
        self.inner = InProcessLink(make_controller(scenario))
        self.last_scene = None
        self.host_intents = 0

    def exchange(self, step, t_s, pt, intent, cues_on=True):
        if intent is not None:
            self.host_intents += 1
        person = LeverIntent(t_s=t_s, position_m=min(0.13, 0.05 * t_s), source="web")
        state = self.inner.exchange(step, t_s, pt, person, cues_on)
        self.last_scene = self.inner.last_scene
        return state

    def pop_events(self):
        return []

    def stats(self):
        return {"mode": "person"}

    def pump(self):
        pass

    def close(self) -> None:
        pass


def test_human_trial_records_the_same_metrics():
    exp = parse_experiment(EXP, "human.toml")
    trial = exp.trials()[0]
    link = PersonLink(trial_scenario(exp, trial))
    row = run_human_trial(exp, trial, source="web", prompt=False, speed=50.0, link=link)
    assert link.host_intents == 0  # the host ran no model pilot
    assert row["status"] == "ok" and row["pilot"] == "human-web"
    assert row["response_signal"] == "position"
    assert row["sim_time_s"] == 20.0
    assert set(METRICS) <= set(row)
    assert row["lever_path_m"] > 0.1  # the person's push moved the lever
    assert row["mean_force_N"] > 0.0
