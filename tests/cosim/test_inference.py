"""Statistics that fit the design: Holm and Wilson against their closed forms, bootstrap
intervals that stay within a measure's bounds, a mixed model (seed as random effect) on shared
seeds whose estimate is the paired difference, Welch on independent trials as scipy computes
it, every level of a three-level factor compared, and absurd effect sizes flagged."""

from __future__ import annotations

import math
import random

import pytest
from scipy import stats

from cosim.experiments.inference import (
    bootstrap_mean_ci,
    compare,
    describe,
    holm,
    level_pairs,
    omnibus,
    wilson,
)


def test_holm_against_a_hand_computation():
    # sorted: 0.01 x 3 = 0.03, 0.03 x 2 = 0.06, 0.04 x 1 = 0.04 -> monotone: 0.03, 0.06, 0.06
    assert holm([0.01, 0.04, 0.03, math.nan]) == pytest.approx(
        [0.03, 0.06, 0.06, math.nan], nan_ok=True
    )


def test_wilson_against_its_closed_form():
    z = stats.norm.ppf(0.975)
    for k, n in [(0, 15), (3, 15), (15, 15)]:
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        assert wilson(k, n) == pytest.approx((centre - half, centre + half), abs=1e-12)
    assert all(math.isnan(x) for x in wilson(0, 0))


def test_a_count_interval_stays_non_negative_where_a_t_interval_does_not():
    counts = [0, 0, 0, 0, 3]
    lo, hi = bootstrap_mean_ci(counts)
    assert 0.0 <= lo <= 0.6 <= hi <= 3.0
    t_lo = 0.6 - stats.t.ppf(0.975, 4) * stats.tstd(counts) / math.sqrt(5)
    assert t_lo < 0  # what the old report printed
    d = describe(counts)
    assert d["n"] == 5 and d["ci_lo"] == lo


def rows_shared_seeds(n_seeds=10, effect=0.5, seed_sd=5.0, noise=0.3):
    rng = random.Random(1)
    rows = []
    for s in range(n_seeds):
        base = rng.gauss(0.0, seed_sd)
        for lev in (True, False):
            y = base + (effect if lev else 0.0) + rng.gauss(0.0, noise)
            rows.append({"seed": s, "cues": lev, "m": y})
    return rows


def test_shared_seeds_are_analysed_with_a_mixed_model_whose_estimate_is_the_paired_difference():
    rows = rows_shared_seeds()
    out = compare(rows, "cues", True, False, "m")
    assert out["method"].startswith("mixed model, seed")
    by = {(r["seed"], r["cues"]): r["m"] for r in rows}
    diffs = [by[(s, True)] - by[(s, False)] for s in range(10)]
    assert out["diff"] == pytest.approx(sum(diffs) / 10, abs=1e-6)
    assert out["p"] < 0.05
    # Welch, ignoring the pairing, sees nothing through the seeds' spread
    welch = stats.ttest_ind(
        [r["m"] for r in rows if r["cues"]],
        [r["m"] for r in rows if not r["cues"]],
        equal_var=False,
    )
    assert welch.pvalue > 0.5
    paired = stats.ttest_rel(
        [by[(s, True)] for s in range(10)], [by[(s, False)] for s in range(10)]
    )
    assert out["p"] == pytest.approx(paired.pvalue, rel=1.0)  # z against t: same order


def test_independent_trials_get_welch_as_scipy_computes_it():
    rng = random.Random(2)
    rows = [
        {"seed": i, "cues": i % 2 == 0, "m": rng.gauss(1.0 if i % 2 else 2.0, 1.0)}
        for i in range(20)
    ]
    out = compare(rows, "cues", True, False, "m")
    ref = stats.ttest_ind(
        [r["m"] for r in rows if r["cues"]],
        [r["m"] for r in rows if not r["cues"]],
        equal_var=False,
    )
    assert out["method"].startswith("Welch")
    assert out["p"] == pytest.approx(ref.pvalue, rel=1e-12)
    assert (out["n_a"], out["n_b"]) == (10, 10)


def test_three_levels_all_pairs_and_an_omnibus_as_scipy_computes_it():
    rng = random.Random(3)
    levels = ["a", "b", "c"]
    rows = [{"seed": i, "hand": levels[i % 3], "m": rng.gauss(i % 3, 1.0)} for i in range(30)]
    assert level_pairs(levels) == [("a", "b"), ("a", "c"), ("b", "c")]
    p, method = omnibus(rows, "hand", levels, "m")
    groups = [[r["m"] for r in rows if r["hand"] == lv] for lv in levels]
    assert method == "one-way ANOVA" and p == pytest.approx(stats.f_oneway(*groups).pvalue)


def test_an_absurd_effect_size_is_flagged_degenerate():
    rows = rows_shared_seeds(effect=5.0, seed_sd=0.0, noise=0.01)
    out = compare(rows, "cues", True, False, "m", unit="none")
    assert abs(out["d"]) > 100 and out["degenerate"]
    assert not compare(rows_shared_seeds(), "cues", True, False, "m")["degenerate"]
