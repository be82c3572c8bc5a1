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


def test_a_view_that_stops_reading_never_holds_up_the_run_and_misses_nothing_unseen():
    """`View.feed` held (a stalled view): a reliable publisher still puts 3 FIFOs' worth of
    lever states (Zenoh does not wait for the view); once the view reads again it has the
    FIFO's worth and counts the rest as lost by their sequence numbers."""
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
        n = 3 * live.FIFO
        done = threading.Event()

        def put() -> None:
            for i in range(1, n + 1):
                pub.put(lv(0.005 * i, 0.0))
            done.set()

        threading.Thread(target=put, daemon=True).start()
        # a hang guard, not a speed figure: a FIFO that made Zenoh wait would never finish
        assert done.wait(120.0), "the publisher was held up by a view that stopped reading"
        release.set()
        pub.put(lv(0.005 * (n + 1), 0.0))  # after the stall: the gap shows at its seq
        st = lambda: view.stats.get("lever/state")  # noqa: E731
        assert wait_for(lambda: st() is not None and st().last_seq == n + 1, 60.0), st()
        s = st()
        # seqs 0 to n + 1: each read or counted as lost (what Zenoh keeps for a stalled
        # reader beyond its FIFO is its own buffering: here every one arrived, 24,578 of 24,578)
        assert s.count + s.lost == n + 2, s
    finally:
        release.set()
        link.close()
        host.close()


def test_the_intake_goes_on_after_a_message_the_view_cannot_take():
    """`View.feed` raising once (a bug of the view's on one message) is logged, and the next
    messages still reach the view: the intake thread does not die with it."""
    from web.live import LiveLink
    from web.view import View

    host, cfg = _pair("lv3")
    view = View()
    feed = view.feed
    raised = []

    def once(key, msg, wall_s=None):
        if not raised:
            raised.append(msg)
            raise RuntimeError("a view bug")
        feed(key, msg, wall_s)

    view.feed = once  # type: ignore[method-assign]
    link = LiveLink(cfg, view)
    try:
        pub = host.publisher(host.keys.state, LeverState, reliable=True)
        assert pub.wait_matching(30.0)
        for i in range(10):
            pub.put(lv(0.005 * i, 0.0))
        st = lambda: view.stats.get("lever/state")  # noqa: E731
        assert wait_for(lambda: st() is not None and st().last_seq == 9, 30.0), st()
        assert raised and link.failed == 1
    finally:
        link.close()
        host.close()
