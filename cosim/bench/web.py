"""Benchmark provider for `cosim bench` (`--only web`): the browser view's cost at x10.

A real-time run of the default mission at x10 (`cosim run --no-web`: host and lever
controller, their own processes), `cosim web` attached to it, and one headless chromium tab
(Debian's, through Playwright, 1280 x 800, software WebGL). Over a window after the page has
shown values and drawn its plots, it measures:

- `web_bytes_per_s_per_tab`: bytes a second the tab's websocket received (every frame viser
  sent it: scene, panels, plot samples);
- `web_paint_Hz_x10`: animation frames a second the page ran (requestAnimationFrame
  callbacks: how often the page could paint);
- evidence that what it measured happened: `web_update_Hz_x10` (distinct sim-time texts the
  page showed a second), `web_sim_speed_x10` (simulated seconds the page's clock advanced a
  wall second: ~10 if the run kept up), `web_plot_draws_Hz_x10` (plot redraws a second),
  `web_cpu_cores_x10` (CPU of the run, its lever controller and `cosim web`, in cores; not
  chromium's);
- the machine beside them: `web_machine_other_cores_x10` (cores busy outside the bench's own
  processes over the window: a neighbour) and `web_machine_steal_share_x10` (the share of the
  CPUs' time the hypervisor gave to other machines), both ~0 on an idle machine, and
  `web_machine_loop_ms_x10` (a fixed Python loop's time right after the window, beside the
  run: how fast the CPUs were);
- the work behind those rates, from /proc: `web_main_thread_cpu_ms_per_sim_s_x10` (CPU time of
  the renderer's main thread, the one that runs the page's script, style, layout and paint, per
  second of flight the page showed; also per painted frame and per wall second, and for the
  `?no3d` and `?full3d` tabs), `web_main_thread_cpu_wait_share_x10` (the share of the window it
  was runnable but waiting for a CPU: large means starved by the machine, and then the CPU
  figures are the scheduler's share, not the page's need) and chromium's other parts per
  second of flight (`web_chromium_{renderer_other,gpu,browser}_cpu_ms_per_sim_s_x10`);
- the mode measured (the light 3D view of `web/view3d.js` on software WebGL, its cap, pixel
  ratio, a 3D frame's cost and the gap between renders) and two ablations, each a second tab
  on the same run: `?no3d` (every message applied, nothing drawn in 3D) and `?full3d`
  (viser's own 3D rendering), with whether the run was still flying through each.

On a machine shared with other work the figures are lower than on an idle one: the caller
says which it was.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from typing import Any

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    # a headless tab is in the foreground, but chromium may still throttle its timers and
    # frames as for a background one: the measure is of the page, not of a throttle
    "--disable-background-timer-throttling",
    "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
]
_TICKS = os.sysconf("SC_CLK_TCK")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cosim(*args: str, err: Any = subprocess.DEVNULL) -> subprocess.Popen:
    """`err`: a file for its stderr (not a pipe nobody reads: that would block the run)."""
    return subprocess.Popen(
        [sys.executable, "-m", "cosim", *args],
        stdout=subprocess.DEVNULL,
        stderr=err,
        start_new_session=True,
    )


def _tail(f: Any) -> str:
    f.seek(0)
    lines = f.read().decode(errors="replace").strip().splitlines()
    return lines[-1] if lines else ""


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def _stat_cpu_s(path: str) -> tuple[int, float] | None:
    """(parent pid, user + system CPU seconds) from a /proc stat file (None if it is gone)."""
    try:
        with open(path) as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / _TICKS


def cpu_s(pids: list[int]) -> dict[int, float]:
    """User + system CPU seconds of these processes and all their descendants (/proc), by pid
    (a difference is taken over the pids present at both ends)."""
    children: dict[int, list[int]] = {}
    stats: dict[int, float] = {}
    for d in os.listdir("/proc"):
        if d.isdigit() and (st := _stat_cpu_s(f"/proc/{d}/stat")) is not None:
            children.setdefault(st[0], []).append(int(d))
            stats[int(d)] = st[1]
    out: dict[int, float] = {}
    todo = list(pids)
    while todo:
        p = todo.pop()
        if p in out or p not in stats:
            continue
        out[p] = stats[p]
        todo += children.get(p, [])
    return out


def chromium_cpu_s(root: int) -> dict[str, dict[int, float]]:
    """CPU seconds (user + system) of chromium's parts among `root`'s descendants, by part and
    pid: "main", each renderer's main thread (Chromium's "CrRendererMain"; Debian's build leaves
    it named "chromium"): the process's first thread, its tid its pid, which runs the page's
    script, style, layout and paint; "renderer_other", the renderers' other threads (the
    compositor, raster and the websocket worker); "gpu", the GPU process (SwiftShader: software
    WebGL and canvas); "browser", the rest. CPU time counts the work done, not the time spent
    waiting for a CPU on a loaded machine; but a main thread that always has work (a saturated
    page) gets the scheduler's share and does less per frame it skips, so read it with the
    wait share (`main_thread_wait_s`). A difference is taken over the pids present at both
    ends (`_cpu_delta_s`)."""
    out: dict[str, dict[int, float]] = {"main": {}, "renderer_other": {}, "gpu": {}, "browser": {}}
    for pid, total in cpu_s([root]).items():
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                cmd = f.read()
        except OSError:
            continue
        if b"chrom" not in cmd.split(b"\0")[0]:
            continue  # python, playwright's driver
        if b"--type=renderer" in cmd:
            if (st := _stat_cpu_s(f"/proc/{pid}/task/{pid}/stat")) is not None:
                out["main"][pid] = st[1]
                out["renderer_other"][pid] = total - st[1]
        else:
            out["gpu" if b"--type=gpu-process" in cmd else "browser"][pid] = total
    return out


def main_thread_wait_s(root: int) -> dict[int, float]:
    """Seconds each renderer's main thread (as in `chromium_cpu_s`) spent runnable but waiting
    for a CPU (/proc schedstat's run-queue time), by pid. Its share of the window says whether
    the page's main thread was starved by the machine (then its CPU a wall second is the
    scheduler's share, not the page's need, and the page does less per frame it skips)."""
    out: dict[int, float] = {}
    for pid in chromium_cpu_s(root)["main"]:
        try:
            with open(f"/proc/{pid}/task/{pid}/schedstat") as f:
                out[pid] = int(f.read().split()[1]) / 1e9
        except (OSError, IndexError, ValueError):
            continue
    return out


def _cpu_delta_s(c0: dict[int, float], c1: dict[int, float]) -> float:
    return sum(c1[k] - c0[k] for k in c0 if k in c1)


_GL_COUNT = """(() => {
  window._fdGl = 0;
  for (const C of [window.WebGLRenderingContext, window.WebGL2RenderingContext]) {
    if (!C) continue;
    for (const m of ["drawArrays", "drawElements", "drawArraysInstanced", "drawElementsInstanced"]) {
      const f = C.prototype[m];
      if (f) C.prototype[m] = function (...a) { window._fdGl++; return f.apply(this, a); };
    }
  }
})();"""
"""Before the page's scripts: count the WebGL draw calls (the 3D view's rendering)."""

_PROBE = """() => {
  window._fd = {raf: 0, gl_frames: 0, vals: new Set(), gl: window._fdGl || 0,
    t0: performance.now(), r3d: window.fdView3d ? window.fdView3d.renders : 0};
  const f = () => {
    window._fd.raf++;
    const g = window._fdGl || 0;
    if (g !== window._fd.gl) { window._fd.gl_frames++; window._fd.gl = g; }
    const e = document.getElementById('sim-time');
    if (e) window._fd.vals.add(e.textContent);
    requestAnimationFrame(f);
  };
  requestAnimationFrame(f);
  const e = document.getElementById('sim-time');
  return e ? e.textContent : null;
}"""
"""Counts animation frames, the frames in which the 3D view drew, and distinct sim-time texts."""


_PAGE_TIME = {
    "task": "TaskDuration",
    "script": "ScriptDuration",
    "style": "RecalcStyleDuration",
    "layout": "LayoutDuration",
}
"""Chromium's Performance.getMetrics durations (seconds of the page's main thread)."""


def _metrics(cdp: Any) -> dict[str, float]:
    return {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}


def _wait_ready(page: Any, deadline: float, load_s: float) -> None:
    """Until the page shows its panels and has every plot (or the deadline)."""
    while not page.evaluate(
        "() => !!(window.fdPlots && document.getElementById('sim-time') && "
        "Object.keys(window.fdPlots.plots).length >= 4)"
    ):
        if time.monotonic() > deadline:
            raise RuntimeError(f"the page showed no values and plots in {load_s:g} s")
        time.sleep(0.5)


def _wait_http(url: str, proc: subprocess.Popen, deadline: float) -> None:
    while True:
        try:
            urllib.request.urlopen(url, timeout=1.0).read(10)
            return
        except OSError:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError("cosim web did not come up") from None
            time.sleep(0.3)


def _wait_flying(page: Any, host: subprocess.Popen, deadline: float) -> None:
    """Until the page shows the run's first values (JSBSim and the lever kernel take a while
    to start on a loaded machine)."""
    while (_sim_s(page) or 0.0) <= 0.0:
        if time.monotonic() > deadline or host.poll() is not None:
            raise RuntimeError("the run did not reach the page")
        time.sleep(0.5)


def _sim_s(page: Any) -> float | None:
    return _num(page.evaluate("() => document.getElementById('sim-time')?.textContent ?? null"))


def _control_paint_Hz(ctx: Any, seconds: float = 3.0) -> float:
    """Animation frames a second of a blank tab in the same browser: what the measure reads
    when nothing holds the page back (it would expose a throttled or capped frame rate)."""
    blank = ctx.new_page()
    try:
        blank.goto("about:blank")
        blank.evaluate(_PROBE)
        time.sleep(seconds)
        return round(blank.evaluate(_RATE), 1)
    finally:
        blank.close()


_RATE = "() => window._fd.raf / ((performance.now() - window._fd.t0) / 1e3)"
"""Animation frames a second since the probe, over the page's own interval."""


