"""Human sessions: the Williams square puts every condition in every position equally often
and balances first-order carry-over, participants get its rows in turn, and the NASA-TLX form
takes six 0-100 ratings (raw TLX = their mean) and names a bad one."""

from __future__ import annotations

import itertools
from collections import Counter

import pytest

from cosim.contracts.errors import UserError
from cosim.experiments.sessions import ask_tlx, parse_tlx, participant_order, williams_rows


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_williams_square_is_balanced(n):
    rows = williams_rows(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    for pos in range(n):  # every condition in every position equally often
        counts = Counter(row[pos] for row in rows)
        assert len(set(counts.values())) == 1 and len(counts) == n
    pairs = Counter(p for row in rows for p in itertools.pairwise(row))
    assert len(pairs) == n * (n - 1) and len(set(pairs.values())) == 1  # carry-over balanced


def test_participants_take_the_rows_in_turn():
    items = ["A", "B", "C", "D"]
    orders = [participant_order(items, k) for k in range(5)]
    assert orders[0] == ["A", "B", "D", "C"]
    assert orders[4] == orders[0] and len({tuple(o) for o in orders[:4]}) == 4


def test_tlx_raw_score_and_a_bad_rating_named():
    scores = {"mental": 70, "physical": 40, "temporal": 55, "performance": 20,
              "effort": 60, "frustration": 15}  # fmt: skip
    assert parse_tlx(scores)["raw"] == pytest.approx(260 / 6)
    with pytest.raises(UserError, match=r"effort = 140"):
        parse_tlx({**scores, "effort": 140})
    answers = iter(["x", "70", "40", "120", "55", "20", "60", "15"])
    out = []
    tlx = ask_tlx(lambda: next(answers), out.append)
    assert tlx["temporal"] == 55 and tlx["raw"] == pytest.approx(260 / 6)
    assert sum("0 to 100, please" in s for s in out) == 2
