"""Experiment definitions: the built-in haptic-vs-visual crosses cues x three hand sets x seeds,
trials get seeds from the definition alone and a random order from the seed, and malformed
experiment files fail before any trial with exit code 2 and a message naming the file, the line
and the field."""

from __future__ import annotations

import pytest

from cosim import cli
from cosim.experiments.definition import Experiment, load_experiment, parse_experiment

GOOD = """
name = "small"
seed = 7
repetitions = 2
scenario = "ice-failure-climb"
[factors]
cues = [true, false]
hand = ["a", "c"]
"""


def test_builtin_haptic_vs_visual():
    e = load_experiment("haptic-vs-visual")
    assert list(e.factors) == ["cues", "hand"]
    assert e.factors["cues"] == [True, False] and e.factors["hand"] == ["a", "b", "c"]
    assert e.repetitions >= 3
    trials = e.trials()
    assert len(trials) == 6 * e.repetitions
    assert len({t.trial_id for t in trials}) == len(trials)
    assert len({t.seed for t in trials}) == len(trials)


def test_seeds_and_order_come_from_the_definition():
    a, b = parse_experiment(GOOD, "a.toml"), parse_experiment(GOOD, "b.toml")
    ta, tb = a.trials(), b.trials()
    assert [(t.trial_id, t.seed) for t in ta] == [(t.trial_id, t.seed) for t in tb]
    assert [t.condition_index for t in ta] != sorted(t.condition_index for t in ta)  # shuffled
    other = parse_experiment(GOOD.replace("seed = 7", "seed = 8"), "c.toml").trials()
    by_id = {t.trial_id: t.seed for t in other}
    assert all(by_id[t.trial_id] != t.seed for t in ta)
    given = Experiment("g", factors={"cues": [True, False]}, repetitions=2, order="given")
    assert [t.trial_id for t in given.trials()] == ["c000-r00", "c000-r01", "c001-r00", "c001-r01"]


def test_python_api_pilot_factor_and_patterns():
    e = Experiment(
        "api",
        factors={"cues": [True, False], "pilot.visual.scan_interval_s": [4.0, 12.0]},
        patterns={"strong": {"return_force_N": 18.0}},
        repetitions=1,
    )
    assert len(e.conditions()) == 4
    assert e.conditions()[1] == {"cues": True, "pilot.visual.scan_interval_s": 12.0}


BAD = [
    ('name = "x"\n[factors]\ncues = [true, false]\nhand = ["a", "d"]\n', r"bad\.toml:4: factors\.hand: 'd' is not a hand set"),
    ('name = "x"\n[factors]\ncues = [true, false]\ncolour = ["red"]\n', r"bad\.toml:4: factors\.colour: unknown factor"),
    ('name = "x"\nrepetitons = 3\n[factors]\ncues = [true, false]\n', r"bad\.toml:2: repetitons: unknown field"),
    ('name = "x"\nrepetitions = 0\n[factors]\ncues = [true, false]\n', r"bad\.toml:2: repetitions: 0: must be an integer >= 1"),
    ('name = "x"\n[factors]\ncues = ["yes", "no"]\n', r"bad\.toml:3: factors\.cues: 'yes': levels must be true or false"),
    ('name = "x"\n[factors]\ncues = [true, false]\n[pilot]\nvisual.scan_interval_s = -2.0\n', r"bad\.toml.*pilot: invalid parameter visual\.scan_interval_s=-2\.0: must be > 0"),
    ('name = "x"\n[factors]\ncues = [true, false]\n"pilot.visual.blink_s" = [1.0]\n', r"factors\.pilot\.visual\.blink_s: unknown pilot parameter"),
    ('name = "x"\n[factors]\ncues = [true, false\n', r"bad\.toml: not valid TOML"),
    ('[factors]\ncues = [true, false]\n', r"bad\.toml: name: missing"),
    ('name = "x"\n[factors]\nhand = ["a", "b"]\n', r"bad\.toml.*contrast: 'cues' is not one of the factors"),
]  # fmt: skip


