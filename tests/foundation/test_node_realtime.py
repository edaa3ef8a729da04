"""Realtime collection of a Node: what a late caller still receives (no zenoh: the raw queue is fed directly)."""

import itertools
import queue
import threading
import time

from messages import WheelCmd, encode
from services.runtime.faults import FaultGate
from services.runtime.node import Node


def _bare_node(topics: tuple[str, ...]) -> Node:
    """A Node's receiving half only: its raw queue, gates and counters, as ``Node.__init__`` sets them."""
    node = Node.__new__(Node)
    node.stop, node.lockstep = threading.Event(), False
    node._queue, node._held, node._seq = queue.SimpleQueue(), [], itertools.count()
    node.received, node.rejected = dict.fromkeys(topics, 0), dict.fromkeys(topics, 0)
    node.gates = {t: FaultGate(0, "world", t) for t in topics}
    node._logged_rejects = set()
    return node


def _arrive(node: Node, tick: int) -> None:
    cmd = WheelCmd(tick=tick, stamp=tick * 0.05, source="planner", left=0.1, right=0.1)
    node._queue.put(("planner", "wheel_cmd", encode(cmd), time.monotonic()))


def test_a_caller_past_its_deadline_still_gets_everything_that_arrived():
    node = _bare_node(("wheel_cmd",))
    for tick in range(3):
        _arrive(node, tick)
    inbox = node.collect_until(time.monotonic() - 1.0)  # a world a second behind its schedule
    assert [m.tick for m in inbox["wheel_cmd"]] == [0, 1, 2]
    assert node.received["wheel_cmd"] == 3


def test_a_caller_on_time_waits_until_its_deadline_and_gets_what_came_meanwhile():
    node = _bare_node(("wheel_cmd",))
    _arrive(node, 7)
    start = time.monotonic()
    inbox = node.collect_until(start + 0.05)
    assert time.monotonic() >= start + 0.05
    assert [m.tick for m in inbox["wheel_cmd"]] == [7]
