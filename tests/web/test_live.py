"""The web view's bus side (web/live.py `LiveLink`) between real Zenoh sessions on 127.0.0.1:
its per-publisher counts and a view that stops reading."""

from __future__ import annotations

import threading

import pytest

from cosim.bus import BusConfig, open_bus
from cosim.contracts.messages import LeverIntent, LeverState
from tests.conftest import free_port
from tests.cosim.busutil import wait_for
from tests.web.test_view import lv

pytestmark = [pytest.mark.bus, pytest.mark.parallel]  # counts only: no timing is judged


def _pair(run: str):
    ep = f"tcp/127.0.0.1:{free_port()}"
    return open_bus(BusConfig(run=run, listen=(ep,))), BusConfig(run=run, connect=(ep,))


def test_the_views_own_intents_are_not_a_second_counter_under_the_hosts_copy():
    """The host puts the intent it flies on lever/intent every step (its own seq); when the
    virtual lever flies, that is the view's intent (source "web"). The view's own 10 Hz
    intents, read back as well, made a second seq counter under "lever/intent (web)", and each
    one read as a gap of the host's (seen: lost 487,300 in the README's screenshot)."""
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv1")
    view = View()
    link = LiveLink(cfg, view)
    try:
        k = host.keys
        echo = host.publisher(k.intent, LeverIntent, reliable=True)
        assert echo.wait_matching(30.0)
        for i in range(400):
            echo.put(LeverIntent(position_m=0.05, source="web"), t_s=0.01 * i)
            if i % 40 == 0:
                link.intent(0.05)  # the view's own virtual lever, published from its session
        assert wait_for(lambda: view.stats.get("lever/intent (web)") is not None, 30.0)
        assert wait_for(lambda: view.stats["lever/intent (web)"].count >= 400, 30.0)
        st = view.stats["lever/intent (web)"]
        assert st.count == 400 and st.lost == 0, st  # the host's copies only, none missing
    finally:
        link.close()
        host.close()


def test_a_view_stalled_for_a_fifos_worth_holds_up_no_publisher_and_loses_nothing():
    """`View.feed` held (a stalled view): a reliable publisher still puts a FIFO's worth of
    lever states (~4 s of them at x10); once the view reads again, every one arrives. Beyond the
    FIFO, Zenoh's behaviour was not pinned down (web/live.py's docstring): two FIFOs' worth
    passed alone here and failed once under load."""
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
        pub = host.publisher(host.keys.state, LeverState, reliable=True)
        assert pub.wait_matching(30.0)
        pub.put(lv(0.0, 0.0))
        assert held.wait(30.0)  # the intake thread is now held inside the view
        n = live.FIFO - 10  # the FIFO holds them all: the property does not hang on buffers
        done = threading.Event()

        def put() -> None:
            for i in range(1, n + 1):
                pub.put(lv(0.005 * i, 0.0))
            done.set()

        threading.Thread(target=put, daemon=True).start()
        # a hang guard, not a speed figure: a publisher held up by the view never finishes
        assert done.wait(120.0), "the publisher was held up by a view that stopped reading"
        release.set()
        st = lambda: view.stats.get("lever/state")  # noqa: E731
        assert wait_for(lambda: st() is not None and st().last_seq == n, 60.0), st()
        s = st()
        assert s.lost == 0 and s.count == n + 1, s  # seqs 0 to n, every one read
    finally:
        release.set()
        link.close()
        host.close()


def test_a_runs_first_samples_read_in_the_pass_of_its_start_are_kept():
    """The run's `start` event and its first samples wait in the FIFOs together (a view that
    got no CPU for a while: at x10, 20 ms is 0.2 s of flight). One pass reads host/events
    first, so the start's clear comes before them and they are kept: the summary's flown time
    counts from the run's first state (read last, the clear took them: 2.8 s late in a run)."""
    from cosim.contracts.messages import Event, PowertrainState
    from tests.web.test_view import pt
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv4")
    view = View()
    link = LiveLink(cfg, view)
    try:
        link._stop.set()  # the passes by hand: one read() is one pass
        link._intake.join(5.0)
        k = host.keys
        pts = host.publisher(k.powertrain, PowertrainState, reliable=True)
        events = host.publisher(k.events, Event, reliable=True)
        probe = host.publisher(f"{k.prefix}/probe", Event, reliable=True)
        seen = link.bus.poller(f"{k.prefix}/probe", Event, 16)
        assert pts.wait_matching(30.0) and events.wait_matching(30.0) and probe.wait_matching(30)
        events.put(Event(kind="start", detail="default"), t_s=0.0)
        pts.put(pt(0.0, soc=0.9))  # the run's first state
        pts.put(pt(0.01, soc=0.9))
        probe.put(Event(kind="probe"))  # behind them all, from the same session
        assert wait_for(lambda: seen.poll() is not None, 30.0)
        link.read()
        assert view.run_epoch == 1
        assert view._t0_s == 0.0 and view._soc0 == 0.9  # from the run's first state
        assert view.snapshot().tracks["power"][1] == 1, view.snapshot().tracks  # 0.5 s samples
    finally:
        link.close()
        host.close()


def test_a_message_the_view_cannot_take_stops_neither_its_key_nor_the_others():
    """`View.feed` raising on every powertrain state (a bug of the view's; a key read before
    the others in a pass): each is logged (the first few) and counted, and the pass goes on, on that key
    and the keys read after it."""
    from cosim.contracts.messages import PowertrainState
    from tests.web.test_view import pt
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv3")
    view = View()
    feed = view.feed

    def broken(key, msg, wall_s=None):
        if key.endswith("host/powertrain"):
            raise RuntimeError("a view bug")
        feed(key, msg, wall_s)

    view.feed = broken  # type: ignore[method-assign]
    link = LiveLink(cfg, view)
    try:
        pts = host.publisher(host.keys.powertrain, PowertrainState, reliable=True)
        pub = host.publisher(host.keys.state, LeverState, reliable=True)
        assert pts.wait_matching(30.0) and pub.wait_matching(30.0)
        for i in range(10):
            pts.put(pt(0.01 * i))
            pub.put(lv(0.005 * i, 0.0))
        st = lambda: view.stats.get("lever/state")  # noqa: E731
        assert wait_for(lambda: st() is not None and st().last_seq == 9, 30.0), st()
        assert wait_for(lambda: link.failed == 10, 30.0), link.failed
    finally:
        link.close()
        host.close()
