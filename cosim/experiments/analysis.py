"""The analysis an experiment's report is made of: episodes, time to notice, comparisons.

- `episodes.csv`: one row per cue episode of every trial (the trial's ids and factor levels,
  onset, duration, time to notice, the channel and percept that led to it, noticed, missed).
- `notice.csv`: per cue kind x condition, n, Kaplan-Meier median time to notice with its 95 %
  interval and the miss fraction (Wilson interval); with a log-rank test of the contrast
  factor's levels within each combination of the others in the report.
- `comparisons.csv`: for every factor with two levels or more, every pair of levels on the
  key metrics, with n, the difference, Cohen's d and Hedges' g, p and the method that fits the
  design (a mixed model when seeds or participants are shared, else Welch), Holm-adjusted over
  the whole table, and a degenerate flag; an omnibus test for three levels or more.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

from cosim.experiments.inference import compare, holm, level_pairs, omnibus
from cosim.experiments.notice import NOTICE_COLUMNS, notice_table, survival_time

KEY_METRICS = (
    "time_beyond_powera_s",
    "energy_beyond_powera_kJ",
    "cues_missed",
    "soc_min_norm",
    "mean_force_N",
    "effort_N_s",
)
"""Metrics compared in `comparisons.csv` (every metric is in `summary.csv`)."""

EPISODE_COLUMNS = (
    "kind",
    "onset_s",
    "duration_s",
    "notice_s",
    "channel",
    "percept",
    "noticed",
    "missed",
    "response",
)


def level_name(v: Any) -> str:
    if isinstance(v, bool):
        return "on" if v else "off"
    return str(v)


def unit_of(rows: Sequence[Mapping[str, Any]]) -> str:
    """The unit shared across conditions: the participant when rows have one, else the seed."""
    return "participant" if any(r.get("participant") for r in rows) else "seed"


def episode_rows(factors: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Every trial's episodes, each with the trial's ids and factor levels."""
    out = []
    for r in rows:
        for ep in r.get("episodes") or ():
            head = {k: r.get(k) for k in ("trial_id", "condition", "rep", "seed")}
            if r.get("participant"):
                head["participant"] = r["participant"]
            head.update({f: r.get(f) for f in factors})
            head["ablation"] = r.get("ablation", "none")
            out.append({**head, **{k: ep.get(k) for k in EPISODE_COLUMNS}})
    return out


def notice(
    factors: Mapping[str, Sequence[Any]], episodes: Sequence[Mapping[str, Any]]
) -> list[dict[str, Any]]:
    return notice_table(episodes, factors)


def logrank(
    factors: Mapping[str, Sequence[Any]],
    contrast: str,
    episodes: Sequence[Mapping[str, Any]],
) -> list[dict[str, Any]]:
    """Log-rank p of the contrast's levels, per cue kind x combination of the other factors."""
    import numpy as np
    from statsmodels.duration.survfunc import survdiff

    others = [k for k in factors if k != contrast]
    out = []
    kinds = sorted({e["kind"] for e in episodes})
    for kind in kinds:
        for combo in itertools.product(*[factors[k] for k in others]):
            sel = [
                e
                for e in episodes
                if e["kind"] == kind
                and all(_same(e.get(k), v) for k, v in zip(others, combo, strict=True))
            ]
            groups = [repr(e.get(contrast)) for e in sel]
            p = math.nan
            if len(set(groups)) >= 2 and any(e.get("noticed") for e in sel):
                tv = [survival_time(e) for e in sel]
                with warnings.catch_warnings(), np.errstate(all="ignore"):
                    warnings.simplefilter("ignore")
                    try:
                        _, p = survdiff(
                            np.array([t for t, _ in tv]),
                            np.array([s for _, s in tv]),
                            np.array(groups),
                        )
                    except (ValueError, np.linalg.LinAlgError):
                        p = math.nan
            label = ", ".join(f"{k}={level_name(v)}" for k, v in zip(others, combo, strict=True))
            out.append({"kind": kind, "stratum": label or "all", "p_logrank": float(p)})
    return out


