"""The web view's bus side (web/live.py `LiveLink`) between real Zenoh sessions on 127.0.0.1:
what it subscribes to, a view that stops reading, the order of a run's start and its frames,
and a message the view cannot take."""

from __future__ import annotations

import threading

import pytest

from cosim.bus import BusConfig, open_bus
from cosim.contracts.messages import Event, LeverIntent, LeverState, ObserverFrame
from tests.conftest import free_port
from tests.cosim.busutil import wait_for
from tests.web.test_view import ac, lv, pt

pytestmark = [pytest.mark.bus, pytest.mark.parallel]  # counts only: no timing is judged


def _pair(run: str):
    ep = f"tcp/127.0.0.1:{free_port()}"
    return open_bus(BusConfig(run=run, listen=(ep,))), BusConfig(run=run, connect=(ep,))


def frame(t, soc=0.8, x=0.05, east=0.0, intent=None, run=1):
    return ObserverFrame(
        t_s=t, run=run, aircraft=ac(t, east), powertrain=pt(t, soc=soc), state=lv(t, x),
        intent=intent,
    )  # fmt: skip


def _probe(host, link):
    """A message behind everything put so far from `host`'s session, and a wait for it: then a
    pass of `link.read()` by hand reads what was put before it."""
    k = host.keys
    probe = host.publisher(f"{k.prefix}/probe", Event, reliable=True)
    seen = link.bus.poller(f"{k.prefix}/probe", Event, 16)
    assert probe.wait_matching(30.0)
    return lambda: (probe.put(Event(kind="probe")), wait_for(lambda: seen.poll() is not None, 30))


def _by_hand(host, link):
    """`link`'s passes by hand (one `link.read()` is one pass): its intake thread stopped, the
    host's frame and event publishers matched, and `behind()` (`_probe`)."""
    link._stop.set()
    link._intake.join(5.0)
    k = host.keys
    frames = host.publisher(k.observer, ObserverFrame, reliable=True)
    events = host.publisher(k.events, Event, reliable=True)
    behind = _probe(host, link)
    assert frames.wait_matching(30.0) and events.wait_matching(30.0)
    return frames, events, behind


def test_the_view_reads_the_hosts_frames_not_the_streams_themselves():
    """A live view subscribes to host/events and host/observer only: the lever's streams and the
    host's own (observers-only publishers) have no match from it, so at x10 none of their
    ~5,300 messages a second goes to it. The streams in the frames are shown as such: the
    intent the host flies (here the web's) on a line of its own, its rate from its seq, its
    losses unknown to the view (-1)."""
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv1")
    view = View()
    link = LiveLink(cfg, view)
    try:
        k = host.keys
        frames = host.publisher(k.observer, ObserverFrame, reliable=True, observers_only=True)
        assert frames.wait_matching(30.0)
        for key, kind in ((k.state, LeverState), (k.intent, LeverIntent)):
            assert not host.publisher(key, kind, observers_only=True).matching, key
        for i in range(40):
            web = LeverIntent(seq=i, t_s=0.01 * i, position_m=0.05, source="web")
            frames.put(frame(0.01 * i, intent=web), t_s=0.01 * i)
        assert wait_for(lambda: view.stats.get("host/observer") is not None, 30.0)
        assert wait_for(lambda: view.stats["host/observer"].count == 40, 30.0)
        assert view.stats["host/observer"].lost == 0
        carried = view.stats["lever/intent (web, in host/observer)"]
        assert carried.count == 40 and carried.lost == -1 and carried.carried
        assert view.snapshot().intent.source == "web"
    finally:
        link.close()
        host.close()