@pytest.mark.parametrize("text, message", BAD)
def test_malformed_file_fails_with_a_clear_message(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = cli.main(["experiment", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("cosim: error: experiment ")
    assert "Traceback" not in err
    import re

    assert re.search(message, err), err
    assert not (tmp_path / "out").exists()  # rejected before any trial


def test_missing_file_names_the_builtins(tmp_path, capsys):
    code = cli.main(["experiment", str(tmp_path / "nope.toml")])
    assert code == 2
    assert "haptic-vs-visual" in capsys.readouterr().err


def test_factors_reach_the_trial(monkeypatch):
    """Each factor lands where it acts: scenario fields, the failure time, pilot and pattern
    parameters handed to the mission."""
    import cosim.experiments.trials as ex

    e = Experiment(
        "wiring",
        factors={
            "cues": [False, True],
            "hand": ["b"],
            "failure_time_s": [33.0],
            "pilot.decision.margin_W": [1234.0],
            "patterns": ["strong"],
        },
        patterns={"strong": {"return_force_N": 18.0}},
        scenario="ice-failure-climb",
        max_time_s=50.0,
        repetitions=1,
    )
    trial = next(t for t in e.trials() if t.condition["cues"] is False)
    scen = ex.trial_scenario(e, trial)
    assert (scen.cues_on, scen.hand, scen.seed, scen.max_time_s) == (False, "b", trial.seed, 50.0)
    assert scen.failures[0].t_s == 33.0 and scen.failures[0].phase is None
    assert scen.failures[1].action == "repair"  # the rest of the schedule is kept
    seen = {}

    def fake_run_mission(scenario, **kw):
        seen.update(kw, scenario=scenario)
        raise RuntimeError("stop here")

    import cosim.experiments.percept_trial as pt

    monkeypatch.setattr(pt, "run_mission", fake_run_mission)
    with pytest.raises(RuntimeError, match="stop here"):
        pt.run_trial(e, trial)
    assert seen["link"].controller.cues.params.return_force_N == 18.0
    assert seen["pilot"].params.decision.margin_W == 1234.0
    assert seen["scenario"].cues_on is False and seen["mode"] == "in-process"
    assert not hasattr(seen["pilot"], "cues_on")  # the pilot is not told the condition


def test_inline_scenario_table_goes_through_the_strict_loader(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    import cosim.experiments.trials as ex
    from cosim.contracts.errors import UserError
    from cosim.experiments.runner import run_experiment

    table = {
        "name": "inline",
        "max_time_s": 30.0,
        "initial": {"soc_norm": 0.5},
        "pilot": {"profile": [{"phase": "takeoff", "demand_W": 150e3}]},
        "failures": [{"failure": "ice", "t_s": 10.0}],
    }
    e = Experiment("inline", factors={"cues": [True, False]}, scenario=table, repetitions=1)
    scen = ex.trial_scenario(e, e.trials()[0])
    assert (scen.name, scen.soc0_norm, scen.profile[0].demand_W) == ("inline", 0.5, 150e3)
    assert scen.failures[0].t_s == 10.0
    bad = Experiment("bad", factors={"cues": [True, False]}, scenario={"initial": {"soc": 1}})
    with pytest.raises(UserError, match=r"field 'initial\.soc': unknown field"):
        run_experiment(bad, "never-made", progress=False)  # before any trial or directory
    assert not (tmp_path / "never-made").exists()


def test_explicit_seeds_are_common_to_all_conditions(tmp_path, capsys):
    e = parse_experiment(GOOD.replace("repetitions = 2", "seeds = [5, 9]"), "s.toml")
    assert e.repetitions == 2
    by_rep = {}
    for t in e.trials():
        by_rep.setdefault(t.rep, set()).add(t.seed)
    assert by_rep == {0: {5}, 1: {9}}
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace("repetitions = 2", "repetitions = 3\nseeds = [5, 9]"))
    assert cli.main(["experiment", str(path), "--quiet"]) == 2
    assert "seeds: 2 seeds for 3 repetitions" in capsys.readouterr().err
