"""A small experiment end to end with real in-process missions: Ctrl-C part way keeps the
finished trials and the rerun skips them; the report states the conditions and counts; the
results (read with pandas) are identical for the same seed with one worker or two."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from cosim.experiments.definition import load_experiment
from cosim.experiments.runner import run_experiment

SMALL = """
name = "small"
description = "Two cue conditions x two hand sets, one repetition, the first 80 s of the variant."
seed = 11
repetitions = 1
scenario = "ice-failure-climb"
max_time_s = 80.0
[factors]
cues = [true, false]
hand = ["a", "c"]
"""
LABELS = ["cues=on, hand=a", "cues=on, hand=c", "cues=off, hand=a", "cues=off, hand=c"]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("exp")
    (d / "small.toml").write_text(SMALL)
    return d


@pytest.fixture(scope="module")
def interrupted_then_resumed(small):
    """Run the CLI, Ctrl-C it once the first trial is written, then resume in-process."""
    out = small / "run1"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim", "experiment", str(small / "small.toml"), "--jobs", "1",
         "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((out / "trials").glob("*.json"))) >= 1:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    kept = {p.name: p.read_bytes() for p in (out / "trials").glob("*.json")}
    result = run_experiment(load_experiment(small / "small.toml"), out, jobs=1, progress=False)
    return proc.returncode, err.decode(), kept, result


def test_interrupt_keeps_finished_trials_and_resume_skips_them(interrupted_then_resumed):
    code, err, kept, result = interrupted_then_resumed
    assert code == 130, err
    assert "interrupted" in err
    assert 1 <= len(kept) < 4
    assert result.skipped == len(kept)
    assert result.ran == 4 - len(kept)
    assert result.failed == 0
    for name, data in kept.items():  # the kept trials were not run again (wall_s would differ)
        assert (result.out_dir / "trials" / name).read_bytes() == data


def test_report_states_conditions_and_counts(interrupted_then_resumed):
    _, _, _, result = interrupted_then_resumed
    out = result.out_dir
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 4
    assert sorted(df["condition"]) == sorted(LABELS)
    assert set(df["status"]) == {"ok"}
    for col in ("time_beyond_powera_s", "reaction_time_s", "cues_missed", "lever_reversals",
                "lever_path_m", "mean_force_N", "effort_N_s", "soc_min_norm", "soc_end_norm",
                "fuel_used_kg", "force_rms_error_N"):  # fmt: skip
        assert col in df.columns
    assert (df["sim_time_s"] == 80.0).all()
    report = (out / "report.md").read_text()
    assert "conditions: 4; repetitions: 1; trials: 4 of 4 completed" in report
    for i, label in enumerate(LABELS):
        assert re.search(rf"\| {i} \| {re.escape(label)} \| 1 \|", report)
    assert "Effect sizes: cues=on vs cues=off" in report
    summary = pd.read_csv(out / "summary.csv")
    assert set(summary["condition"]) == set(LABELS) and (summary["n"] <= 1).all()
    effects = pd.read_csv(out / "effects.csv")
    assert {"all", "hand=a", "hand=c"} <= set(effects["stratum"])
    for png in (out / "small.png", out / "plots" / "time_beyond_powera_s.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<table>" in (out / "report.html").read_text()


def test_same_seed_same_results_with_two_workers(small, interrupted_then_resumed):
    _, _, _, first = interrupted_then_resumed
    again = run_experiment(load_experiment(small / "small.toml"), small / "run2", jobs=2,
                           progress=False)  # fmt: skip
    assert again.ran == 4
    a = pd.read_csv(first.out_dir / "results.csv").drop(columns=["wall_s"])
    b = pd.read_csv(again.out_dir / "results.csv").drop(columns=["wall_s"])
    pd.testing.assert_frame_equal(a, b)
    # and the cues matter in this physics: the return-force wall keeps the demand near powera
    on = a[a["cues"]]["time_beyond_powera_s"].mean()
    off = a[~a["cues"]]["time_beyond_powera_s"].mean()
    assert on < off


def test_changed_definition_refuses_the_old_directory(small, interrupted_then_resumed):
    _, _, _, first = interrupted_then_resumed
    other = small / "other.toml"
    other.write_text(SMALL.replace("seed = 11", "seed = 12"))
    from cosim.contracts.errors import UserError

    with pytest.raises(UserError, match="different definition"):
        run_experiment(load_experiment(other), first.out_dir, jobs=1, progress=False)