def _ablation(ctx: Any, url: str, flag: str, load_s: float, host: Any, seconds: float = 10.0):
    """The same run in a second tab at `?flag` (the first tab closed), over `seconds`:
    `full3d` (viser's own 3D rendering: at full resolution, on every scene change and 250 ms
    after it) or `no3d` (the 3D view applies every message but draws nothing: what the 3D
    rendering costs; hiding its canvas instead stopped viser applying messages at all)."""
    page = ctx.new_page()
    page.add_init_script(_GL_COUNT)
    page.goto(url + ("&" if "?" in url else "?") + flag, timeout=1e3 * load_s)
    _wait_ready(page, time.monotonic() + load_s, load_s)
    s0 = _num(page.evaluate(_PROBE))
    k0 = chromium_cpu_s(os.getpid())["main"]
    page.wait_for_timeout(1e3 * seconds)
    k1 = chromium_cpu_s(os.getpid())["main"]
    r = page.evaluate(_READ)
    flying = host.poll() is None
    page.close()
    s1, dt = _num(r["sim"]), r["dt"]
    sim_s = s1 - s0 if s0 is not None and s1 is not None else 0.0
    sim = sim_s / dt
    return {"paint": round(r["raf"] / dt, 1), "update": round(r["vals"] / dt, 1),
            "scene": round(r["gl_frames"] / dt, 1), "sim": round(sim, 2), "mode": r["mode3d"],
            "renders": round(r["renders3d"] / dt, 1), "flying": int(flying and sim > 0),
            "main_ms_per_sim_s": _per(1e3 * _cpu_delta_s(k0, k1), sim_s)}  # fmt: skip


