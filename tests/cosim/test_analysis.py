"""The report's analysis: a factor with three levels is compared in all three pairs plus an
omnibus test (none silently dropped), a design whose seeds are shared across conditions is
analysed with the seed as a random effect and says so, every p is Holm-adjusted over the
table, and the notice table and its markdown carry n for every cell."""

from __future__ import annotations

import random

from cosim.experiments.analysis import (
    comparisons,
    comparisons_markdown,
    episode_rows,
    notice,
    notice_markdown,
)


def rows(shared: bool):
    rng = random.Random(4)
    out = []
    for hand_i, hand in enumerate("abc"):
        for rep in range(4):
            seed = rep if shared else 100 * hand_i + rep
            y = 3.0 * hand_i + (rep if shared else 0.0) + rng.gauss(0.0, 0.5)
            out.append({"seed": seed, "hand": hand, "m": y, "episodes": [
                {"kind": "beyond_powera", "onset_s": 1.0, "duration_s": 20.0, "notice_s": y + 1,
                 "noticed": True, "missed": False, "channel": "visual", "percept": "display",
                 "response": "percept"}]})  # fmt: skip
    return out


def test_three_levels_all_pairs_and_omnibus_holm_adjusted():
    comps = comparisons({"hand": ["a", "b", "c"]}, rows(False), ["m"])
    assert [c["contrast"] for c in comps] == [
        "all 3 levels", "hand=a vs hand=b", "hand=a vs hand=c", "hand=b vs hand=c",
    ]  # fmt: skip
    assert comps[0]["method"] == "one-way ANOVA"
    assert all(c["method"].startswith("Welch") for c in comps[1:])
    assert all(c["p_holm"] >= c["p"] for c in comps)
    md = "\n".join(comparisons_markdown(comps, "seed"))
    assert "hand=b vs hand=c" in md and "4 tests" in md


def test_shared_seeds_analysed_with_the_seed_as_random_effect():
    comps = comparisons({"hand": ["a", "b", "c"]}, rows(True), ["m"])
    assert comps[0]["method"].startswith("Friedman on 4 seeds")
    assert all(c["method"] == "mixed model, seed as random effect" for c in comps[1:])
    md = "\n".join(comparisons_markdown(comps, "seed"))
    assert "mixed model, seed as random effect" in md


def test_notice_table_has_n_in_every_cell():
    eps = episode_rows(["hand"], rows(False))
    table = notice({"hand": ["a", "b", "c"]}, eps)
    assert [(r["hand"], r["n"]) for r in table] == [("a", 4), ("b", 4), ("c", 4)]
    md = "\n".join(notice_markdown({"hand": ["a", "b", "c"]}, table, [], 10.0))
    assert "| beyond_powera | c | 4 |" in md
