"""A minimal lever device that speaks the flightdeck lever protocol (docs/lever-protocol.md).

Plain Python and the `zenoh` package only (no flightdeck imports), so a builder can copy it
and replace the three hardware functions (`read_position_m`, `read_force_N`, `command_force_N`)
with their encoder, force sensor and motor driver. The "hardware" here is a stand-in: the
handle follows the intended position of a simulated hand (`lever/intent`) with a 50 ms lag,
and the motor force is ideal. A real device runs `render_force_N` in its own fast control
loop (the paper's DSP runs at 10 kHz) and publishes its state at `state_rate_Hz`.

What the protocol requires of a device, and where it is done here:
  - subscribe `lever/scene`, validate each scene, reject invalid ones (`on_scene`);
  - a scene watchdog: no valid scene for `scene_timeout_s` -> fade the patterns to neutral
    (zero pattern force) so that the pattern force is gone within 100 ms of the last valid
    scene (`pattern_level`);
  - a force limit (`FORCE_LIMIT_N`) and zero force on a non-finite value (`render_force_N`);
  - fault bits: `scene_timeout` while the watchdog has tripped, `motor_disabled` (latched)
    after a non-finite force (`faults`);
  - publish `lever/state` at `state_rate_Hz`, answer `lever/info`, hold `alive/device`;
  - a 500 ms link lease, so that the host sees a hung device lost within 0.5 s (Zenoh's
    default is 10 s), a listen endpoint in peer mode, and in client mode a retry of the
    session's opening until the host is up (`zenoh_config`, `open_session`).

Fly it:  cosim run --lever external       (the host listens on tcp/127.0.0.1:7447)
         python minimal_lever_device.py --connect tcp/127.0.0.1:7447
Check:   cosim check-lever                (instead of `cosim run`, never beside it)
         python minimal_lever_device.py --connect tcp/127.0.0.1:7447
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import threading
import time

import zenoh

SCHEMA = 1
STROKE_M = 0.150
FORCE_LIMIT_N = 20.0
"""Largest pattern force the device renders (the sum of the patterns is clamped to it)."""
FORCE_PEAK_N = 40.0
"""Largest motor force the device can produce."""
SCENE_TIMEOUT_S = 0.05
"""Watchdog: no valid scene for this long -> fade to neutral (the sender sends at >= 50 Hz)."""
FADE_S = 0.03
"""Time the fade from full level to neutral takes: timeout + fade must stay within 0.1 s."""
SLEW_N_S = 500.0
"""Largest rate of change of the rendered force: every change of level ramps, at most 500 N/s
(the protocol's bound); the fade after the watchdog overrides it (FADE_S from any level)."""
MAX_BUMPS = 4
PATTERNS = ("friction", "bump", "graininess", "return_force")
LEASE_MS = 500
"""Zenoh link lease (`transport/link/tx/lease`): a hung device is dropped after this long."""

# The bounds of a scene's values (docs/lever-protocol.md, "Bounds of a scene"): a scene with
# a value outside them is invalid, dropped whole. They keep every sum finite.
FORCE_RANGE_N = (0.0, 1e4)
VISCOUS_RANGE_N_S_M = (0.0, 1e4)
SPRING_RANGE_N_M = (0.0, 1e7)  # exclusive at 0
STUCK_BAND_RANGE_M_S = (1e-5, 10.0)
WIDTH_RANGE_M = (1e-4, 10.0)
POSITION_RANGE_M = (-10.0, 10.0)

# Fault bits (docs/lever-protocol.md, section 7)
MOTOR_DISABLED = 0x02
SCENE_TIMEOUT = 0x20


# ----------------------------------------------------------------------------- validation


def _num(obj: dict, name: str, rng: tuple[float, float], lo_open: bool = False) -> float:
    if not isinstance(obj, dict):
        raise ValueError("a pattern is not a JSON object")
    v = obj.get(name)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{name} is not a finite number")
    lo, hi = rng
    if not ((lo < v) if lo_open else (lo <= v)) or not v <= hi:
        raise ValueError(f"{name}={v} outside [{lo}, {hi}]")
    return float(v)


def parse_scene(payload: bytes) -> dict:
    """Decode and validate a HapticScene; raise ValueError with the reason if it is invalid."""
    try:
        scene = json.loads(payload)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"not JSON: {exc}") from None
    if not isinstance(scene, dict):
        raise ValueError("not a JSON object")
    schema = scene.get("schema")
    if type(schema) is not int or schema != SCHEMA:  # an integer literal: 1, not 1.0 or "1"
        raise ValueError(f"schema {schema!r} is not {SCHEMA}")
    F, P = FORCE_RANGE_N, POSITION_RANGE_M
    out: dict = {"friction": None, "bumps": [], "graininess": None, "return_force": None}
    f = scene.get("friction")
    if f is not None:
        out["friction"] = {
            "coulomb_N": _num(f, "coulomb_N", F),
            "stiction_N": _num(f, "stiction_N", F),
            "viscous_N_s_m": _num(f, "viscous_N_s_m", VISCOUS_RANGE_N_S_M),
            "stuck_band_m_s": _num(f, "stuck_band_m_s", STUCK_BAND_RANGE_M_S),
            "spring_N_m": _num(f, "spring_N_m", SPRING_RANGE_N_M, lo_open=True),
        }
    bumps = scene.get("bumps", [])
    if not isinstance(bumps, list) or len(bumps) > MAX_BUMPS:
        raise ValueError(f"bumps must be a list of at most {MAX_BUMPS}")
    for b in bumps:
        out["bumps"].append(
            {
                "center_m": _num(b, "center_m", P),
                "width_m": _num(b, "width_m", WIDTH_RANGE_M),
                "max_N": _num(b, "max_N", F),
            }
        )
    g = scene.get("graininess")
    if g is not None:
        out["graininess"] = {
            "max_N": _num(g, "max_N", F),
            "width_m": _num(g, "width_m", WIDTH_RANGE_M),
            "start_m": _num(g, "start_m", P),
            "end_m": _num(g, "end_m", P),
        }
        if out["graininess"]["end_m"] < out["graininess"]["start_m"]:
            raise ValueError("graininess.end_m below start_m")
    r = scene.get("return_force")
    if r is not None:
        out["return_force"] = {
            "force_N": _num(r, "force_N", F),
            "onset_m": _num(r, "onset_m", P),
        }
    return out


