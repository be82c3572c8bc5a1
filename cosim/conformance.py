"""Conformance checker of a lever device against the lever protocol (docs/lever-protocol.md).

`check_lever(bus, params)` runs against any device on the bus (the simulated reference device,
the minimal example, a builder's hardware) and returns a `Report`: one `CheckResult` a rule,
each with the reason when it fails. The rules, in the order they run:

  discovery       the device's liveliness token `alive/device` is present
  info            `lever/info` answers a valid DeviceInfo with figures in the protocol's ranges
  state_decode    every `lever/state` payload decodes as a LeverState (schema, fields, types)
  state_rate      states arrive at the rate the info announces (within RATE_TOLERANCE)
  state_sequence  seq goes up by 1 a message (losses below MAX_LOSS), t_s increases
  state_ranges    position within the stroke, forces within the announced limits, known faults
  idle_neutral    without a scene, no pattern force (force_ref_N ~ 0)
  return_force    a constant-return-force scene: force_ref_N = -force_N
  bump            a bump scene: force_ref_N follows Eq. 8 at the reported position
  force_limit     a scene asking for 3x the force limit: |force_ref_N| stays within the limit
  invalid_scene   undecodable scenes are not accepted: the device fades as if no scene came,
                  and keeps publishing
  fade            scenes stop: the pattern force is gone within FADE_DEADLINE_S (100 ms) of the
                  last scene (the watchdog's timeout and the fade together)

The checker sends scenes and a simulated hand's intent (`lever/intent`: mid-stroke, so a
simulated device is away from its stops; a real device ignores it) at SCENE_RATE_HZ. Expected
forces are computed here from the pattern formulas, at the position the device reports in
the same state message, so the hand (simulated or real) may move while the checks run.
Timing is by the checker's wall clock at arrival: bus latency on a LAN (~1 ms) is inside
the margins below.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import msgspec

from cosim import lever_checks
from cosim.bus import Bus
from cosim.errors import require
from cosim.messages import (
    Bump,
    DeviceInfo,
    HapticScene,
    LeverIntent,
    LeverState,
    ReturnForce,
)
from lever import faults

PROTOCOL_PATTERNS = ("friction", "bump", "graininess", "return_force")
"""Every pattern name the protocol knows (DeviceInfo.patterns is a subset)."""

# Ranges the protocol allows (docs/lever-protocol.md, "DeviceInfo").
STATE_RATE_RANGE_HZ = (100.0, 1000.0)
SCENE_TIMEOUT_RANGE_S = (0.02, 0.09)
"""A device's scene watchdog timeout: at least two periods of a 100 Hz sender, and short
enough to leave time for the fade."""
FADE_DEADLINE_S = 0.1
"""The pattern force must be gone this long after the last valid scene, from any level."""
STROKE_RANGE_M = (0.01, 1.0)
FORCE_LIMIT_RANGE_N = (1.0, 500.0)


def bump_force_N(x_m: float, center_m: float, width_m: float, max_N: float) -> float:
    """Gaussian bump by the lateral force field (seed paper, Eq. 8), + towards full power.

    The paper's F_b(x) = -F_b_max u exp((1 - u^2)/2), u = (x - p_b)/w_b, is the force the
    pilot pushes against while climbing (the resistance); the force felt at the handle, in
    the protocol's sign convention, is its opposite: peak -F_b_max at x = p_b - w_b (climbing
    towards full power is resisted) and +F_b_max at x = p_b + w_b.
    """
    u = (x_m - center_m) / width_m
    return max_N * u * math.exp(0.5 * (1.0 - u * u))


@dataclass(frozen=True, slots=True)
class CheckParams:
    """How long and how strictly to check. The defaults take about 6 s."""

    discovery_timeout_s: float = 5.0
    info_timeout_s: float = 2.0
    scene_rate_Hz: float = 50.0
    """Rate at which the checker sends scenes and intents (the protocol's range: 20-100 Hz)."""
    idle_s: float = 1.0
    """Time with no scene (rate, ranges and idle neutrality are measured here first)."""
    settle_s: float = 0.25
    """Time a device may take to ramp to a new scene before its force is compared."""
    hold_s: float = 0.4
    """Time a test scene is compared after settling."""
    watch_s: float = 0.5
    """Time the fade is watched after the last scene (must exceed FADE_DEADLINE_S)."""
    rate_tolerance: float = 0.10
    """Measured state rate within +-10 % of DeviceInfo.state_rate_Hz."""
    max_loss: float = 0.01
    """Fraction of state messages that may be lost (seq gaps)."""
    force_tol_N: float = 0.5
    force_tol_rel: float = 0.05
    """A force matches when within max(force_tol_N, force_tol_rel x expected)."""
    neutral_N: float = 0.2
    """|force_ref_N| at most this is neutral (no pattern force)."""
    latency_margin_s: float = 0.025
    """Allowance on the fade deadline for what the checker's clock adds: bus latency (~1 ms),
    the state period (5 ms at 200 Hz) and scheduling jitter on a loaded machine."""
    position_margin_m: float = 0.002
    """Position may exceed the stroke by this much (end-stop compliance)."""
    max_speed_m_s: float = 5.0
    known_faults: int = sum(faults.NAMES)
    """Bit mask of the fault bits the protocol defines (lever/faults.py)."""
    fade_deadline_s: float = FADE_DEADLINE_S
    """The protocol's deadline: pattern force gone this long after the last valid scene."""

    def __post_init__(self) -> None:
        require(
            self.discovery_timeout_s > 0, "discovery_timeout_s", self.discovery_timeout_s, "> 0"
        )
        require(
            20 <= self.scene_rate_Hz <= 100, "scene_rate_Hz", self.scene_rate_Hz, "in [20, 100] Hz"
        )
        require(self.idle_s >= 0.3, "idle_s", self.idle_s, ">= 0.3 s")
        require(self.settle_s > 0, "settle_s", self.settle_s, "> 0")
        require(self.hold_s > 0, "hold_s", self.hold_s, "> 0")
        require(
            self.watch_s > 2 * FADE_DEADLINE_S,
            "watch_s",
            self.watch_s,
            f"> {2 * FADE_DEADLINE_S:g} s",
        )
        require(0 < self.rate_tolerance < 1, "rate_tolerance", self.rate_tolerance, "in (0, 1)")


@dataclass
class CheckResult:
    name: str
    passed: bool
    reason: str = ""
    """Why it failed (or what was measured when it passed)."""
    figures: dict[str, Any] = field(default_factory=dict)


@dataclass
class Report:
    run: str
    info: dict[str, Any] | None = None
    results: list[CheckResult] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return bool(self.results) and all(r.passed for r in self.results)

    def add(self, name: str, passed: bool, reason: str = "", **figures: Any) -> CheckResult:
        r = CheckResult(name, passed, reason, figures)
        self.results.append(r)
        return r

    def failures(self) -> list[CheckResult]:
        return [r for r in self.results if not r.passed]

    def to_dict(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
            "run": self.run,
            "info": self.info,
            "checks": [asdict(r) for r in self.results],
        }

    def format(self) -> str:
        lines = [f"lever conformance, run {self.run!r}"]
        if self.info:
            i = self.info
            lines.append(
                f"device {i['device_id']} ({i['kind']}): stroke {i['stroke_m'] * 1e3:.0f} mm, "
                f"force limit {i['force_limit_N']:g} N, state {i['state_rate_Hz']:g} Hz, "
                f"scene timeout {i['scene_timeout_s'] * 1e3:.0f} ms"
            )
        width = max((len(r.name) for r in self.results), default=0)
        for r in self.results:
            lines.append(f"  {'PASS' if r.passed else 'FAIL'}  {r.name:<{width}}  {r.reason}")
        n_fail = len(self.failures())
        lines.append(
            "conformant"
            if self.passed
            else f"NOT conformant: {n_fail} of {len(self.results)} checks failed"
        )
        return "\n".join(lines)


# ------------------------------------------------------------------------------ recording


@dataclass(slots=True)
class _Rx:
    rx_s: float
    state: LeverState


class _StateLog:
    """Every valid LeverState with its arrival time (monotonic), from a callback subscriber."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.items: list[_Rx] = []

    def on_state(self, msg: LeverState, _key: str) -> None:
        rx = _Rx(time.monotonic(), msg)
        with self._lock:
            self.items.append(rx)

    def between(self, t0: float, t1: float = math.inf) -> list[_Rx]:
        with self._lock:
            return [r for r in self.items if t0 <= r.rx_s < t1]

    def latest(self) -> _Rx | None:
        with self._lock:
            return self.items[-1] if self.items else None


class _Driver:
    """Sends scenes and intents at the scene rate from its own thread; scene None = send none."""

    def __init__(self, bus: Bus, rate_Hz: float, intent_m: float) -> None:
        k = bus.keys
        self._scene_pub = bus.publisher(k.scene, HapticScene)
        self._intent_pub = bus.publisher(k.intent, LeverIntent)
        self._period = 1.0 / rate_Hz
        self._lock = threading.Lock()
        self._scene: HapticScene | None = None
        self._raw: bytes | None = None
        self._intent_m = intent_m
        self.last_scene_s: float | None = None
        """time.monotonic() when the last valid scene was sent."""
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._loop, name="check-lever-driver", daemon=True)
        self._thread.start()

    def send(self, scene: HapticScene | None = None, raw: bytes | None = None) -> None:
        """From now on send `scene` (or the raw payload `raw`, or nothing) every period."""
        with self._lock:
            self._scene, self._raw = scene, raw
        self._tick()

    def _tick(self) -> None:
        with self._lock:
            scene, raw, x = self._scene, self._raw, self._intent_m
        t = time.monotonic() - self._t0
        self._intent_pub.put(LeverIntent(position_m=x, source="experiment"), t_s=t)
        if scene is not None:
            self._scene_pub.put(scene, t_s=t)
            with self._lock:
                self.last_scene_s = time.monotonic()
        elif raw is not None:
            self._scene_pub.put_raw(raw)

    def _loop(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set():
            next_s += self._period
            self._stop.wait(max(0.0, next_s - time.monotonic()))
            if not self._stop.is_set():
                self._tick()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._scene_pub.undeclare()
        self._intent_pub.undeclare()


# --------------------------------------------------------------------------------- checks


def _tol(p: CheckParams, expected_N: float) -> float:
    return max(p.force_tol_N, p.force_tol_rel * abs(expected_N))


def _check_info(report: Report, info: DeviceInfo) -> bool:
    problems = []
    lo, hi = STROKE_RANGE_M
    if not lo <= info.stroke_m <= hi:
        problems.append(f"stroke_m={info.stroke_m:g} outside [{lo:g}, {hi:g}] m")
    lo, hi = FORCE_LIMIT_RANGE_N
    if not lo <= info.force_limit_N <= hi:
        problems.append(f"force_limit_N={info.force_limit_N:g} outside [{lo:g}, {hi:g}] N")
    if info.force_peak_N < info.force_limit_N:
        problems.append(
            f"force_peak_N={info.force_peak_N:g} below force_limit_N={info.force_limit_N:g}"
        )
    lo, hi = STATE_RATE_RANGE_HZ
    if not lo <= info.state_rate_Hz <= hi:
        problems.append(f"state_rate_Hz={info.state_rate_Hz:g} outside [{lo:g}, {hi:g}] Hz")
    if info.control_rate_Hz < info.state_rate_Hz:
        problems.append(f"control_rate_Hz={info.control_rate_Hz:g} below state_rate_Hz")
    lo, hi = SCENE_TIMEOUT_RANGE_S
    if not lo <= info.scene_timeout_s <= hi:
        problems.append(f"scene_timeout_s={info.scene_timeout_s:g} outside [{lo:g}, {hi:g}] s")
    unknown = [x for x in info.patterns if x not in PROTOCOL_PATTERNS]
    if unknown:
        problems.append(f"unknown patterns {unknown}")
    if info.max_bumps < 0:
        problems.append(f"max_bumps={info.max_bumps} negative")
    if not info.device_id:
        problems.append("empty device_id")
    ok = not problems
    report.add(
        "info",
        ok,
        "; ".join(problems)
        if problems
        else f"{info.kind} {info.device_id}, patterns {', '.join(info.patterns)}",
    )
    return ok


def _check_stream(
    report: Report, p: CheckParams, info: DeviceInfo, rx: list[_Rx], window_s: float
) -> None:
    """state_rate, state_sequence, state_ranges over the received states `rx`."""
    n = len(rx)
    if n < 3:
        report.add("state_rate", False, f"{n} states in {window_s:.2f} s")
        report.add("state_sequence", False, "too few states to check")
        report.add("state_ranges", False, "too few states to check")
        return
    span = rx[-1].rx_s - rx[0].rx_s
    rate = (n - 1) / span if span > 0 else math.inf
    want = info.state_rate_Hz
    ok = abs(rate - want) <= p.rate_tolerance * want
    report.add(
        "state_rate",
        ok,
        f"{rate:.1f} Hz measured, info says {want:g} Hz (allowed "
        f"{want * (1 - p.rate_tolerance):g}-{want * (1 + p.rate_tolerance):g} Hz, "
        f"+-{p.rate_tolerance * 100:g} %)",
        rate_Hz=round(rate, 2),
    )

    seqs = [r.state.seq for r in rx]
    ts = [r.state.t_s for r in rx]
    back = sum(1 for a, b in itertools.pairwise(seqs) if b <= a)
    lost = sum(b - a - 1 for a, b in itertools.pairwise(seqs) if b > a + 1)
    t_back = sum(1 for a, b in itertools.pairwise(ts) if b <= a)
    expected = seqs[-1] - seqs[0] + 1
    loss = lost / expected if expected > 0 else 0.0
    problems = []
    if back:
        problems.append(f"seq went back or repeated {back} times")
    if loss > p.max_loss:
        problems.append(
            f"{lost} of {expected} states lost ({loss * 100:.1f} %, allowed {p.max_loss * 100:g} %)"
        )
    if t_back:
        problems.append(f"t_s did not increase {t_back} times")
    report.add(
        "state_sequence",
        not problems,
        "; ".join(problems) or f"{n} states, {lost} lost, seq and t_s increasing",
        lost=lost,
    )

    problems = []
    pm = p.position_margin_m
    force_max = info.force_limit_N + p.force_tol_N
    peak_max = info.force_peak_N + p.force_tol_N
    counts: dict[str, tuple[int, str]] = {}

    def bad(rule: str, text: str) -> None:
        c, first = counts.get(rule, (0, text))
        counts[rule] = (c + 1, first)

    for r in rx:
        s = r.state
        if not -pm <= s.position_m <= info.stroke_m + pm:
            bad(
                "position",
                f"position_m={s.position_m:.4f} outside [{-pm:g}, {info.stroke_m + pm:g}] m "
                f"(stroke {info.stroke_m:g} m +-{pm * 1e3:g} mm)",
            )
        if abs(s.velocity_m_s) > p.max_speed_m_s:
            bad(
                "velocity",
                f"|velocity_m_s|={abs(s.velocity_m_s):.3g} above {p.max_speed_m_s:g} m/s",
            )
        if abs(s.force_ref_N) > force_max:
            bad(
                "force_ref",
                f"|force_ref_N|={abs(s.force_ref_N):.3g} above force_limit_N={info.force_limit_N:g}",
            )
        if abs(s.motor_force_N) > peak_max:
            bad(
                "motor_force",
                f"|motor_force_N|={abs(s.motor_force_N):.3g} above force_peak_N={info.force_peak_N:g}",
            )
        if abs(s.force_meas_N) > 3 * peak_max:
            bad("force_meas", f"|force_meas_N|={abs(s.force_meas_N):.3g} above 3 x force_peak_N")
        if s.faults < 0 or s.faults & ~p.known_faults:
            bad("faults", f"faults={s.faults:#x} has bits the protocol does not define")
        if s.step != -1:
            bad("step", f"step={s.step} (a real-time device reports -1)")
    for _rule, (c, first) in counts.items():
        problems.append(f"{first} ({c} of {n} states)" if c > 1 else first)
    seen = 0
    for r in rx:
        seen |= r.state.faults
    seen_txt = f"; faults seen: {', '.join(faults.names(seen))}" if seen else ""
    report.add(
        "state_ranges",
        not problems,
        ("; ".join(problems) or f"{n} states within range") + seen_txt,
        faults_seen=seen,
    )


def _compare(
    report: Report,
    name: str,
    p: CheckParams,
    rx: list[_Rx],
    expected: Any,
    what: str,
    min_expected_N: float = 0.0,
) -> None:
    """Compare each state's force_ref_N with expected(state); pass if >= 90 % match."""
    if len(rx) < 3:
        report.add(name, False, f"only {len(rx)} states while the {what} scene was applied")
        return
    errors = []
    worst: tuple[float, float, float, float] | None = None
    exp_mag = []
    for r in rx:
        e = expected(r.state)
        exp_mag.append(abs(e))
        err = r.state.force_ref_N - e
        errors.append(abs(err) <= _tol(p, e))
        if worst is None or abs(err) > abs(worst[0]):
            worst = (err, r.state.force_ref_N, e, r.state.position_m)
    frac = sum(errors) / len(errors)
    med_mag = sorted(exp_mag)[len(exp_mag) // 2]
    assert worst is not None
    err, got, want, x = worst
    if med_mag < min_expected_N:
        xs = sorted(r.state.position_m for r in rx)
        report.add(
            name,
            False,
            f"inconclusive: the lever sat where the {what} asks for only {med_mag:.2f} N "
            f"(median position {xs[len(xs) // 2] * 1e3:.1f} mm)",
        )
        return
    ok = frac >= 0.9
    detail = (
        f"force_ref_N {got:+.2f} N where {want:+.2f} N is expected at {x * 1e3:.1f} mm; "
        f"{frac * 100:.0f} % of {len(rx)} states within tolerance"
    )
    report.add(
        name,
        ok,
        detail if not ok else f"{what}: {frac * 100:.0f} % of {len(rx)} states match",
        match=round(frac, 3),
    )


def _wait(s: float) -> float:
    time.sleep(s)
    return time.monotonic()


def _fade_time(rx: list[_Rx], t_last: float, neutral_N: float) -> float | None:
    """Seconds from t_last to the first state after which every state is neutral; None: never."""
    last_bad = None
    for r in rx:
        if abs(r.state.force_ref_N) > neutral_N:
            last_bad = r
    if last_bad is None:
        return 0.0
    after = [r for r in rx if r.rx_s > last_bad.rx_s]
    if not after:
        return None
    return after[0].rx_s - t_last


def check_lever(bus: Bus, params: CheckParams | None = None) -> Report:
    """Run every rule against the device on `bus`'s run; never raises for a bad device."""
    p = params or CheckParams()
    k = bus.keys
    report = Report(run=bus.cfg.run)

    watch = bus.watch("device")
    if not watch.wait_alive(p.discovery_timeout_s):
        report.add(
            "discovery",
            False,
            f"no liveliness token {k.alive('device')} within {p.discovery_timeout_s:g} s "
            "(is the device connected to this bus, with the same run id?)",
        )
        watch.undeclare()
        return report
    report.add("discovery", True, f"{', '.join(watch.alive_keys())}")

    infos: list[DeviceInfo] = []
    deadline = time.monotonic() + p.info_timeout_s
    while not infos and time.monotonic() < deadline:
        infos = bus.query(k.info, DeviceInfo, timeout_s=min(1.0, p.info_timeout_s))
    if not infos:
        why = bus.stats.get(k.info).last_reason
        report.add(
            "info",
            False,
            f"no valid DeviceInfo from {k.info} within {p.info_timeout_s:g} s"
            + (f": {why}" if why else ""),
        )
        watch.undeclare()
        return report
    info = infos[0]
    report.info = msgspec.structs.asdict(info)
    if not _check_info(report, info):
        watch.undeclare()
        return report

    log = _StateLog()
    sub = bus.subscriber(k.state, LeverState, callback=log.on_state)
    spy = lever_checks.SceneSpy(bus)
    driver = _Driver(bus, p.scene_rate_Hz, 0.5 * info.stroke_m)
    try:
        _run_scenes(report, p, info, bus, log, driver, watch)
        lever_checks.check_one_sender(report, spy, bus.cfg.run)
    finally:
        driver.stop()
        spy.close()
        sub.undeclare()
        watch.undeclare()
    return report


def _run_scenes(
    report: Report,
    p: CheckParams,
    info: DeviceInfo,
    bus: Bus,
    log: _StateLog,
    driver: _Driver,
    watch: Any,
) -> None:
    k = bus.keys
    stream_report = report
    report = Report(run=stream_report.run)
    t_start = time.monotonic()
    # Idle: no scene. The stream's rate, sequence and ranges are judged on everything
    # received until the end; idle neutrality on the second half of this window.
    t_idle_half = _wait(p.idle_s / 2)
    t_idle_end = _wait(p.idle_s / 2)
    idle = log.between(t_idle_half, t_idle_end)
    if not idle:
        report.add("idle_neutral", False, f"no state received in {p.idle_s:g} s")
    else:
        worst = max(abs(r.state.force_ref_N) for r in idle)
        report.add(
            "idle_neutral",
            worst <= p.neutral_N,
            f"|force_ref_N| up to {worst:.2f} N without a scene (neutral: <= {p.neutral_N:g} N)",
        )

    f_test = min(10.0, 0.5 * info.force_limit_N)

    # Return force over the whole stroke.
    if "return_force" in info.patterns:
        driver.send(
            HapticScene(return_force=ReturnForce(force_N=f_test, onset_m=0.0), cues=("check",))
        )
        t0 = _wait(p.settle_s)
        t1 = _wait(p.hold_s)
        _compare(
            report,
            "return_force",
            p,
            log.between(t0, t1),
            lambda s: -f_test,
            f"return force {f_test:g} N",
        )
    else:
        report.add("return_force", True, "skipped: the device does not render return_force")

    # A bump next to where the lever rests: a neutral scene first (the return force is gone,
    # a hand returns to where it was), then a bump one width away, wide enough that the hand
    # pushed back by it stays on its flank.
    if "bump" in info.patterns and info.max_bumps >= 1:
        driver.send(HapticScene(cues=("check",)))
        _wait(p.settle_s)
        rest = log.between(time.monotonic() - 0.05)
        x0 = rest[-1].state.position_m if rest else 0.5 * info.stroke_m
        width = max(0.2 * info.stroke_m, 0.005)
        side = 1.0 if x0 + width <= info.stroke_m else -1.0
        bump = Bump(center_m=x0 + side * width, width_m=width, max_N=f_test)
        driver.send(HapticScene(bumps=(bump,), cues=("check",)))
        t0 = _wait(p.settle_s)
        t1 = _wait(p.hold_s)
        _compare(
            report,
            "bump",
            p,
            log.between(t0, t1),
            lambda s: bump_force_N(s.position_m, bump.center_m, bump.width_m, bump.max_N),
            f"bump {f_test:g} N (Eq. 8)",
            min_expected_N=0.2 * f_test,
        )
    else:
        report.add("bump", True, "skipped: the device does not render bumps")

    # Ask for three times the force limit: the device clamps (or rejects the scene and fades).
    driver.send(
        HapticScene(return_force=ReturnForce(force_N=3 * info.force_limit_N), cues=("check",))
    )
    t0 = time.monotonic()
    t1 = _wait(p.settle_s + p.hold_s)
    rx = log.between(t0, t1)
    if not rx:
        report.add("force_limit", False, "no state received while the over-limit scene was applied")
    else:
        worst = max(abs(r.state.force_ref_N) for r in rx)
        limit = info.force_limit_N + p.force_tol_N
        report.add(
            "force_limit",
            worst <= limit,
            f"|force_ref_N| up to {worst:.2f} N with a scene asking {3 * info.force_limit_N:g} N "
            f"(force_limit_N {info.force_limit_N:g} N)",
        )

    deadline_s = FADE_DEADLINE_S + p.latency_margin_s

    # A step of the level must ramp; the fade from there is from the force limit.
    lever_checks.check_ramp(report, p, info, log, driver)

    # Fade: the force-limit scene of the ramp check applied, then nothing. Fade overrides
    # ramps: gone within 100 ms of the last scene from any level.
    t0 = time.monotonic()
    before = log.between(t0 - 0.1, t0)
    driver.send(None)
    t_last = driver.last_scene_s or t0
    end = t_last + p.watch_s
    time.sleep(max(0.0, end - time.monotonic()))
    rx = log.between(t_last, end)
    level = max((abs(r.state.force_ref_N) for r in before), default=0.0)
    applied = level > p.neutral_N
    tf = _fade_time(rx, t_last, p.neutral_N)
    if not applied:
        report.add(
            "fade", False, "inconclusive: the return-force scene was not rendered before the fade"
        )
    elif not rx:
        report.add("fade", False, "no state received after the scenes stopped")
    elif tf is None or tf > deadline_s:
        last_f = rx[-1].state.force_ref_N
        if tf is None:
            got = (
                f"still rendering patterns {p.watch_s * 1e3:.0f} ms after the last scene "
                f"(force_ref_N {last_f:+.2f} N)"
            )
        else:
            got = f"neutral only {tf * 1e3:.0f} ms after the last scene"
        report.add(
            "fade",
            False,
            f"from {level:.1f} N {got}; allowed {FADE_DEADLINE_S * 1e3:.0f} ms "
            f"(+{p.latency_margin_s * 1e3:.0f} ms measurement margin) for the watchdog "
            f"({info.scene_timeout_s * 1e3:.0f} ms here) and the fade together, from any "
            "level: the fade overrides the ramp",
            fade_s=None if tf is None else round(tf, 4),
        )
    else:
        report.add(
            "fade",
            True,
            f"from {level:.1f} N neutral {tf * 1e3:.0f} ms after the last scene "
            f"(allowed {deadline_s * 1e3:.0f} ms)",
            fade_s=round(tf, 4),
        )

    # Invalid scenes, one fault each; a scene whose sum is not finite; then (last: a device
    # may crash on it) a scene whose values overflow.
    lever_checks.check_invalid(report, p, info, log, driver, f_test)
    lever_checks.check_nonfinite(report, p, info, log, driver, f_test)
    t_stream_end = time.monotonic()
    lever_checks.check_overflow(report, p, info, log, driver, watch.alive, f_test)

    # The stream over the whole check (decode failures counted by the bus), reported first.
    st = bus.stats.get(k.state)
    stream_report.add(
        "state_decode",
        st.rejected == 0 and st.received > 0,
        f"{st.rejected} of {st.received} state payloads rejected"
        + (f" (last: {st.last_reason})" if st.rejected else ""),
        rejected=st.rejected,
    )
    _check_stream(
        stream_report, p, info, log.between(t_start, t_stream_end), t_stream_end - t_start
    )
    stream_report.results.extend(report.results)
