"""Statistics over the rows: descriptive statistics, 95 % CIs, effect sizes by condition."""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from cosim.experiments.definition import METRICS, Experiment, condition_label


def finite_floats(values: Iterable[Any]) -> list[float]:
    out = []
    for v in values:
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, (int, float)) and math.isfinite(v):
            out.append(float(v))
    return out


def describe(values: Iterable[Any]) -> dict[str, float]:
    """n, mean, sd (n-1) and the 95 % confidence interval of the mean (Student t), over the
    finite numbers in `values` (missing and non-finite ones skipped)."""
    from scipy import stats

    xs = finite_floats(values)
    n = len(xs)
    if n == 0:
        return {"n": 0, "mean": math.nan, "sd": math.nan, "ci_lo": math.nan, "ci_hi": math.nan}
    mean = sum(xs) / n
    if n == 1:
        return {"n": 1, "mean": mean, "sd": math.nan, "ci_lo": math.nan, "ci_hi": math.nan}
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return {"n": n, "mean": mean, "sd": sd, "ci_lo": mean - half, "ci_hi": mean + half}


def effect_size(a: Iterable[Any], b: Iterable[Any]) -> dict[str, float]:
    """Cohen's d (pooled SD) and Hedges' g (small-sample corrected) of a against b, and Welch's p."""
    from scipy import stats

    xa, xb = finite_floats(a), finite_floats(b)
    na, nb = len(xa), len(xb)
    out = {
        "n_a": na,
        "n_b": nb,
        "diff": math.nan,
        "d": math.nan,
        "g": math.nan,
        "p_welch": math.nan,
    }
    if na < 2 or nb < 2:
        return out
    ma, mb = sum(xa) / na, sum(xb) / nb
    va = sum((x - ma) ** 2 for x in xa) / (na - 1)
    vb = sum((x - mb) ** 2 for x in xb) / (nb - 1)
    sp = math.sqrt(((na - 1) * va + (nb - 1) * vb) / (na + nb - 2))
    out["diff"] = ma - mb
    if sp > 0:
        d = (ma - mb) / sp
        j = 1.0 - 3.0 / (4.0 * (na + nb) - 9.0)
        out["d"], out["g"] = d, d * j
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # near-identical samples
            out["p_welch"] = float(stats.ttest_ind(xa, xb, equal_var=False).pvalue)
    return out


def level_name(v: Any) -> str:
    if isinstance(v, bool):
        return "on" if v else "off"
    return str(v)


def summarize(exp: Experiment, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per condition and metric: n, mean, sd, 95 % CI."""
    out = []
    by_cond: dict[int, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_cond.setdefault(int(r["condition_index"]), []).append(r)
    for ci, cond in enumerate(exp.conditions()):
        rs = by_cond.get(ci, [])
        for m in METRICS:
            s = describe([r.get(m) for r in rs])
            out.append({"condition": condition_label(cond), "metric": m, **s})
    return out


def effects(exp: Experiment, rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The contrast factor's first level against its second, overall and within each stratum
    of the other factors."""
    f = exp.contrast
    la, lb = exp.factors[f][0], exp.factors[f][1]
    others = [k for k in exp.factors if k != f]
    strata: list[tuple[str, dict[str, Any] | None]] = [("all", None)]
    for combo in itertools.product(*[exp.factors[k] for k in others]):
        strata.append(
            (
                condition_label(dict(zip(others, combo, strict=True))),
                dict(zip(others, combo, strict=True)),
            )
        )
    if not others:
        strata = strata[:1]
    out = []
    for name, sel in strata:
        rs = [
            r for r in rows if sel is None or all(same_level(r.get(k), v) for k, v in sel.items())
        ]
        for m in METRICS:
            a = [r.get(m) for r in rs if same_level(r.get(f), la)]
            b = [r.get(m) for r in rs if same_level(r.get(f), lb)]
            e = effect_size(a, b)
            out.append(
                {
                    "stratum": name,
                    "metric": m,
                    "contrast": f"{f}={level_name(la)} vs {f}={level_name(lb)}",
                    **e,
                }
            )
    return out


def same_level(a: Any, b: Any) -> bool:
    """A row's factor value equals a level (booleans are not numbers here)."""
    return isinstance(a, bool) == isinstance(b, bool) and a == b