# ------------------------------------------------------------------------------- patterns


def pattern_force_N(scene: dict, x_m: float, v_m_s: float) -> float:
    """The sum of the scene's patterns at position x and velocity v (+ towards full power)."""
    force = 0.0
    f = scene["friction"]
    # friction: the sliding part only; the stuck state's virtual spring (Eq. 3) needs the
    # fast loop's position resolution (lever/patterns.py has the whole law)
    if f is not None and abs(v_m_s) > f["stuck_band_m_s"]:
        force -= math.copysign(f["coulomb_N"], v_m_s) + f["viscous_N_s_m"] * v_m_s
    for b in scene["bumps"]:  # seed paper, Eq. 8, felt as resisting the climb
        u = (x_m - b["center_m"]) / b["width_m"]
        force += b["max_N"] * u * math.exp(0.5 * (1.0 - u * u))
    g = scene["graininess"]
    if g is not None:
        # seed paper, Eq. 9, shifted to start at the zone's start: 0..2 F_g_max towards idle,
        # never towards full power (it never pulls); the zone rounded down to whole grains
        end = g["start_m"] + math.floor((g["end_m"] - g["start_m"]) / g["width_m"]) * g["width_m"]
        if g["start_m"] <= x_m <= end:
            u = (x_m - g["start_m"]) / g["width_m"]
            force -= g["max_N"] * (1.0 - math.cos(2.0 * math.pi * u))
    r = scene["return_force"]
    if r is not None and x_m >= r["onset_m"]:
        force -= r["force_N"]
    return force


# ------------------------------------------------------------------------------- hardware


