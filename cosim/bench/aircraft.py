"""`cosim bench` provider for the aircraft: JSBSim steps per second with the autopilot, and memory.

`jsbsim_steps_per_s`: Aircraft.step (this project's model, torque limit, regen property, the
autopilot, SI read-back) over take-off, climb and cruise of the default plan at the default
mission's powers. `jsbsim_bare_steps_per_s`: FGFDMExec.run() alone on the same model in cruise,
for the share of JSBSim itself. Best of three timed runs (the machine is shared);
`jsbsim_steps_per_cpu_s` is the same per second of this process's CPU time, steadier when
other work shares the cores.
"""

from __future__ import annotations

import time

from aircraft.model import Aircraft
from aircraft.plan import DEFAULT_PLAN
from cosim.bench.runner import peak_rss_MiB


def _power_W(ac: Aircraft) -> float:
    return {"takeoff": 200e3, "climb": 150e3}.get(ac.phase, 80e3)


def bench(quick: bool) -> dict[str, float | int | str]:
    t_init = time.perf_counter()
    ac = Aircraft(DEFAULT_PLAN)
    init_s = time.perf_counter() - t_init
    chunk = 2_400 if quick else 12_000  # 20 s / 100 s of flight a timed run
    best = best_cpu = 0.0
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(chunk):
            ac.step(_power_W(ac))
        best = max(best, chunk / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, chunk / max(time.process_time() - c0, 1e-9))
    fdm = ac.fdm
    bare = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(chunk):
            fdm.run()
        bare = max(bare, chunk / (time.perf_counter() - t0))
    return {
        "jsbsim_steps_per_s": round(best),
        "jsbsim_steps_per_cpu_s": round(best_cpu),
        "jsbsim_bare_steps_per_s": round(bare),
        "jsbsim_realtime_factor": round(best * ac.dt_s, 1),
        "aircraft_init_s": round(init_s, 3),
        "aircraft_phase_at_end": ac.phase,
        "aircraft_peak_rss_MiB": peak_rss_MiB(),
    }