def comparisons(
    factors: Mapping[str, Sequence[Any]],
    rows: Sequence[Mapping[str, Any]],
    metrics: Sequence[str] = KEY_METRICS,
) -> list[dict[str, Any]]:
    """Every pair of levels of every factor on `metrics`, Holm-adjusted over the table."""
    unit = unit_of(rows)
    out: list[dict[str, Any]] = []
    for f, levels in factors.items():
        if len(levels) < 2:
            continue
        others = [k for k in factors if k != f and len(factors[k]) > 1]
        for m in metrics:
            if len(levels) > 2:
                p, method = omnibus(rows, f, levels, m, unit)
                out.append(
                    {"factor": f, "metric": m, "contrast": f"all {len(levels)} levels",
                     "n_a": sum(1 for r in rows if r.get(f) is not None), "n_b": "",
                     "diff": math.nan, "d": math.nan, "g": math.nan, "p": p,
                     "method": method, "degenerate": False}
                )  # fmt: skip
            for a, b in level_pairs(levels):
                c = compare(rows, f, a, b, m, unit, others)
                contrast = f"{f}={level_name(a)} vs {f}={level_name(b)}"
                out.append({"factor": f, "metric": m, "contrast": contrast, **c})
    for r, p in zip(out, holm([r["p"] for r in out]), strict=True):
        r["p_holm"] = p
    return out


def _same(a: Any, b: Any) -> bool:
    return isinstance(a, bool) == isinstance(b, bool) and a == b


def fmt(v: Any, digits: int = 3) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        if v != 0 and (abs(v) >= 1e4 or abs(v) < 1e-3):
            return f"{v:.2g}"
        return f"{v:.{digits}g}" if abs(v) < 1 else f"{v:.2f}".rstrip("0").rstrip(".")
    return str(v)


def notice_markdown(
    factors: Mapping[str, Sequence[Any]],
    table: Sequence[Mapping[str, Any]],
    tests: Sequence[Mapping[str, Any]],
    window_s: float,
) -> list[str]:
    names = list(factors)
    lines = [
        "## Time to notice each cue (from percepts)",
        "",
        "A cue is noticed at the pilot's first decision on a percept of it (a glance at the "
        "display showing it, or a felt wall or graininess) during the episode; movement alone "
        "never counts. Episodes not noticed are censored at their end. Median: Kaplan-Meier, "
        "95 % interval Brookmeyer-Crowley (cloglog); '-' = not reached or not estimable. "
        f"Miss: not noticed within {window_s:g} s (Wilson 95 % interval). `notice.csv` holds "
        "this table, `episodes.csv` every episode.",
        "",
        "| cue | " + " | ".join(names) + " | n | median s [95 %] | miss fraction [95 %] |",
        "|---" * (len(names) + 4) + "|",
    ]
    for r in table:
        levels = " | ".join(level_name(r[n]) for n in names)
        med = f"{fmt(r['median_s'])} [{fmt(r['ci_low_s'])}, {fmt(r['ci_high_s'])}]"
        miss = f"{fmt(r['miss_fraction'])} [{fmt(r['miss_ci_low'])}, {fmt(r['miss_ci_high'])}]"
        lines.append(f"| {r['kind']} | {levels} | {r['n']} | {med} | {miss} |")
    if tests:
        lines += ["", "Log-rank test of the contrast's levels (time to notice, censored):", ""]
        lines += ["| cue | stratum | p |", "|---|---|---|"]
        lines += [f"| {t['kind']} | {t['stratum']} | {fmt(t['p_logrank'])} |" for t in tests]
    return [*lines, ""]


def comparisons_markdown(comps: Sequence[Mapping[str, Any]], unit: str) -> list[str]:
    methods = sorted({c["method"] for c in comps if c["method"]})
    lines = [
        "## Comparisons",
        "",
        f"Every pair of levels of every factor (an omnibus test first for three levels or more), "
        f"on the key metrics; the unit shared across conditions is the {unit}. Methods used: "
        f"{'; '.join(methods) or '-'}. p is Holm-adjusted over the whole table ({len(comps)} "
        "tests; unadjusted in `comparisons.csv`). An effect size beyond |d| = 5, or a "
        "difference with no spread at all, is a degenerate design (the model pilot varies far "
        "less than people do) and is not reported as a finding.",
        "",
        "| contrast | metric | n | diff | g | p (Holm) | method |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in comps:
        n = f"{c['n_a']}+{c['n_b']}" if c["n_b"] != "" else str(c["n_a"])
        if c["degenerate"]:
            g, p = "degenerate", "-"
        else:
            g, p = fmt(c["g"]), fmt(c["p_holm"])
        lines.append(
            f"| {c['contrast']} | {c['metric']} | {n} | {fmt(c['diff'])} | {g} | {p} | "
            f"{c['method']} |"
        )
    return [*lines, ""]


__all__ = [
    "EPISODE_COLUMNS",
    "KEY_METRICS",
    "NOTICE_COLUMNS",
    "comparisons",
    "comparisons_markdown",
    "episode_rows",
    "logrank",
    "notice",
    "notice_markdown",
    "unit_of",
]