class StandInHardware:
    """Replace with your encoder, force sensor and motor driver."""

    def __init__(self) -> None:
        self.position_m = 0.0
        self.velocity_m_s = 0.0
        self.intent_m = 0.0
        self.motor_N = 0.0

    def step(self, dt_s: float) -> None:
        """The stand-in hand: the handle follows the intent with a 50 ms time constant."""
        target = min(max(self.intent_m, 0.0), STROKE_M)
        new = self.position_m + (target - self.position_m) * min(dt_s / 0.05, 1.0)
        self.velocity_m_s = (new - self.position_m) / dt_s
        self.position_m = new

    def read_position_m(self) -> float:
        return self.position_m

    def read_force_N(self) -> float:
        return self.motor_N

    def command_force_N(self, force_N: float) -> None:
        self.motor_N = force_N


# --------------------------------------------------------------------------------- device


class MinimalLever:
    def __init__(self, run: str = "default", state_rate_Hz: float = 200.0) -> None:
        self.prefix = f"flightdeck/{run}"
        self.state_rate_Hz = state_rate_Hz
        self.hw = StandInHardware()
        self.lock = threading.Lock()
        self.scene: dict | None = None
        self.scene_rx_s = -1e9
        self.level = 0.0
        self.force_ref_N = 0.0
        self.rejected = 0
        self.faults = 0
        """Fault bits of the next state: MOTOR_DISABLED latched, SCENE_TIMEOUT while fading."""
        self.seq = 0
        self.t0 = time.monotonic()

    def info(self) -> dict:
        return {
            "schema": SCHEMA,
            "device_id": "minimal-0001",
            "kind": "minimal-example",
            "stroke_m": STROKE_M,
            "force_limit_N": FORCE_LIMIT_N,
            "force_peak_N": FORCE_PEAK_N,
            "state_rate_Hz": self.state_rate_Hz,
            "control_rate_Hz": self.state_rate_Hz,
            "patterns": list(PATTERNS),
            "max_bumps": MAX_BUMPS,
            "scene_timeout_s": SCENE_TIMEOUT_S,
        }

    # --- bus callbacks (Zenoh's thread: keep them short)
    def on_scene(self, sample: zenoh.Sample) -> None:
        try:
            scene = parse_scene(sample.payload.to_bytes())
        except ValueError:
            self.rejected += 1  # an invalid scene is not a scene: the watchdog keeps running
            return
        with self.lock:
            self.scene, self.scene_rx_s = scene, time.monotonic()

    def on_intent(self, sample: zenoh.Sample) -> None:
        try:
            msg = json.loads(sample.payload.to_bytes())
            x = float(msg["position_m"])
        except (ValueError, KeyError, TypeError):
            return
        if math.isfinite(x):
            self.hw.intent_m = x

    def on_info(self, query: zenoh.Query) -> None:
        query.reply(f"{self.prefix}/lever/info", json.dumps(self.info()))

    # --- the control step
    def pattern_level(self, now_s: float, dt_s: float) -> float:
        """1 while scenes are fresh; after the watchdog trips, ramps to 0 over FADE_S."""
        fresh = now_s - self.scene_rx_s <= SCENE_TIMEOUT_S
        if not fresh and self.scene is not None:
            self.faults |= SCENE_TIMEOUT  # the watchdog has tripped: fading to neutral
        target = 1.0 if fresh else 0.0
        step = dt_s / FADE_S
        self.level = (
            min(self.level + step, target)
            if target > self.level
            else max(self.level - step, target)
        )
        return self.level

    def render_force_N(self, now_s: float, dt_s: float) -> float:
        x, v = self.hw.read_position_m(), self.hw.velocity_m_s
        with self.lock:
            scene = self.scene
        level = self.pattern_level(now_s, dt_s)
        target = level * pattern_force_N(scene, x, v) if scene is not None and level > 0 else 0.0
        if not math.isfinite(target) or self.faults & MOTOR_DISABLED:
            self.faults |= MOTOR_DISABLED  # zero force on NaN / inf, latched
            self.force_ref_N = 0.0
            return 0.0
        target = min(max(target, -FORCE_LIMIT_N), FORCE_LIMIT_N)
        # the fade overrides the ramp: from any level to zero within FADE_S
        fading = now_s - self.scene_rx_s > SCENE_TIMEOUT_S
        slew = max(SLEW_N_S, FORCE_LIMIT_N / FADE_S) if fading else SLEW_N_S
        dmax = slew * dt_s
        self.force_ref_N += min(max(target - self.force_ref_N, -dmax), dmax)
        if level == 0.0 and abs(self.force_ref_N) < dmax:
            self.force_ref_N = 0.0
        return self.force_ref_N

    def state(self, now_s: float) -> dict:
        self.seq += 1
        faults, self.faults = self.faults, self.faults & MOTOR_DISABLED  # latched bits stay
        return {
            "schema": SCHEMA,
            "seq": self.seq,
            "t_s": round(now_s - self.t0, 6),
            "position_m": self.hw.read_position_m(),
            "velocity_m_s": self.hw.velocity_m_s,
            "force_meas_N": self.hw.read_force_N(),
            "force_ref_N": self.force_ref_N,
            "motor_force_N": self.hw.motor_N,
            "faults": faults,
            "step": -1,
        }

    def run(self, session: zenoh.Session, duration_s: float | None = None) -> None:
        p = self.prefix
        subs = [
            session.declare_subscriber(f"{p}/lever/scene", self.on_scene),
            session.declare_subscriber(f"{p}/lever/intent", self.on_intent),
        ]
        info = session.declare_queryable(f"{p}/lever/info", self.on_info)
        token = session.liveliness().declare_token(f"{p}/alive/device")
        pub = session.declare_publisher(f"{p}/lever/state")
        period = 1.0 / self.state_rate_Hz
        next_s = last_s = time.monotonic()
        try:
            while duration_s is None or last_s - self.t0 < duration_s:
                next_s += period
                time.sleep(max(0.0, next_s - time.monotonic()))
                now = time.monotonic()
                dt, last_s = max(now - last_s, 1e-6), now
                self.hw.step(dt)
                self.hw.command_force_N(self.render_force_N(now, dt))
                pub.put(json.dumps(self.state(now)))
        finally:
            token.undeclare()
            info.undeclare()
            for s in subs:
                s.undeclare()


