"""Duplicate node numbers seen from the host: heartbeat tracks (remnant.can.client)."""
from __future__ import annotations

from remnant.can.client import HeartbeatTracks


def feed(beats):
    """Clashes of a list of (t_s, node, uptime_ms, channels) heartbeats."""
    tr = HeartbeatTracks()
    return [c for t, node, up, ch in beats if (c := tr.add(node, up, ch, t)) is not None]


def test_one_node_beating_is_no_clash():
    assert feed([(i * 0.1, 0, 5000 + 100 * i, 16) for i in range(50)]) == []


def test_restart_opens_a_new_track_without_clash():
    before = [(i * 0.1, 0, 9000 + 100 * i, 16) for i in range(10)]
    after = [(1.2 + i * 0.1, 0, 10 + 100 * i, 16) for i in range(10)]
    assert feed(before + after) == []


def test_two_senders_interleaving_clash():
    a = [(i * 0.1, 0, 7000 + 100 * i, 16) for i in range(10)]
    b = [(0.05 + i * 0.1, 0, 300 + 100 * i, 16) for i in range(10)]
    clashes = feed(sorted(a + b))
    assert clashes and clashes[0] in ((7000, 300), (300, 7000), (7000, 400), (7100, 300), (300, 7100))


def test_other_content_same_uptime_is_another_sender():
    a = [(i * 0.1, 0, 100 * i, 16) for i in range(5)]
    b = [(0.05 + i * 0.1, 0, 100 * i + 50, 8) for i in range(5)]  # consistent uptime, other channel count
    assert feed(sorted(a + b))


def test_nodes_are_apart_and_uptime_wraps():
    beats = [(i * 0.1, n, (2**32 - 300 + 100 * i + 77 * n) % 2**32, 16) for i in range(10) for n in (0, 1)]
    assert feed(sorted(beats)) == []


def test_a_late_frame_after_a_gap_is_the_same_sender():
    """The bus down for 1.2 s: the node's heartbeat built before the gap (uptime 701) is sent
    after it, then the fresh ones (1828, ...)."""
    before = [(i * 0.1, 0, 101 + 100 * i, 16) for i in range(6)]  # ..., 601 at 0.5 s
    after = [(1.7, 0, 701, 16)] + [(1.73 + i * 0.1, 0, 1828 + 100 * i, 16) for i in range(10)]
    assert feed(before + after) == []


def test_a_second_node_just_outside_the_slack_is_found():
    """Uptimes within SLACK_MS (0.5 s) of each other look like one sender (the nodes themselves
    still see DUPLICATE_NODE); 0.6 s apart they are two."""
    a = [(i * 0.1, 0, 5000 + 100 * i, 16) for i in range(20)]
    b = [(0.05 + i * 0.1, 0, 4450 + 100 * i, 16) for i in range(20)]  # 600 ms behind a's clock
    assert feed(sorted(a + b))
