"""The OCV table in powertrain/data matches the published LG M50 electrode fits (Chen et al.
2020) it was made from, spans the cell's 2.5-4.2 V window and rises monotonically with SoC."""

from __future__ import annotations

import itertools

import pytest

from powertrain.battery import cell_ocv_V as table_ocv_V
from powertrain.ocv import (
    TABLE_POINTS,
    cell_ocv_V,
    graphite_ocp_V,
    load_table,
    nmc811_ocp_V,
    table_text,
)


def test_table_file_is_what_the_generator_writes():
    from importlib import resources

    text = resources.files("powertrain").joinpath("data", "ocv_lgm50_chen2020.csv").read_text()
    assert text == table_text()
    assert len(load_table()) == TABLE_POINTS


def test_interpolated_table_within_half_a_millivolt_of_the_fits():
    worst = max(abs(table_ocv_V(i / 20_000) - cell_ocv_V(i / 20_000)) for i in range(20_001))
    assert worst < 5e-4


def test_window_and_monotonic():
    t = load_table()
    # PyBaMM's balanced stoichiometry puts the ends on the cut-off voltages
    assert t[0] == pytest.approx(2.5, abs=1e-3)
    assert t[-1] == pytest.approx(4.2, abs=1e-3)
    assert all(b > a for a, b in itertools.pairwise(t))


def test_electrode_potentials_in_their_textbook_ranges():
    """An independent sanity check of the copied coefficients: lithiated graphite sits on its
    0.08-0.14 V vs Li plateaux, NMC811 is at 4.2-4.35 V charged and 3.5-3.7 V discharged, and
    a graphite/NMC cell reads 3.6-3.8 V at half charge."""
    for x in (0.5, 0.7, 0.9):
        assert 0.08 <= graphite_ocp_V(x) <= 0.14
    assert 0.14 < graphite_ocp_V(0.3) < 0.22  # the stage transition above the plateaux
    assert graphite_ocp_V(0.0279) > 0.5  # delithiated graphite at 0 % SoC
    assert 4.2 <= nmc811_ocp_V(0.2661) <= 4.35
    assert 3.5 <= nmc811_ocp_V(0.9084) <= 3.7
    assert 3.6 <= cell_ocv_V(0.5) <= 3.8