def zenoh_config(
    mode: str = "peer",
    connect: list[str] | None = None,
    listen: list[str] | None = None,
    config_file: str | None = None,
) -> zenoh.Config:
    """The session's config as the protocol asks (docs/lever-protocol.md, section 1)."""
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    if not config_file:
        conf.insert_json5("scouting/multicast/enabled", "false")
        if mode == "peer":  # a peer without a listen endpoint cannot be reached by others
            conf.insert_json5("listen/endpoints", json.dumps(listen or ["tcp/127.0.0.1:0"]))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    # the host sees a hung device lost after the lease: 500 ms, not Zenoh's default 10 s
    conf.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    conf.insert_json5("transport/link/tx/keep_alive", "4")
    return conf


def open_session(conf: zenoh.Config, retry_s: float = 0.5) -> zenoh.Session:
    """Open the session; a client retries until the host (or router) it connects to is up."""
    while True:
        try:
            return zenoh.open(conf)
        except zenoh.ZError as exc:
            print(f"minimal lever: {exc}; retrying in {retry_s:g} s", flush=True)
            time.sleep(retry_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", default="default")
    ap.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    ap.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    ap.add_argument("--mode", choices=("peer", "client"), default="peer", help="Zenoh mode")
    ap.add_argument("--rate", type=float, default=200.0, help="state rate in Hz (100-1000)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    ap.add_argument("--config", default=None, help="a Zenoh JSON5 config file")
    args = ap.parse_args()
    conf = zenoh_config(args.mode, args.connect, args.listen, args.config)
    with contextlib.suppress(KeyboardInterrupt), open_session(conf) as session:
        MinimalLever(args.run, args.rate).run(session, args.duration)


if __name__ == "__main__":
    main()