def test_a_view_stalled_for_a_fifos_worth_holds_up_no_publisher_and_loses_nothing():
    """`View.feed` held (a stalled view): a reliable publisher still puts a FIFO's worth of
    frames (~27 s of them at x10); once the view reads again, every one arrives. Beyond the
    FIFO, Zenoh's behaviour was not pinned down (web/live.py's docstring)."""
    from web import live
    from web.view import View

    host, cfg = _pair("lv2")
    view = View()
    held = threading.Event()
    release = threading.Event()
    feed = view.feed

    def stalled(key, msg, wall_s=None):
        held.set()
        release.wait()
        feed(key, msg, wall_s)

    view.feed = stalled  # type: ignore[method-assign]
    link = live.LiveLink(cfg, view)
    try:
        pub = host.publisher(host.keys.observer, ObserverFrame, reliable=True)
        assert pub.wait_matching(30.0)
        pub.put(frame(0.0))
        assert held.wait(30.0)  # the intake thread is now held inside the view
        n = live.FIFO - 10  # the FIFO holds them all: the property does not hang on buffers
        done = threading.Event()

        def put() -> None:
            for i in range(1, n + 1):
                pub.put(frame(0.005 * i))
            done.set()

        threading.Thread(target=put, daemon=True).start()
        # a hang guard, not a speed figure: a publisher held up by the view never finishes
        assert done.wait(120.0), "the publisher was held up by a view that stopped reading"
        release.set()
        st = lambda: view.stats.get("host/observer")  # noqa: E731
        assert wait_for(lambda: st() is not None and st().last_seq == n, 60.0), st()
        s = st()
        assert s.lost == 0 and s.count == n + 1, s  # seqs 0 to n, every one read
    finally:
        release.set()
        link.close()
        host.close()


def test_a_runs_first_frames_read_in_the_pass_of_its_start_are_kept():
    """The run's `start` event and its first frames wait in the FIFOs together (a view that
    got no CPU for a while: at x10, 20 ms is 0.2 s of flight). One pass reads host/events
    first, so the start's clear comes before them and they are kept: the summary's flown time
    counts from the run's first state (read last, the clear took them: 2.8 s late in a run)."""
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv4")
    view = View()
    link = LiveLink(cfg, view)
    try:
        frames, events, behind = _by_hand(host, link)
        events.put(Event(kind="start", detail="default", value=0.0), t_s=0.0)
        frames.put(frame(0.0, soc=0.9))  # the run's first state
        frames.put(frame(0.01, soc=0.9))
        behind()
        link.read()
        assert view.run_epoch == 1
        assert view._t0_s == 0.0 and view._soc0 == 0.9  # from the run's first state
        assert view.snapshot().tracks["power"][1] == 1, view.snapshot().tracks  # 0.5 s samples
    finally:
        link.close()
        host.close()


def test_at_a_reset_the_old_runs_frames_read_after_the_start_are_dropped():
    """At a reset the old run's last frames and the new run's `start` wait together; the pass
    reads the start first (above), then the frames. The start's value is the new run's number
    (cosim.host.mission), so the old run's frames are dropped, not drawn into the new run's
    picture (before the frames, they were kept: a known gap at session 38's stop)."""
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv5")
    view = View()
    link = LiveLink(cfg, view)
    try:
        frames, events, behind = _by_hand(host, link)
        for i in range(3):  # the old run (1), up to its reset: SoC 50 %, 5 km east
            frames.put(frame(100.0 + 0.5 * i, soc=0.5, east=5000.0, run=1))
        events.put(Event(kind="start", detail="default", value=2.0), t_s=101.5)
        for i in range(2):  # the new run (2): SoC 90 %, at the airfield
            frames.put(frame(101.5 + 0.5 * i, soc=0.9, east=0.0, run=2))
        behind()
        link.read()
        s = view.snapshot()
        assert view.frames_dropped == 3 and view.stats["host/observer"].count == 5
        assert view._soc0 == 0.9 and s.powertrain.soc_norm == 0.9
        assert [p.east_m for p in s.trail] == [0.0], s.trail  # no point of the old run
        _, rows = view.power.since(0)
        assert [r[0] for r in rows] == [101.5, 102.0], rows
    finally:
        link.close()
        host.close()