def _per(x: float, n: float) -> float:
    return round(x / n, 1) if n > 0 else 0.0


def _open(ctx: Any, url: str, load_s: float) -> tuple[Any, list[int]]:
    """The tab, with the WebGL draw counter and a count of the bytes its websockets receive."""
    page = ctx.new_page()
    page.add_init_script(_GL_COUNT)
    received = [0]

    def on_ws(ws: Any) -> None:
        ws.on("framereceived", lambda p: received.__setitem__(0, received[0] + len(p)))

    page.on("websocket", on_ws)
    page.goto(url, timeout=1e3 * load_s)
    return page, received


def _cores(c0: dict[int, float], c1: dict[int, float], dt: float) -> float:
    return round(sum(c1[p] - c0[p] for p in c0 if p in c1) / dt, 2)


def machine_ticks() -> list[int]:
    """The machine's CPU time so far by /proc/stat (all CPUs, clock ticks): user, nice, system,
    idle, iowait, irq, softirq, steal (the time its hypervisor gave to other machines). Only
    the steal is read from it: the rest is sampled at the scheduler's tick, and on this
    virtual machine it read 0.05 cores busy beside a x10 run that took 0.73-0.82 (its
    processes' own counts, /proc/<pid>/stat), whose threads wake 1,000-3,000 times a second
    between ticks (session 40)."""
    with open("/proc/stat") as f:
        fields = f.readline().split()
    return [int(x) for x in fields[1:9]]


def all_cpu_s() -> dict[int, float]:
    """CPU seconds of every process on the machine (`cpu_s` of init's and kthreadd's trees)."""
    return cpu_s([1, 2])


