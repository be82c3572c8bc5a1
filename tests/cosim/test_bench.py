"""The bench's honesty checks: the lever kernel's active scene renders every pattern (its faded set-up none), and the lockstep-below-round-trip flag."""

from __future__ import annotations

import numpy as np
import pytest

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


@pytest.mark.process  # the neighbour
def test_the_web_bench_reports_what_else_the_machine_did():
    """`machine_state` against hand-made counts (ticks and processes), then against a real neighbour: a
    child process that burns a CPU for a second must show as other cores (the evidence that a
    paint rate was, or was not, measured on an idle machine)."""
    import subprocess
    import sys
    import time

    from cosim.bench import web as bench_web

    hz = bench_web._TICKS
    # 2 s of 2 CPUs by the tick: 0.1 s steal of 4 s; by the processes: ours 0.5 s, one other 1 s
    ticks = ([0] * 8, [hz, 0, hz // 2, 2 * hz + hz * 4 // 10, 0, 0, 0, hz // 10])
    every = ({10: 0.0, 11: 5.0, 12: 1.0}, {10: 0.5, 11: 6.0, 13: 9.0})  # 12 ended, 13 began
    got = bench_web.machine_state(ticks, every, 2.0, ours_cores=0.25)
    assert got["other_cores"] == round((0.5 + 1.0) / 2.0 - 0.25, 2)
    assert got["steal_share"] == round((hz // 10) / sum(ticks[1]), 3)
    assert bench_web.machine_state(ticks, every, 2.0, ours_cores=5.0)["other_cores"] == 0.0

    hog = subprocess.Popen(
        [sys.executable, "-c", "import time\nt=time.time()+3\nwhile time.time()<t: pass"]
    )
    try:
        time.sleep(0.5)
        a, e0, w0 = bench_web.machine_ticks(), bench_web.all_cpu_s(), time.monotonic()
        time.sleep(1.0)
        b, e1, dt = bench_web.machine_ticks(), bench_web.all_cpu_s(), time.monotonic() - w0
    finally:
        hog.kill()
        hog.wait()
    # the hog is not ours here: at least a fifth of a core even on a loaded 2-core machine
    assert bench_web.machine_state((a, b), (e0, e1), dt, ours_cores=0.0)["other_cores"] >= 0.2
    assert bench_web.machine_loop_ms(reps=2) > 0.0
