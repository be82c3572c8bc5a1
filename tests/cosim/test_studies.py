"""The studies around an experiment, without missions: the sensitivity sweep runs one
experiment per assumed figure and value (the pilot parameter set, the repetitions cut) and
tabulates the ICE-failure notice times and the cues' effect; the ablation runs get their
pilot overrides' trial function; a participant's trials follow their Latin-square row."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from cosim.experiments.definition import Experiment
from cosim.experiments.runner import _counterbalanced
from cosim.experiments.sessions import williams_rows
from cosim.experiments.studies import SWEEP, run_ablations, run_sensitivity


def fake_rows(exp):
    """Rows as a run would give them: one ICE episode a trial, noticed later without cues."""
    scan = exp.pilot.get("visual.scan_interval_s", 8.0)
    out = []
    for t in exp.trials():
        on = t.condition["cues"]
        notice = 0.8 if on else scan
        out.append({**t.condition, "seed": t.seed, "time_beyond_powera_s": 0.3 if on else scan + t.rep,
                    "episodes": [{"kind": "beyond_powera", "onset_s": 74.0, "duration_s": 20.0,
                                  "notice_s": notice, "noticed": True, "missed": notice > 10,
                                  "channel": "haptic" if on else "visual"}]})  # fmt: skip
    return out


def test_sensitivity_runs_each_figure_over_its_range():
    exp = Experiment(
        "s", factors={"cues": [True, False]}, repetitions=3, scenario="ice-failure-climb"
    )
    calls = []

    def run(e, out, **kw):
        calls.append((out.name, e.repetitions, dict(e.pilot)))
        return SimpleNamespace(rows=fake_rows(e))

    table = run_sensitivity(exp, Path("x"), run, 2)
    assert len(table) == sum(len(v) for v in SWEEP.values()) == len(calls)
    assert all(reps == 2 for _, reps, _ in calls)
    scan = [r for r in table if r["parameter"] == "visual.scan_interval_s"]
    assert [r["value"] for r in scan] == ["4", "8", "16"]
    assert [r["median_off_s"] for r in scan] == [4.0, 8.0, 16.0]  # the effect moves with it
    assert all(r["median_on_s"] == 0.8 and r["n_on"] == 2 for r in scan)
    assert calls[0][0] == "visual.scan_interval_s=4" and calls[0][2] == {
        "visual.scan_interval_s": 4.0
    }


def test_ablations_run_with_their_trial_functions():
    exp = Experiment(
        "a", factors={"cues": [True, False]}, repetitions=2, scenario="ice-failure-climb"
    )
    seen = []

    def run(e, out, trial_fn, **kw):
        seen.append((out.name, trial_fn.keywords["ablation"]))
        return SimpleNamespace(rows=fake_rows(e))

    table, checks = run_ablations(exp, Path("x"), fake_rows(exp), run)
    assert seen == [(n, n) for n in ("blind", "touch_off", "uninformative_lever")]
    assert {r["ablation"] for r in table} == {"none", "blind", "touch_off", "uninformative_lever"}
    assert len(checks) == 3


def test_a_participant_flies_the_conditions_in_their_latin_square_row():
    exp = Experiment("p", factors={"cues": [True, False], "hand": ["a", "b"]}, repetitions=2,
                     scenario="ice-failure-climb")  # fmt: skip
    for k in range(4):
        trials = _counterbalanced(exp.trials(), k)
        conds = [t.condition_index for t in trials[::2]]
        assert conds == williams_rows(4)[k]
        assert [t.order for t in trials] == list(range(8))
        assert [t.rep for t in trials[:2]] == [0, 1]