def machine_loop_ms(reps: int = 5) -> float:
    """The machine's speed now: the fastest of `reps` runs of a fixed pure-Python loop (200,000
    additions), in ms. The same run of the same code took 0.77 and 1.12 cores at x10 on this
    virtual machine within a day with no steal and nothing beside it (session 40): its CPUs'
    speed changes under it, and this reads how fast they are while the bench runs."""
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        x = 0
        for i in range(200_000):
            x += i
        best = min(best, time.perf_counter() - t)
    return round(1e3 * best, 2)


def machine_state(
    ticks: tuple[list[int], list[int]],
    every: tuple[dict[int, float], dict[int, float]],
    dt: float,
    ours_cores: float,
) -> dict[str, float]:
    """What else the machine did over a window of `dt` wall seconds: the cores its other
    processes took (`every`: `all_cpu_s` at the window's ends, less `ours_cores`, the bench's
    own tree) and the share of the CPUs' time the hypervisor took (`ticks`: `machine_ticks` at
    the ends). An idle machine reads ~0 of both; figures measured beside a busy neighbour or
    under steal are not the project's."""
    d = [b - a for a, b in zip(*ticks, strict=True)]
    total = sum(d)
    steal = round(d[7] / total, 3) if total > 0 else 0.0
    others = _cpu_delta_s(*every) / dt - ours_cores if dt > 0 else 0.0
    return {"other_cores": round(max(others, 0.0), 2), "steal_share": steal}


_READ = """() => { const e = document.getElementById('sim-time'); const v = window.fdView3d;
  return {raf: window._fd.raf, vals: window._fd.vals.size, gl_frames: window._fd.gl_frames,
    draws: window.fdPlots.stats.draws, dt: (performance.now() - window._fd.t0) / 1e3,
    sim: e ? e.textContent : null, mode3d: v ? v.mode : null,
    renders3d: v ? v.renders - window._fd.r3d : 0, cap3d: v ? v.rate_Hz : null,
    dpr3d: v ? v.dpr : null, gap3d: v ? v.gap_ms : null, cost3d: v ? v.cost_ms : null,
    passes: window.fdPlots.stats.passes, told3d: v ? v.told !== null : false}; }"""
"""The page's counts since the probe, over the page's own interval (a busy page answers late:
the wall time around an evaluate is not the interval counted); the 3D view's mode, the
renders it asked for and whether it told the server that it draws light (`web/view3d.js`)."""


def _num(text: str | None) -> float | None:
    try:
        return float(text.split()[0]) if text else None
    except ValueError:
        return None


def _window(page: Any, cdp: Any, pids: dict[str, int], received: list[int], window_s: float):
    """Everything measured over the window: (page counts, bytes/s, cores, metrics). The bytes
    and CPU are taken right at the window's ends (wait_for_timeout lets playwright count the
    websocket frames meanwhile); the page's figures over the page's own interval."""
    s0 = _num(page.evaluate(_PROBE))
    d0 = page.evaluate("() => window.fdPlots.stats.draws")
    r: dict[str, Any] = {}
    m0 = _metrics(cdp)
    b0 = received[0]
    c0 = {k: cpu_s([p]) for k, p in pids.items()}
    k0 = chromium_cpu_s(pids["browser"])
    w0 = main_thread_wait_s(pids["browser"])
    t0 = time.monotonic()
    mt0, e0 = machine_ticks(), all_cpu_s()
    page.wait_for_timeout(1e3 * window_s)
    mt1, e1 = machine_ticks(), all_cpu_s()
    b1, c1 = received[0], {k: cpu_s([p]) for k, p in pids.items()}
    k1 = chromium_cpu_s(pids["browser"])
    w1 = main_thread_wait_s(pids["browser"])
    dt = time.monotonic() - t0
    r["main_wait_s"] = _cpu_delta_s(w0, w1)
    r["chromium_ms"] = {k: 1e3 * _cpu_delta_s(k0[k], k1[k]) for k in k0}
    r["main_ms"] = r["chromium_ms"]["main"]
    r["wall_s"] = dt
    r.update(page.evaluate(_READ))
    m1 = _metrics(cdp)
    r["draws"] -= d0
    s1 = _num(r["sim"])
    r["sim_s"] = (s1 - s0) if s0 is not None and s1 is not None else 0.0
    cpu = {k: _cores(c0[k], c1[k], dt) for k in pids}
    # the bench's tree holds chromium, the view and the run (its children); the loop runs
    # once everything of the window is read (its CPU in none of the window's figures)
    r["machine"] = {**machine_state((mt0, mt1), (e0, e1), dt, cpu["browser"]),
                    "loop_ms": machine_loop_ms()}  # fmt: skip
    return r, (b1 - b0) / dt, cpu, (m0, m1, r["dt"])


