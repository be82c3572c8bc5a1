"""The report: Markdown and HTML, with the tables and the figure."""

from __future__ import annotations

import html
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cosim.experiments.definition import METRICS, PLOT_METRICS, Experiment, condition_label
from cosim.experiments.plots import plot_metrics, plot_overview
from cosim.experiments.results import atomic_write, write_results
from cosim.experiments.stats import effects, level_name, summarize


def _fmt(v: Any, digits: int = 3) -> str:
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        if v != 0 and (abs(v) >= 1e4 or abs(v) < 1e-3):
            return f"{v:.3g}"
        return (
            f"{v:.{digits}g}" if abs(v) < 1 else f"{v:.{max(digits, 1)}f}".rstrip("0").rstrip(".")
        )
    return str(v)


def report_markdown(
    exp: Experiment,
    rows: Sequence[Mapping[str, Any]],
    total: int,
    summary: Sequence[Mapping[str, Any]],
    eff: Sequence[Mapping[str, Any]],
    figure: str | None,
) -> str:
    conds = exp.conditions()
    n_ok = len(rows)
    signals = sorted({str(r.get("response_signal", "intent")) for r in rows}) or ["intent"]
    signal = " or ".join(
        "pilot's intended position" if x == "intent" else "lever position" for x in signals
    )
    lines = [
        f"# Experiment report: {exp.name}",
        "",
        exp.description.strip() or "",
        "",
        f"- definition: `{exp.source}` (digest {exp.digest()})",
        "- factors: "
        + "; ".join(
            f"{k} = {', '.join(level_name(v) for v in vs)}" for k, vs in exp.factors.items()
        ),
        f"- conditions: {len(conds)}; repetitions: {exp.repetitions}; trials: {n_ok} of {total} completed",
        f"- seed: {exp.seed}; order: {exp.order}; scenario: {exp.scenario if isinstance(exp.scenario, str) else 'inline table'}",
        f"- response window {exp.metrics.response_window_s:g} s; response = the {signal} "
        f"{exp.metrics.response_drop_m * 1e3:g} mm aft of its peak since the cue's onset",
        "",
    ]
    if figure:
        lines += [f"![{exp.name}]({figure})", ""]
    lines = [ln for i, ln in enumerate(lines) if ln or (i and lines[i - 1])]
    lines += ["## Conditions", "", "| # | condition | trials |", "|---|---|---|"]
    counts: dict[int, int] = {}
    for r in rows:
        counts[int(r["condition_index"])] = counts.get(int(r["condition_index"]), 0) + 1
    for ci, c in enumerate(conds):
        lines.append(f"| {ci} | {condition_label(c)} | {counts.get(ci, 0)} |")
    lines += [
        "",
        "## Means and 95 % confidence intervals",
        "",
        "Mean [95 % CI of the mean, Student t] over the condition's trials.",
        "",
    ]
    labels = [condition_label(c) for c in conds]
    lines.append("| metric | " + " | ".join(labels) + " |")
    lines.append("|---" * (len(labels) + 1) + "|")
    by = {(s["condition"], s["metric"]): s for s in summary}
    for m in METRICS:
        cells = []
        for lab in labels:
            s = by[(lab, m)]
            if s["n"] == 0:
                cells.append("-")
            elif math.isfinite(s["ci_lo"]):
                cells.append(f"{_fmt(s['mean'])} [{_fmt(s['ci_lo'])}, {_fmt(s['ci_hi'])}]")
            else:
                cells.append(_fmt(s["mean"]))
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    if eff:
        lines += [
            "",
            f"## Effect sizes: {eff[0]['contrast']}",
            "",
            "Difference of means (first level minus second), Cohen's d with the pooled SD, "
            "Hedges' g (d times 1 - 3/(4(n_a + n_b) - 9)) and Welch's t-test p, for the key "
            "metrics; `effects.csv` has every metric.",
            "",
            "| stratum | metric | n | diff | d | g | p |",
            "|---|---|---|---|---|---|---|",
        ]
        for e in eff:
            if e["metric"] not in PLOT_METRICS or (e["n_a"] == 0 and e["n_b"] == 0):
                continue
            lines.append(
                f"| {e['stratum']} | {e['metric']} | {e['n_a']}+{e['n_b']} | {_fmt(e['diff'])} | "
                f"{_fmt(e['d'])} | {_fmt(e['g'])} | {_fmt(e['p_welch'])} |"
            )
    lines += ["", "## Metrics", ""]
    lines += [f"- `{m}`: {d}" for m, d in METRICS.items()]
    lines += [
        "",
        "One row per trial is in `results.csv`; `summary.csv` and `effects.csv` hold these tables.",
        "",
    ]
    return "\n".join(lines)


def _md_to_html(md: str, title: str) -> str:
    """A plain HTML rendering of the report's markdown (headings, lists, tables, images)."""
    out = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto}"
        "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:2px 6px}"
        "img{max-width:100%}</style></head><body>",
    ]
    in_table = in_list = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                out.append("<table>")
                in_table = True
                out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cells) + "</tr>")
                continue
            out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if line.startswith("- "):
            if not in_list:
                out.append("<ul>")
                in_list = True
            out.append(f"<li>{_inline(line[2:])}</li>")
            continue
        if in_list:
            out.append("</ul>")
            in_list = False
        m = re.match(r"!\[(.*)\]\((.*)\)", line)
        if m:
            out.append(f"<img alt='{html.escape(m.group(1))}' src='{html.escape(m.group(2))}'>")
        elif line.startswith("## "):
            out.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            out.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    if in_table:
        out.append("</table>")
    if in_list:
        out.append("</ul>")
    out.append("</body></html>")
    return "\n".join(out)


def _inline(s: str) -> str:
    return re.sub(r"`([^`]*)`", r"<code>\1</code>", html.escape(s))


def write_report(
    exp: Experiment, out: Path, rows: Sequence[Mapping[str, Any]], total: int
) -> tuple[Path, Path | None]:
    summary = summarize(exp, rows)
    eff = effects(exp, rows)
    _write_table(out / "summary.csv", summary)
    _write_table(out / "effects.csv", eff)
    fig = None
    if rows:
        try:
            fig = plot_overview(exp, rows, out / f"{exp.name}.png")
            plot_metrics(exp, rows, out / "plots")
        except ImportError:  # pragma: no cover - matplotlib is a dependency
            fig = None
    md = report_markdown(exp, rows, total, summary, eff, fig.name if fig else None)
    path = out / "report.md"
    atomic_write(path, md)
    atomic_write(out / "report.html", _md_to_html(md, f"Experiment {exp.name}"))
    return path, fig


def _write_table(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    write_results(path, rows)
