"""Realtime collection of a Node: what a late caller still receives (no zenoh: the raw queue is fed directly)."""

import time

from messages import WheelCmd, encode
from services.runtime.node import Node

from .bare_node import bare_node


def _bare_node(topics: tuple[str, ...]) -> Node:
    return bare_node(topics)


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