def _figures(
    tag: str,
    r: dict[str, Any],
    dt: float,
    bytes_per_s: float,
    cpu: dict[str, float],
    metrics: tuple[dict[str, float], dict[str, float]],
    control_Hz: float,
    no3d: dict[str, Any],
    full: dict[str, Any],
) -> dict[str, Any]:
    """The bench's figures from the window's counts (`measure`)."""
    m0, m1 = metrics
    return {
        "web_bytes_per_s_per_tab": int(bytes_per_s),
        f"web_paint_Hz_x{tag}": round(r["raf"] / dt, 1),
        f"web_scene_frames_Hz_x{tag}": round(r["gl_frames"] / dt, 1),
        f"web_update_Hz_x{tag}": round(r["vals"] / dt, 1),
        f"web_plot_draws_Hz_x{tag}": round(r["draws"] / dt, 1),
        f"web_sim_speed_x{tag}": round(r["sim_s"] / dt, 2),
        f"web_cpu_cores_x{tag}": round(cpu["run"] + cpu["view"], 2),
        f"web_cpu_cores_run_x{tag}": cpu["run"],
        f"web_cpu_cores_view_x{tag}": cpu["view"],
        f"web_cpu_cores_browser_x{tag}": round(cpu["browser"] - cpu["run"] - cpu["view"], 2),
        "web_paint_Hz_blank_tab": control_Hz,
        # the machine beside them over the window: cores busy outside the bench's processes
        # (a neighbour: ~0 on an idle machine), the hypervisor's steal share of the CPUs, and
        # how fast its CPUs ran (a fixed Python loop, right after the window, beside the run)
        **{f"web_machine_{k}_x{tag}": v for k, v in r["machine"].items()},
        # the work behind it, independent of the machine's load: CPU time of the renderer's
        # main thread (procfs, "CrRendererMain") per second of flight the page showed, per
        # painted frame and per wall second
        f"web_main_thread_cpu_ms_per_sim_s_x{tag}": _per(r["main_ms"], r["sim_s"]),
        f"web_main_thread_cpu_ms_per_frame_x{tag}": _per(r["main_ms"], r["raf"]),
        f"web_main_thread_cpu_ms_per_s_x{tag}": _per(r["main_ms"], r["wall_s"]),
        # the share of the window the main thread was runnable but waited for a CPU: near 0
        # on an idle machine; when it is large the thread was starved and the CPU figures
        # above are the scheduler's share, not the page's need
        f"web_main_thread_cpu_wait_share_x{tag}": round(r["main_wait_s"] / r["wall_s"], 2),
        f"web_main_thread_cpu_ms_per_sim_s_without_3d_x{tag}": no3d["main_ms_per_sim_s"],
        # and chromium's other parts per second of flight shown (the renderer's other threads,
        # the GPU process running SwiftShader, the browser process)
        **{
            f"web_chromium_{part}_cpu_ms_per_sim_s_x{tag}": _per(ms, r["sim_s"])
            for part, ms in r["chromium_ms"].items()
            if part != "main"
        },
        # the ablation: the same run in a tab at ?no3d (every message applied, nothing drawn)
        f"web_paint_Hz_without_3d_x{tag}": no3d["paint"],
        f"web_update_Hz_without_3d_x{tag}": no3d["update"],
        f"web_sim_speed_without_3d_x{tag}": no3d["sim"],
        f"web_run_flying_without_3d_x{tag}": no3d["flying"],
        "web_window_s": round(dt, 1),
        # the mode measured: the light 3D view (web/view3d.js: software WebGL) or viser's full one
        f"web_3d_light_x{tag}": int(r["mode3d"] == "light"),
        # the tab told the server so (web/tabs.py LIGHT_BUTTON): the scene came at its light rate
        f"web_3d_told_x{tag}": int(bool(r["told3d"])),
        f"web_3d_renders_Hz_x{tag}": round(r["renders3d"] / dt, 1),
        "web_3d_rate_cap_Hz": r["cap3d"] or 0,
        "web_3d_dpr": r["dpr3d"] or 0,
        # the light mode's own measure at the window's end: a 3D frame's cost over a plain one
        # and the gap it leaves between renders (cost / share of the main thread, >= 1 / cap)
        f"web_3d_cost_ms_x{tag}": round(r["cost3d"] or 0, 1),
        f"web_3d_gap_ms_x{tag}": round(r["gap3d"] or 0, 1),
        # the ablation: the same run in a tab at ?full3d (viser's own 3D rendering)
        f"web_paint_Hz_full3d_x{tag}": full["paint"],
        f"web_update_Hz_full3d_x{tag}": full["update"],
        f"web_scene_frames_Hz_full3d_x{tag}": full["scene"],
        f"web_sim_speed_full3d_x{tag}": full["sim"],
        f"web_3d_light_full3d_x{tag}": int(full["mode"] == "light"),
        f"web_run_flying_full3d_x{tag}": full["flying"],
        f"web_main_thread_cpu_ms_per_sim_s_full3d_x{tag}": full["main_ms_per_sim_s"],
        # where the page's main thread spends its time (ms a second, from Chromium's own
        # Performance metrics): scripts (viser's React updates, the plots), style and layout
        **{
            f"web_page_{name}_ms_per_s_x{tag}": round(1e3 * (m1[key] - m0[key]) / dt, 1)
            for name, key in _PAGE_TIME.items()
            if key in m0 and key in m1
        },
    }


