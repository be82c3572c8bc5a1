"""The validation table: each model figure inside its stated band around the public figure (docs/aircraft.md)."""

from __future__ import annotations

import math

import pytest

from aircraft.model import KT_M_S
from aircraft.validation import REFERENCES, cruise_tas_m_s, ground_roll_and_climb, stall_cas_m_s

G = 9.80665
RHO0 = 1.225  # ISA sea level
MASS_KG = 1315.0
WING_M2 = 10.6
CL_MAX_FULL_FLAP = 1.50 + 0.60  # the model's lift table peak + the full-flap increment


def _in_band(key: str, value: float) -> None:
    ref = REFERENCES[key]
    assert ref.low <= value <= ref.high, (
        f"{ref.name}: {value:.1f} {ref.unit} outside [{ref.low}, {ref.high}]"
    )
    assert ref.low <= ref.public <= ref.high


@pytest.fixture(scope="module")
def takeoff() -> tuple[float, float]:
    return ground_roll_and_climb()


@pytest.mark.slow
def test_ground_roll(takeoff: tuple[float, float]) -> None:
    """Slow: its module fixture flies a JSBSim take-off (shared with the climb test)."""
    _in_band("ground_roll", takeoff[0])


@pytest.mark.slow
def test_climb_rate_at_takeoff_power(takeoff: tuple[float, float]) -> None:
    """Slow: its module fixture flies a JSBSim take-off (shared with the ground-roll test)."""
    _in_band("climb_rate", takeoff[1])
    # energy balance: no more than the shaft power can lift (eta_prop <= 0.9, drag ignored)
    assert takeoff[1] < 0.9 * 200e3 / (MASS_KG * G)


@pytest.mark.slow
def test_cruise_speed_at_continuous_power() -> None:
    """Slow: flies JSBSim until the cruise speed settles."""
    _in_band("cruise_tas", cruise_tas_m_s() / KT_M_S)


@pytest.mark.slow
def test_stall_speed_full_flap() -> None:
    """Slow: flies JSBSim slower and slower until the stall."""
    v = stall_cas_m_s()
    _in_band("stall_cas", v / KT_M_S)
    # the 1-g stall of the model's own lift table: V_S = sqrt(2 m g / (rho0 S CL_max))
    v_ref = math.sqrt(2 * MASS_KG * G / (RHO0 * WING_M2 * CL_MAX_FULL_FLAP))
    assert v == pytest.approx(v_ref, rel=0.04)
