"""Simulation time as integer ticks of the 10 kHz lever rate.

Every rate in a run is scheduled on this grid, so runs are reproducible: `t_s = tick / TICK_HZ`
never drifts the way a sum of float steps does. A rate that does not divide TICK_HZ (JSBSim's
120 Hz) is scheduled with `due(tick, rate_Hz)`: its k-th step falls on the first tick at or
after k / rate_Hz.
"""

from __future__ import annotations

TICK_HZ = 10_000
"""The lever's control rate (seed paper, section 2.5: T_samp = 0.1 ms)."""
EXCHANGE_TICKS = 100
"""Ticks an exchange step (100 Hz at the 10 kHz tick)."""


def t_s(tick: int) -> float:
    return tick / TICK_HZ


def ticks(seconds: float) -> int:
    """Nearest whole number of ticks in `seconds`."""
    return round(seconds * TICK_HZ)


def steps_due(tick: int, rate_Hz: float) -> int:
    """How many steps of a `rate_Hz` process are due by `tick` (steps at k / rate_Hz, k >= 1)."""
    return int(tick * rate_Hz // TICK_HZ)
