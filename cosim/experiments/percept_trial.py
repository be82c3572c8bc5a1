"""One model-pilot trial scored from percepts: the row, its cue episodes and custom measures.

`run_percept_trial(exp, trial)` flies the trial in-process with the workload pilot (as the
runner's trial always did) and adds what the percept log makes possible: every cue episode
with its time to notice (`cosim.experiments.notice`), an ablation (`ablations.ABLATIONS`), and
the experiment's custom measures, each a function of the trial's recorded messages
(`TrialMessages`). It is a pure function of the definition and the trial (seeded), so any
executor may run it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from cosim.experiments.ablations import PILOT_OVERRIDES, UninformativeCues
from cosim.experiments.definition import Experiment, Trial
from cosim.experiments.metrics import TrialMeter
from cosim.experiments.notice import EpisodeTracker, score_episodes
from cosim.experiments.trials import _row, scenario_profile, trial_pilot_params, trial_scenario
from cosim.experiments.workload_pilot import WorkloadPilot
from cosim.host.lever_link import InProcessLink, make_controller
from cosim.host.mission import run_mission
from lever.cues import CueParams


@dataclass(slots=True)
class TrialMessages:
    """What a trial exchanged, one entry per exchange step (the custom measures' input)."""

    t_s: list[float] = field(default_factory=list)
    aircraft: list[Any] = field(default_factory=list)
    powertrain: list[Any] = field(default_factory=list)
    scene: list[Any] = field(default_factory=list)
    lever: list[Any] = field(default_factory=list)

    def add(self, t_s: float, aircraft: Any, pt: Any, scene: Any, lever: Any) -> None:
        self.t_s.append(t_s)
        self.aircraft.append(aircraft)
        self.powertrain.append(pt)
        self.scene.append(scene)
        self.lever.append(lever)


Measure = Callable[[TrialMessages], float]
"""A custom measure: a module-level function of the trial's messages (picklable for workers)."""


def run_percept_trial(
    exp: Experiment,
    trial: Trial,
    ablation: str = "none",
    measures: Mapping[str, Measure] | None = None,
    record_dir: str | None = None,
) -> dict[str, Any]:
    """Run one trial; return its row with `episodes` (a list of dicts) and the measures."""
    t0 = time.perf_counter()
    scen = trial_scenario(exp, trial)
    params = trial_pilot_params(exp, trial).with_overrides(PILOT_OVERRIDES[ablation])
    pilot = WorkloadPilot(scenario_profile(scen), params, seed=trial.seed, log_every=10)
    meter = TrialMeter(exp.metrics, intent_m=lambda: pilot.intent_now_m)
    m = exp.metrics
    tracker = EpisodeTracker(m.tolerance_W, m.assist_W, m.merge_gap_s)
    want = scenario_profile(scen)  # the pilot's wish, read by a second, independent copy
    messages = TrialMessages() if measures else None

    def observe(step: int, t_s: float, aircraft: Any, pt: Any, scene: Any, lever: Any) -> None:
        meter(step, t_s, aircraft, pt, scene, lever)
        if pt is not None:
            tracker.step(t_s, pt, want(t_s, aircraft))
        if messages is not None:
            messages.add(t_s, aircraft, pt, scene, lever)

    cue_params = None
    pattern = trial.condition.get("patterns")
    if pattern is not None and pattern != "default":
        cue_params = CueParams(**dict(exp.patterns[pattern]))
    controller = make_controller(scen, cue_params)
    if ablation == "uninformative_lever":
        controller.cues = UninformativeCues(cue_params, seed=trial.seed)
    result = run_mission(
        scen,
        mode="in-process",
        pilot=pilot,
        observer=observe,
        link=InProcessLink(controller),
        record=f"{record_dir}/{trial.trial_id}.mcap" if record_dir else None,
    )
    row = _row(trial, meter, getattr(result, "summary", {}) or {}, pilot.perception_counts())
    episodes = score_episodes(
        tracker.episodes, pilot.percepts, pilot.decisions, m.response_window_s, tracker.t_end_s
    )
    _percept_columns(row, episodes)
    row["ablation"] = ablation
    for name, fn in (measures or {}).items():
        assert messages is not None
        value = fn(messages)
        row[name] = float(value) if isinstance(value, (int, float)) else math.nan
    row["episodes"] = episodes
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    return row


def run_trial(exp: Experiment, trial: Trial, record_dir: str | None = None) -> dict[str, Any]:
    """The runner's trial: percept-scored, with the experiment's custom measures."""
    return run_percept_trial(exp, trial, measures=exp.measures or None, record_dir=record_dir)


def _percept_columns(row: dict[str, Any], episodes: list[dict[str, Any]]) -> None:
    """The row's cue columns from percept-scored episodes (the movement-based ones dropped)."""
    for k in [k for k in row if k == "reaction_time_s" or k.startswith("rt_")]:
        del row[k]
    row["cues_total"] = float(len(episodes))
    row["cues_missed"] = float(sum(1 for e in episodes if e["missed"]))
    for kind in ("beyond_powera", "battery_low_assist"):
        first = next((e for e in episodes if e["kind"] == kind), None)
        row[f"notice_{kind}_s"] = first["notice_s"] if first else math.nan
    row["response_signal"] = "percept"
