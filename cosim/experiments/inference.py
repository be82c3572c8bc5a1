"""Statistics that fit an experiment's design.

- **Intervals that respect their bounds**: a mean's 95 % interval is a percentile bootstrap
  (scipy.stats.bootstrap, a fixed generator), so a time or a count never gets a negative bound;
  a proportion gets Wilson's interval (statsmodels' `proportion_confint`).
- **Shared units**: when the same seed (common random numbers) or the same participant appears
  under every level of the compared factor, the levels are compared *within* units: a linear
  mixed model with the unit as a random intercept (statsmodels `MixedLM`, the other factors as
  fixed effects), falling back to a paired t-test on the unit means when the model cannot be
  fitted. Otherwise Welch's t-test. Each comparison says which.
- **Every level**: a factor with more than two levels is compared in all pairs, with an omnibus
  test (one-way ANOVA, or Friedman's test when units are shared); every p of a table is Holm
  corrected (statsmodels `multipletests`).
- **Degenerate designs**: an effect size beyond `DEGENERATE_D` (the trials vary far less than
  people do) or with no spread at all is flagged, not reported as a finding.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

DEGENERATE_D = 5.0
"""|d| above this is flagged as a degenerate design: Cohen's benchmarks call 0.8 large, and
human-factors effects above 3 are rare; a model pilot with little trial-to-trial noise gives
tens."""


def finite(values: Sequence[Any]) -> list[float]:
    out = []
    for v in values:
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, (int, float)) and math.isfinite(v):
            out.append(float(v))
    return out


def wilson(k: int, n: int, alpha: float = 0.05) -> tuple[float, float]:
    """Wilson score interval of the proportion k/n (NaN for n = 0)."""
    from statsmodels.stats.proportion import proportion_confint

    if n <= 0:
        return math.nan, math.nan
    lo, hi = proportion_confint(k, n, alpha=alpha, method="wilson")
    return float(lo), float(hi)


def bootstrap_mean_ci(values: Sequence[Any], n_resamples: int = 2000) -> tuple[float, float]:
    """Percentile bootstrap 95 % interval of the mean (NaN for fewer than 2 values)."""
    import numpy as np
    from scipy import stats

    xs = finite(values)
    if len(xs) < 2:
        return math.nan, math.nan
    if max(xs) == min(xs):
        return xs[0], xs[0]
    res = stats.bootstrap(
        (np.asarray(xs),),
        np.mean,
        n_resamples=n_resamples,
        method="percentile",
        rng=np.random.default_rng(0),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def describe(values: Sequence[Any]) -> dict[str, float]:
    """n, mean, sd (n-1), and the bootstrap 95 % interval of the mean."""
    xs = finite(values)
    n = len(xs)
    if n == 0:
        return {"n": 0, "mean": math.nan, "sd": math.nan, "ci_lo": math.nan, "ci_hi": math.nan}
    mean = sum(xs) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1)) if n > 1 else math.nan
    lo, hi = bootstrap_mean_ci(xs)
    return {"n": n, "mean": mean, "sd": sd, "ci_lo": lo, "ci_hi": hi}


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-adjusted p values (NaN stays NaN)."""
    from statsmodels.stats.multitest import multipletests

    idx = [i for i, p in enumerate(pvalues) if isinstance(p, float) and math.isfinite(p)]
    out = [math.nan] * len(pvalues)
    if idx:
        adj = multipletests([pvalues[i] for i in idx], method="holm")[1]
        for i, p in zip(idx, adj, strict=True):
            out[i] = float(p)
    return out


def _same(a: Any, b: Any) -> bool:
    return isinstance(a, bool) == isinstance(b, bool) and a == b


def shared_units(rows: Sequence[Mapping[str, Any]], factor: str, unit: str) -> bool:
    """True when some unit (a seed, a participant) appears under two levels of `factor`."""
    seen: dict[Any, set[str]] = {}
    for r in rows:
        u = r.get(unit)
        if u in (None, ""):
            continue
        seen.setdefault(u, set()).add(repr(r.get(factor)))
    return any(len(v) > 1 for v in seen.values())


def _unit_means(
    rows: Sequence[Mapping[str, Any]], factor: str, level: Any, metric: str, unit: str
) -> dict[Any, float]:
    acc: dict[Any, list[float]] = {}
    for r in rows:
        if _same(r.get(factor), level):
            acc.setdefault(r.get(unit), []).extend(finite([r.get(metric)]))
    return {u: sum(v) / len(v) for u, v in acc.items() if v}


