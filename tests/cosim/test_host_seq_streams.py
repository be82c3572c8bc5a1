"""SeqStreams tells one publisher (restarts and losses included) from two interleaved ones."""

from __future__ import annotations

from cosim.host.seq_streams import SeqStreams


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def feed(s: SeqStreams, clock: Clock, seqs: list[int], dt: float = 0.01) -> None:
    for q in seqs:
        clock.t += dt
        s.see(q)


def test_one_publisher_with_losses_is_one_source():
    c = Clock()
    s = SeqStreams(clock=c)
    feed(s, c, [0, 1, 2, 5, 6, 50, 51])  # lost messages: gaps forward
    assert s.sources() == 1 and s.max_sources == 1 and s.interleavings == 0


def test_a_restarted_publisher_is_one_source():
    c = Clock()
    s = SeqStreams(clock=c)
    feed(s, c, list(range(100, 120)))
    feed(s, c, list(range(0, 20)))  # a new process: seq from 0, the old one silent
    assert s.max_sources == 1
    c.t += 1.0
    assert s.sources() == 0  # everything silent for longer than idle_s


def test_two_interleaved_publishers_are_two_sources():
    # the README's old recipe: 174, 61, 175, 62 ... on lever/scene
    c = Clock()
    s = SeqStreams(clock=c)
    seqs = [x for pair in zip(range(174, 200), range(61, 87), strict=True) for x in pair]
    feed(s, c, seqs, dt=0.005)
    assert s.sources() == 2 and s.max_sources == 2
    assert s.interleavings > 20
    # the second one stops: one source again after idle_s
    feed(s, c, list(range(200, 300)))
    assert s.sources() == 1 and s.max_sources == 2


def test_two_publishers_with_equal_seqs_are_two_sources():
    c = Clock()
    s = SeqStreams(clock=c)
    feed(s, c, [x for q in range(10, 40) for x in (q, q)], dt=0.005)
    assert s.max_sources == 2
