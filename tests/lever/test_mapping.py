"""The power lever map: demand is continuous, monotonic, and position_m inverts demand_W."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cosim.contracts.errors import ParameterError
from lever.mapping import PowerLeverMap

M = PowerLeverMap()


def test_end_points():
    assert M.demand_W(0.0) == -M.max_regen_W
    assert M.demand_W(M.regen_end_m) == 0.0
    assert M.demand_W(M.stroke_m) == M.max_power_W


@given(st.floats(0.0, 0.150))
def test_inverse(x):
    assert M.position_m(M.demand_W(x)) == pytest.approx(x, abs=1e-12)


@given(st.floats(0.0, 0.149), st.floats(1e-6, 1e-3))
def test_monotonic(x, dx):
    assert M.demand_W(x + dx) > M.demand_W(x)


def test_invalid_parameter_named():
    with pytest.raises(ParameterError, match="regen_end_m"):
        PowerLeverMap(regen_end_m=0.2)
