"""Runs around an experiment: the built-in ablations and the sensitivity sweep.

Both run the experiment again into subdirectories of its run directory (`ablations/NAME/`,
`sensitivity/PARAM=VALUE/`), each an ordinary resumable run, and reduce them to one table:

- `ablations.csv`: the notice table (`notice.csv`'s columns) of each ablation, with a column
  `ablation` (`none` is the experiment itself), and the checks of `ablations.check_ablations`.
- `sensitivity.csv`: for each assumed figure of the pilot model and each value over its range
  (`SWEEP`), the time to notice the ICE failure with cues on and off (Kaplan-Meier medians,
  miss fractions) and the cues' effect on the time beyond the power available, so that the
  report shows how the effect moves with what was assumed.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from cosim.experiments.ablations import ABLATIONS, check_ablations
from cosim.experiments.analysis import episode_rows, fmt, level_name
from cosim.experiments.inference import compare
from cosim.experiments.notice import notice_cell, notice_table
from cosim.experiments.percept_trial import run_percept_trial
from cosim.experiments.results import atomic_write
from cosim.experiments.workload_pilot import DEFAULT_FLYING_LOAD


def _scaled_load(k: float) -> dict[str, float]:
    return {p: round(min(v * k, 0.9), 3) for p, v in DEFAULT_FLYING_LOAD.items()}


SWEEP: dict[str, tuple[tuple[str, Any], ...]] = {
    "visual.scan_interval_s": (("4", 4.0), ("8", 8.0), ("16", 16.0)),
    "haptic.wall_force_N": (("10.5", 10.5), ("13", 13.0), ("16", 16.0)),
    "visual.flying_load": (
        ("x0.5", _scaled_load(0.5)),
        ("x1", _scaled_load(1.0)),
        ("x1.3", _scaled_load(1.3)),
    ),
}
"""Assumed figures and their ranges (none was measured). Glance interval: fixation rates on
primary instruments of 3-33/min (Jones, Milton & Fitts 1949); a power display glanced at every
4-16 s (3.75-15/min) brackets the model's 8 s. Wall threshold: from just above the highest
stiction (10.2 N) to near the wall over low friction (18 N). Flying load: half to 1.3 times the
assumed shares (Wickens 2002 gives no figure; capped at 0.9)."""


def ablation_table(
    factors: Mapping[str, Sequence[Any]], runs: Mapping[str, Sequence[Mapping[str, Any]]]
) -> list[dict[str, Any]]:
    """The notice table of each ablation's rows, with the ablation's name first."""
    out = []
    for name, rows in runs.items():
        for r in notice_table(episode_rows(list(factors), rows), factors):
            out.append({"ablation": name, **r})
    return out


def run_ablations(
    exp: Any,
    out: Path,
    base_rows: Sequence[Mapping[str, Any]],
    run: Callable[..., Any],
    **kwargs: Any,
) -> tuple[list[dict[str, Any]], list[tuple[str, bool, str]]]:
    """Run each ablation but `none` (the experiment's own rows) and tabulate all four."""
    runs: dict[str, Sequence[Mapping[str, Any]]] = {"none": base_rows}
    for name in ABLATIONS[1:]:
        fn = functools.partial(run_percept_trial, ablation=name)
        res = run(exp, out / "ablations" / name, trial_fn=fn, **kwargs)
        runs[name] = res.rows
    table = ablation_table(exp.factors, runs)
    others = [k for k in exp.factors if k != "cues"]
    episodes = {name: episode_rows(list(exp.factors), rows) for name, rows in runs.items()}
    return table, check_ablations(table, others, episodes)


def sweep_point(exp: Any, param: str, value: Any, repetitions: int | None) -> Any:
    """The experiment with one pilot parameter set (and, optionally, fewer repetitions)."""
    pilot = {**dict(exp.pilot), param: value}
    changes: dict[str, Any] = {"pilot": pilot}
    if repetitions is not None:
        changes["repetitions"] = repetitions
        if exp.seeds is not None:
            changes["seeds"] = list(exp.seeds)[:repetitions]
    return dataclasses.replace(exp, **changes)


def sensitivity_row(
    param: str, label: str, rows: Sequence[Mapping[str, Any]], factors: Mapping[str, Any]
) -> dict[str, Any]:
    eps = [e for e in episode_rows(list(factors), rows) if e["kind"] == "beyond_powera"]
    on = notice_cell([e for e in eps if e.get("cues") is True])
    off = notice_cell([e for e in eps if e.get("cues") is False])
    c = compare(rows, "cues", True, False, "time_beyond_powera_s")
    return {
        "parameter": param,
        "value": label,
        "n_on": on["n"],
        "n_off": off["n"],
        "median_on_s": on["median_s"],
        "median_off_s": off["median_s"],
        "miss_on": on["miss_fraction"],
        "miss_off": off["miss_fraction"],
        "time_beyond_diff_s": c["diff"],
        "time_beyond_g": c["g"],
        "degenerate": c["degenerate"],
    }


def run_sensitivity(
    exp: Any,
    out: Path,
    run: Callable[..., Any],
    repetitions: int | None = 2,
    sweep: Mapping[str, Sequence[tuple[str, Any]]] | None = None,
    **kwargs: Any,
) -> list[dict[str, Any]]:
    """Each assumed figure over its range, the others at their defaults (one at a time)."""
    if "cues" not in exp.factors:
        return []
    table = []
    for param, values in (sweep or SWEEP).items():
        for label, value in values:
            e = sweep_point(exp, param, value, repetitions)
            res = run(e, out / "sensitivity" / f"{param}={label}", **kwargs)
            table.append(sensitivity_row(param, label, res.rows, exp.factors))
    return table


def ablations_markdown(
    table: Sequence[Mapping[str, Any]], checks: Sequence[tuple[str, bool, str]]
) -> list[str]:
    lines = [
        "## Ablations",
        "",
        "The experiment rerun with the pilot blind (no glances, touch ignored), with touch "
        "ignored (the lever still renders its patterns), and with a lever whose patterns change "
        "at random, unrelated to the powertrain. `ablations.csv` has every cell.",
        "",
        "| check | result | evidence |",
        "|---|---|---|",
    ]
    lines += [f"| {c} | {'PASS' if ok else 'FAIL'} | {ev} |" for c, ok, ev in checks]
    lines += ["", "| ablation | cue | cues | n | median s [95 %] | miss fraction |"]
    lines += ["|---|---|---|---|---|---|"]
    for r in table:
        if r["n"] == 0:
            continue
        lines.append(
            f"| {r['ablation']} | {r['kind']} | {level_name(r.get('cues', '-'))}"
            + "".join(f", {k}={level_name(v)}" for k, v in r.items() if k == "hand")
            + f" | {r['n']} | {fmt(r['median_s'])} [{fmt(r['ci_low_s'])}, "
            f"{fmt(r['ci_high_s'])}] | {fmt(r['miss_fraction'])} |"
        )
    return [*lines, ""]


def sensitivity_markdown(table: Sequence[Mapping[str, Any]], repetitions: int | None) -> list[str]:
    reps = f"{repetitions} repetitions a condition" if repetitions else "the full design"
    lines = [
        "## Sensitivity to the assumed figures",
        "",
        "Each assumed figure of the pilot model over its range (the others at their values), "
        f"{reps}, every condition: the time to notice the ICE failure (`beyond_powera`, "
        "Kaplan-Meier median, pooled over the other factors) with cues on and off, and the "
        "cues' effect on the time beyond the power available. `sensitivity.csv` has it all.",
        "",
        "| figure | value | median on s | median off s | miss on | miss off "
        "| time beyond, on - off (s) | g |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        g = "degenerate" if r["degenerate"] else fmt(r["time_beyond_g"])
        lines.append(
            f"| {r['parameter']} | {r['value']} | {fmt(r['median_on_s'])} | "
            f"{fmt(r['median_off_s'])} | {fmt(r['miss_on'])} | {fmt(r['miss_off'])} | "
            f"{fmt(r['time_beyond_diff_s'])} | {g} |"
        )
    return [*lines, ""]


def plain(v: Any) -> Any:
    """A table cell as CSV text (dicts as JSON)."""
    if isinstance(v, Mapping):
        return json.dumps(v, sort_keys=True)
    if isinstance(v, float) and not math.isfinite(v):
        return ""
    return v


def write_table(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """A CSV of `rows` (columns in first-seen order; NaN empty; dicts as JSON)."""
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: plain(v) for k, v in r.items()})
    atomic_write(path, buf.getvalue())


def run_studies(
    exp: Any,
    out: Path,
    rows: Sequence[Mapping[str, Any]],
    run: Callable[..., Any],
    ablations: bool,
    sensitivity: bool,
    sensitivity_repetitions: int | None,
    **kwargs: Any,
) -> list[str]:
    """Run the requested studies; write their CSVs; return the report's sections."""
    lines: list[str] = []
    if ablations:
        table, checks = run_ablations(exp, out, rows, run, **kwargs)
        write_table(out / "ablations.csv", table)
        lines += ablations_markdown(table, checks)
    if sensitivity:
        sens = run_sensitivity(exp, out, run, sensitivity_repetitions, **kwargs)
        write_table(out / "sensitivity.csv", sens)
        lines += sensitivity_markdown(sens, sensitivity_repetitions)
    return lines