def test_a_message_the_view_cannot_take_stops_neither_its_pass_nor_its_key():
    """`View.feed` raising on host/events (a bug of the view's, on the key read first in each
    pass): each is logged (the first few) and counted, and the same pass goes on, to the next
    event and to the frames after it (caught a pass at a time, not a message at a time, the
    frames would wait for the next pass: the one pass here would not reach them)."""
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv3")
    view = View()
    feed = view.feed

    def broken(key, msg, wall_s=None):
        if isinstance(msg, Event) and msg.kind == "bad":
            raise RuntimeError("a view bug")
        feed(key, msg, wall_s)

    view.feed = broken  # type: ignore[method-assign]
    link = LiveLink(cfg, view)
    try:
        pub, events, behind = _by_hand(host, link)  # one pass by hand
        for i in range(4):
            events.put(Event(kind="bad" if i % 2 == 0 else "phase", detail="cruise"), t_s=0.1)
        for i in range(10):
            pub.put(frame(0.01 * i))
        behind()
        link.read()
        assert link.failed == 2
        assert view.stats["host/events"].count == 2  # the good events of that pass
        st = view.stats["host/observer"]
        assert st.count == 10 and st.last_seq == 9, st  # and every frame, in the same pass
    finally:
        link.close()
        host.close()


def test_a_host_whose_frames_no_one_read_starts_afresh_with_the_next_reader():
    """While no one subscribes, the host makes no frames, and its schedule starts afresh: a
    view that attaches later gets the current step first, not a step held from when the last
    view left (a held frame minutes old would be the new view's start: its SoC, fuel and
    flown time)."""
    from cosim.host.control import RunControl
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv6")
    control = RunControl(host)
    parts = lambda t, case: (ac(t, 0.0), pt(t, case=case, soc=0.5), None, None, None)  # noqa: E731
    try:
        control.new_run(1, 0.0, ac(0.0, 0.0), pt(0.0, soc=0.5), None, None, None)
        first = LiveLink(cfg, View())
        assert wait_for(lambda: control.observer.matched, 30.0)
        control.observe(0.00, *parts(0.00, "a"))  # put
        control.observe(0.01, *parts(0.01, "a"))  # held (the next grid point is at 1/30 s)
        first.close()
        assert wait_for(lambda: not control.observer.matched, 30.0)
        control.observe(300.0, *parts(300.0, "a"))  # no one reads: not made
        view = View()
        link = LiveLink(cfg, view)
        try:
            assert wait_for(lambda: control.observer.matched, 30.0)
            control.observe(600.0, *parts(600.0, "c"))  # a change: a held frame would go first
            st = lambda: view.stats.get("host/observer")  # noqa: E731
            assert wait_for(lambda: st() is not None and st().count >= 1, 30.0)
            assert st().count == 1 and view.snapshot().powertrain.t_s == 600.0, st()
        finally:
            link.close()
    finally:
        host.close()


@pytest.mark.slow
def test_a_view_on_a_lockstep_mission_sums_what_the_host_flew():
    """A whole mission, watched: `run_mission` in lockstep (its lever controller in a process
    of its own) with a view attached before the flight. The view's time per flow case, summed
    over the host's frames, equals the host's own summary (a count of exchange steps); its
    last powertrain state is the one at the mission's end event (the frame put before it);
    the lever state came in the frames; the host's reads are lines of their own (lockstep:
    its replies). Slow: the short mission."""
    from cosim.host.mission import run_mission
    from web.live import LiveLink
    from web.view import View

    view = View()
    links = []

    def attach(info):  # before the flight (the host waits for on_start)
        link = LiveLink(BusConfig(run="lv7", connect=(info["bus_endpoint"],)), view)
        links.append(link)
        assert wait_for(lambda: view.peers.get("host"), 30.0)  # the sessions are connected
        import time

        time.sleep(1.0)  # and the view's subscriptions reached the host (its matching status)

    try:
        r = run_mission(
            "short", mode="lockstep", run_id="lv7", listen=f"tcp/127.0.0.1:{free_port()}",
            on_start=attach, max_time_s=20.01,  # its end off the frames' 30 Hz grid
        )  # fmt: skip
        end = next(e for e in r.events if e.kind in ("completed", "time_limit"))
        assert wait_for(lambda: view.summary is not None, 30.0)
        assert wait_for(lambda: view.snapshot().powertrain.t_s == end.t_s, 30.0)
    finally:
        for link in links:
            link.close()
    s = view.snapshot()
    host_flow = r.summary["time_in_flow_case_s"]
    seen = {k: round(v, 3) for k, v in s.flow_time_s.items() if k != "none"}
    assert seen == {k: v for k, v in host_flow.items() if v}, (seen, host_flow)
    assert s.lever is not None and view.frames_dropped == 0
    assert s.stats["lever/reply (read by the host)"]["count"] > 0
    assert view.run_epoch == 1  # its start event seen (the host's run 1)