def _mixed(
    rows: Sequence[Mapping[str, Any]],
    factor: str,
    a: Any,
    b: Any,
    metric: str,
    unit: str,
    others: Sequence[str],
) -> tuple[float, float] | None:
    """Mixed model metric ~ level + other factors, random intercept per unit: (diff a-b, p)."""
    import numpy as np
    import statsmodels.formula.api as smf
    from pandas import DataFrame

    data = [
        {
            "y": float(r[metric]),
            "lev": 1.0 if _same(r.get(factor), a) else 0.0,
            "unit": str(r.get(unit)),
            **{f"o{i}": str(r.get(o)) for i, o in enumerate(others)},
        }
        for r in rows
        if (_same(r.get(factor), a) or _same(r.get(factor), b)) and finite([r.get(metric)])
    ]
    df = DataFrame(data)
    if len(df) < 4 or df["y"].std() == 0:
        return None
    varying = [f"C(o{i})" for i in range(len(others)) if df[f"o{i}"].nunique() > 1]
    formula = "y ~ lev" + "".join(f" + {v}" for v in varying)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            fit = smf.mixedlm(formula, df, groups=df["unit"]).fit(reml=True)
        except (ValueError, np.linalg.LinAlgError):
            return None
    diff, p = float(fit.params["lev"]), float(fit.pvalues["lev"])
    if not (math.isfinite(diff) and math.isfinite(p)) or not fit.converged:
        return None
    return diff, p


def compare(
    rows: Sequence[Mapping[str, Any]],
    factor: str,
    a: Any,
    b: Any,
    metric: str,
    unit: str = "seed",
    others: Sequence[str] = (),
) -> dict[str, Any]:
    """Level a against level b of `factor` for `metric`: n, diff, effect size, p, method."""
    from scipy import stats

    xa = finite([r.get(metric) for r in rows if _same(r.get(factor), a)])
    xb = finite([r.get(metric) for r in rows if _same(r.get(factor), b)])
    out: dict[str, Any] = {
        "n_a": len(xa),
        "n_b": len(xb),
        "diff": math.nan,
        "d": math.nan,
        "g": math.nan,
        "p": math.nan,
        "method": "",
        "degenerate": False,
    }
    if len(xa) < 2 or len(xb) < 2:
        out["method"] = "too few trials"
        return out
    ma, mb = sum(xa) / len(xa), sum(xb) / len(xb)
    out["diff"] = ma - mb
    va = sum((x - ma) ** 2 for x in xa) / (len(xa) - 1)
    vb = sum((x - mb) ** 2 for x in xb) / (len(xb) - 1)
    sp = math.sqrt(((len(xa) - 1) * va + (len(xb) - 1) * vb) / (len(xa) + len(xb) - 2))
    if sp > 0:
        out["d"] = (ma - mb) / sp
        out["g"] = out["d"] * (1.0 - 3.0 / (4.0 * (len(xa) + len(xb)) - 9.0))
    sel = [r for r in rows if _same(r.get(factor), a) or _same(r.get(factor), b)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if shared_units(sel, factor, unit):
            mixed = _mixed(sel, factor, a, b, metric, unit, others)
            if mixed is not None:
                out["diff"], out["p"] = mixed
                out["method"] = f"mixed model, {unit} as random effect"
            else:
                ua, ub = (_unit_means(sel, factor, lv, metric, unit) for lv in (a, b))
                common = sorted(set(ua) & set(ub), key=str)
                if len(common) >= 2:
                    da = [ua[u] - ub[u] for u in common]
                    sd = math.sqrt(sum((x - sum(da) / len(da)) ** 2 for x in da) / (len(da) - 1))
                    if sd > 0:
                        out["p"] = float(
                            stats.ttest_rel([ua[u] for u in common], [ub[u] for u in common]).pvalue
                        )
                        out["d"] = (sum(da) / len(da)) / sd
                        out["g"] = out["d"]
                out["method"] = f"paired t on {len(common)} {unit} means"
        else:
            if sp > 0:
                out["p"] = float(stats.ttest_ind(xa, xb, equal_var=False).pvalue)
            out["method"] = "Welch t (independent trials)"
    d = out["d"]
    out["degenerate"] = bool(
        (isinstance(d, float) and math.isfinite(d) and abs(d) > DEGENERATE_D)
        or (sp == 0 and ma != mb)
    )
    return out


def omnibus(
    rows: Sequence[Mapping[str, Any]],
    factor: str,
    levels: Sequence[Any],
    metric: str,
    unit: str = "seed",
) -> tuple[float, str]:
    """p of "all levels alike" for a factor with 3+ levels: ANOVA, or Friedman on shared units."""
    from scipy import stats

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if shared_units(rows, factor, unit):
            means = [_unit_means(rows, factor, lv, metric, unit) for lv in levels]
            common = sorted(set.intersection(*(set(m) for m in means)), key=str)
            if len(common) < 2:
                return math.nan, "Friedman (too few shared units)"
            try:
                p = stats.friedmanchisquare(*[[m[u] for u in common] for m in means]).pvalue
            except ValueError:
                return math.nan, "Friedman"
            return float(p), f"Friedman on {len(common)} {unit}s"
        groups = [
            finite([r.get(metric) for r in rows if _same(r.get(factor), lv)]) for lv in levels
        ]
        if any(len(g) < 2 for g in groups):
            return math.nan, "one-way ANOVA (too few trials)"
        return float(stats.f_oneway(*groups).pvalue), "one-way ANOVA"


def level_pairs(levels: Sequence[Any]) -> list[tuple[Any, Any]]:
    """Every pair of levels, in the order given (first against second, first against third...)."""
    return list(itertools.combinations(levels, 2))
