"""A device process in a test stands for hardware: it gets the CPU a device has to itself.

A real lever device runs its control loop on its own processor (the paper's DSP at 10 kHz, a
microcontroller, a PC of its own), so nothing else on the host's machine can delay it. In the
tests the device is a Python process on the same 2 cores as the host, the checker and the
other tests; at nice 0 beside the flake hunt's CPU hogs it lost states and faded late, and the
checker failed the device for the machine's fault (4 of 100 runs of tests/cosim/test_check_lever.py,
flake hunt at load ~13, 2026-12-24). `as_hardware(cmd)` runs it in the real-time scheduling class
(SCHED_RR, the priority `cosim lever` asks for its loop), which gives it that CPU: it runs
whenever it is ready, ahead of every ordinary process. Where the class is refused (no
privilege, no `chrt`) the command runs unchanged.

What a test judges of the device (its rate, its fade, what it renders) is then the device's
doing. Only the example device and its faulty copies are wrapped: the product's own real-time
processes (`cosim lever`, the host's loop, the reference protocol device, `cosim check-lever`)
ask for the class themselves, for their loops only, and are started as they are.
"""

from __future__ import annotations

import functools
import shutil
import subprocess

from cosim.bus.pacing import RR_PRIORITY


@functools.cache
def _chrt() -> str | None:
    """`chrt` (util-linux) if it may put a process in SCHED_RR here, else None."""
    chrt = shutil.which("chrt")
    if chrt is None:
        return None
    try:
        ok = subprocess.run([chrt, "-r", str(RR_PRIORITY), "true"], capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return chrt if ok.returncode == 0 else None


def as_hardware(cmd: list[str]) -> list[str]:
    """`cmd` run in SCHED_RR (all its threads inherit it), or unchanged where refused."""
    chrt = _chrt()
    return [chrt, "-r", str(RR_PRIORITY), *cmd] if chrt else list(cmd)
