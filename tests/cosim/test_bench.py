"""The bench's honesty checks: the lever kernel's active scene renders every pattern (its faded set-up none), and the lockstep-below-round-trip flag."""

from __future__ import annotations

import numpy as np

from cosim.bench import lever as bench_lever
from cosim.bench.bus import rtt_check


def test_the_active_kernel_run_renders_every_pattern_and_the_faded_one_none():
    n = 3 * bench_lever.CHUNK_TICKS  # three sweeps of the stroke
    fractions, twin_s = bench_lever.active_evidence(n, every=20)
    assert set(fractions) == {"friction", "bumps", "grain", "return"}
    for name, share in fractions.items():
        assert share > 0.02, (name, fractions)
    _, active = bench_lever._time_active(n)
    assert np.array_equal(active._s, twin_s)  # the twin with the trace is the timed run
    assert min(bench_lever._levels_N(active)) > 1.0  # no level faded
    _, faded = bench_lever._time_faded(20_000)
    assert max(bench_lever._levels_N(faded)) == 0.0  # the old figure's scene: all gone


def test_a_lockstep_exchange_below_the_bare_round_trip_is_flagged():
    same_run = {"bus_rtt_p50_us": 140.0, "bus_rtt_back_to_back_p50_us": 110.0}
    ok = rtt_check({**same_run, "lockstep_exchange_p50_us": 150.0})
    assert ok["lockstep_exchange_below_bus_rtt"] is False
    assert ok["lockstep_exchange_below_bus_rtt_back_to_back"] is False
    assert ok["lockstep_exchange_over_bus_rtt"] == round(150 / 140, 3)
    low = rtt_check({**same_run, "lockstep_exchange_p50_us": 17.5})
    assert low["lockstep_exchange_below_bus_rtt"] is True
    assert low["lockstep_exchange_below_bus_rtt_back_to_back"] is True
    assert rtt_check({"lockstep_exchange_p50_us": 17.5}) == {}  # nothing to compare with