def test_an_external_pilots_stand_in_intent_is_shown_only_while_fresh():
    """With an external pilot the host flies no intent; the newest one another session put on
    lever/intent (a device's stand-in hand) goes in the frames while it is fresh, and never
    with a pilot of the host's own (a refused, old intent is not 'the intent')."""
    from cosim.host import control as ctl

    host, cfg = _pair("lv8")
    control = ctl.RunControl(host)
    other = open_bus(cfg)
    frames = other.poller(other.keys.observer, ObserverFrame, 64)
    hand = other.publisher(other.keys.intent, LeverIntent, reliable=True)
    parts = lambda t: (ac(t, 0.0), pt(t), None, None, None)  # noqa: E731

    seen: list[ObserverFrame] = []

    def frame_at(t):
        def there():
            seen.extend(iter(frames.poll, None))
            return any(f.t_s == t for f in seen)

        assert wait_for(there, 30.0), [f.t_s for f in seen]
        return [f for f in seen if f.t_s == t][-1]

    def hand_at(t):
        hand.put(LeverIntent(position_m=0.07, source="test"), t_s=t)
        assert wait_for(lambda: (control.outside_intent or (None, 0))[0] is not None, 30.0)

    try:
        assert wait_for(lambda: control.observer.matched, 30.0) and hand.wait_matching(30.0)
        control.new_run(1, 0.0, *parts(0.0))  # the host's own pilot
        hand_at(0.1)
        control.observe(1.0, *parts(1.0))
        assert frame_at(1.0).intent is None  # refused, and not shown
        control.new_run(2, 2.0, *parts(2.0), external=True)
        hand_at(2.1)
        control.observe(3.0, *parts(3.0))
        f = frame_at(3.0)
        assert f.intent is not None and f.intent.position_m == 0.07 and f.run == 2
        control.outside_intent = (control.outside_intent[0], -1e9)  # it came long ago
        control.observe(4.0, *parts(4.0))
        assert frame_at(4.0).intent is None
    finally:
        other.close()
        host.close()


@pytest.mark.slow
def test_a_paused_run_still_sends_its_frames_now_and_then():
    """Paused, the host loop does not step, but a real device's handle still moves: the host
    puts a frame now and then (5 a wall second), at the paused time, with the lever's newest
    state. A lockstep mission paused from the view's own run control, then resumed. Slow: the
    short mission, a lever process."""
    import time

    from cosim.host.mission import run_mission
    from web.live import LiveLink
    from web.view import View

    view = View()
    links, during = [], []

    def operator(link):
        assert wait_for(lambda: view.t_s > 2.0, 60.0)
        link.command("pause")
        assert wait_for(lambda: view.paused, 30.0)
        time.sleep(0.5)  # the frames of the last steps are in
        n0, t0 = view.stats["host/observer"].count, view.t_s
        time.sleep(2.0)
        during.append((view.stats["host/observer"].count - n0, view.t_s - t0))
        link.command("resume")

    def attach(info):  # before the flight (the host waits for on_start)
        link = LiveLink(BusConfig(run="lv9", connect=(info["bus_endpoint"],)), view)
        links.append(link)
        assert wait_for(lambda: view.peers.get("host"), 30.0)
        time.sleep(1.0)  # the view's subscriptions reached the host
        threading.Thread(target=operator, args=(link,), daemon=True).start()

    try:
        r = run_mission(
            "short", mode="lockstep", run_id="lv9", listen=f"tcp/127.0.0.1:{free_port()}",
            on_start=attach, max_time_s=20.01,
        )  # fmt: skip
    finally:
        for link in links:
            link.close()
    assert [e.kind for e in r.events if e.kind in ("pause", "resume")] == ["pause", "resume"]
    n, dt = during[0]
    assert n >= 4 and dt == 0.0, during  # ~10 in 2 s; the paused time stood still