def measure(
    speed: float = 10.0, window_s: float = 20.0, load_s: float = 300.0, query: str = ""
) -> dict[str, Any]:
    """Run, attach, open one tab, wait for values and plots, measure over `window_s`.
    `query`: appended to the page's URL (e.g. "?fixedDpr=0.5": viser's 3D view at a fixed,
    lower pixel ratio)."""
    from playwright.sync_api import sync_playwright

    if not os.path.exists(CHROMIUM):
        raise RuntimeError(f"chromium is not installed at {CHROMIUM}")
    ep = f"tcp/127.0.0.1:{_free_port()}"
    port = _free_port()
    tag = f"{speed:g}".replace(".", "_")
    # the view listens and the page is up first, then the run connects to it: the mission
    # (~180 s of wall time at x10) is measured in flight, not after a slow page has loaded
    web = _cosim("web", "--listen", ep, "--connect", "tcp/127.0.0.1:9", "--port", str(port))
    host: subprocess.Popen | None = None
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + load_s
        _wait_http(url, web, deadline)
        with (
            sync_playwright() as pw,
            tempfile.TemporaryDirectory() as profile,
            tempfile.TemporaryFile() as host_err,
        ):
            ctx = pw.chromium.launch_persistent_context(
                profile,
                executable_path=CHROMIUM,
                headless=True,
                args=FLAGS,
                viewport={"width": 1280, "height": 800},
            )
            control_Hz = _control_paint_Hz(ctx)
            page, received = _open(ctx, url + query, load_s)
            _wait_ready(page, deadline, load_s)
            host = _cosim(
                "run", "default", "--mode", "realtime", "--speed", f"{speed:g}", "--no-web",
                "--connect", ep, "--no-record", "--max-time", "3000", err=host_err,
            )  # fmt: skip
            _wait_flying(page, host, time.monotonic() + load_s)
            time.sleep(3.0)
            cdp = ctx.new_cdp_session(page)
            cdp.send("Performance.enable")
            pids = {"run": host.pid, "view": web.pid, "browser": os.getpid()}
            r, bytes_per_s, cpu, (m0, m1, dt) = _window(page, cdp, pids, received, window_s)
            alive = host.poll() is None
            why = "" if alive else _tail(host_err)
            page.close()
            no3d = _ablation(ctx, url + query, "no3d", load_s, host)
            full = _ablation(ctx, url + query, "full3d", load_s, host)
            ctx.close()
    finally:
        _stop(web)
        if host is not None:
            _stop(host)
    if not alive or r["sim_s"] <= 0:
        raise RuntimeError(f"the run was not flying through the window (ended: {not alive}) {why}")
    return _figures(tag, r, dt, bytes_per_s, cpu, (m0, m1), control_Hz, no3d, full)


def bench(quick: bool) -> dict[str, Any]:
    return measure(speed=10.0, window_s=10.0 if quick else 30.0)


if __name__ == "__main__":  # python -m cosim.bench.web [window_s [query]]
    import json

    a = sys.argv[1:]
    print(
        json.dumps(measure(window_s=float(a[0]) if a else 20.0, query=a[1] if len(a) > 1 else ""))
    )
