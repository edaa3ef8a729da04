"""No message stops a node (issue 17): failed steps are counted and answered, queues are bounded and shed counted."""

from __future__ import annotations

import time

import msgpack

from messages import WheelCmd, encode
from services.runtime import node as node_module

from .bare_node import bare_node


class _Publisher:
    def __init__(self):
        self.sent = []

    def put(self, payload: bytes) -> None:
        self.sent.append(payload)


def _wheel(tick: int, left: float = 0.1) -> WheelCmd:
    return WheelCmd(tick=tick, stamp=tick * 0.05, source="planner", left=left, right=left)


def _publishing_node(topics=("wheel_cmd",), outputs=("wheel_cmd",)):
    node = bare_node(topics, lockstep=True, service="planner")
    node.spec = type("Spec", (), {"publishes": outputs})()
    node.published = dict.fromkeys(outputs, 0)
    node._pubs = {t: _Publisher() for t in outputs}
    return node


def test_a_step_that_raises_is_counted_and_the_previous_outputs_are_held():
    node = _publishing_node()
    calls = []

    def step(tick, now, inbox):
        calls.append(tick)
        if tick == 1:
            raise IndexError("index 2 is out of bounds for axis 0 with size 2")
        return {"wheel_cmd": _wheel(tick, left=0.1 * (tick + 1))}

    for k in range(3):
        node._step(step, k, k * 0.05, {"wheel_cmd": [_wheel(k)]})
    sent = [msgpack.unpackb(p) for p in node._pubs["wheel_cmd"].sent]
    assert [m["tick"] for m in sent] == [0, 1, 2]  # lockstep still got its one output per tick
    assert sent[1]["left"] == sent[0]["left"] and sent[1]["stamp"] == 0.05  # tick 0's command, re-stamped
    assert node.rejected["step"] == 1 and node.rejected_from == {"step from planner": 1}
    assert node.steps == 3


def test_a_fallback_is_published_instead_when_the_step_has_one(caplog):
    node = _publishing_node()

    class Step:
        def __call__(self, tick, now, inbox):
            raise ZeroDivisionError("boom")

        def fallback(self, tick, now):
            return {"wheel_cmd": WheelCmd(tick=tick, stamp=now, source="planner", left=0.0, right=0.0)}

    for k in range(4):
        node._step(Step(), k, k * 0.05, {})
    sent = [msgpack.unpackb(p) for p in node._pubs["wheel_cmd"].sent]
    assert [(m["tick"], m["left"]) for m in sent] == [(k, 0.0) for k in range(4)]
    assert node.rejected["step"] == 4
    assert sum("ZeroDivisionError" in r.message for r in caplog.records) == 1  # logged once per kind


def test_undecodable_payloads_are_counted_by_topic_and_sender():
    node = bare_node(("wheel_cmd",), lockstep=True)
    for payload in (b"\xc1", msgpack.packb({"source": "mallory", "tick": 1}), encode(_wheel(0)) + b"x"):
        node._queue.put(("planner", "wheel_cmd", payload, time.monotonic()))
        node._take(0.0)
    assert node.rejected["wheel_cmd"] == 3
    assert node.rejected_from == {"wheel_cmd from ?": 2, "wheel_cmd from mallory": 1}


def test_far_future_ticks_are_shed_not_held():
    """300k commands for future ticks grew the world by 220 MB on main; now each one is shed and counted."""
    node = bare_node(("wheel_cmd",), lockstep=True)
    for k in range(node_module.JOIN_WINDOW + 1, node_module.JOIN_WINDOW + 501):
        node._queue.put(("planner", "wheel_cmd", encode(_wheel(k)), time.monotonic()))
        node._take(0.0)
    assert node.shed["wheel_cmd"] == 500 and not node._held and not node._arrived
    node._queue.put(("planner", "wheel_cmd", encode(_wheel(3)), time.monotonic()))
    node._take(0.0)
    assert node.received["wheel_cmd"] == 1 and len(node._held) == 1


def test_the_held_heap_and_the_raw_queue_are_bounded(monkeypatch):
    monkeypatch.setattr(node_module, "MAX_HELD", 5)
    node = bare_node(("wheel_cmd",), lockstep=True)
    for k in range(8):
        node._queue.put(("planner", "wheel_cmd", encode(_wheel(k)), time.monotonic()))
        node._take(0.0)
    assert len(node._held) == 5 and node.shed["wheel_cmd"] == 3

    class Sample:
        class payload:
            @staticmethod
            def to_bytes():
                return b"x"

    callback = node._enqueue(type("Input", (), {"topic": "wheel_cmd", "publisher": "planner"})())
    for _ in range(node_module.MAX_QUEUED + 7):
        callback(Sample)
    assert node._queue.qsize() == node_module.MAX_QUEUED and node.shed["wheel_cmd"] == 3 + 7


def test_a_message_for_a_tick_already_stepped_is_counted_stale_and_not_delivered():
    node = bare_node(("wheel_cmd",), lockstep=True)
    for k in (0, 1):
        node._queue.put(("planner", "wheel_cmd", encode(_wheel(k)), time.monotonic()))
        assert [m.tick for m in node.wait_tick(k, timeout=1.0)["wheel_cmd"]] == [k]
    for k in (0, 1, 2):  # a restarted planner's answer for tick 0, a duplicate of 1, then the real 2
        node._queue.put(("planner", "wheel_cmd", encode(_wheel(k)), time.monotonic()))
    assert [m.tick for m in node.wait_tick(2, timeout=1.0)["wheel_cmd"]] == [2]
    assert node.stale["wheel_cmd"] == 2 and node.received["wheel_cmd"] == 3


def test_a_rejoined_node_answers_the_held_tick_without_inputs_then_joins_the_next(monkeypatch):
    """The restart of a lockstep service: it answers the world's tick 7 with its step's reply to nothing, joins 8
    without its feedback input (the answer to 7 may have gone out before it listened), and 9 with everything."""
    node = _publishing_node(topics=("camera", "estimate"))
    node._lag["estimate"] = 1
    monkeypatch.setattr(node, "_world_tick", lambda: 7)
    seen = []

    def step(tick, now, inbox):
        seen.append((tick, now, inbox))
        return {"wheel_cmd": _wheel(tick)}

    assert node._rejoin(step) == 8
    assert seen == [(7, 7 * 0.05, {})] and node.rejoined_at == 7
    assert [msgpack.unpackb(p)["tick"] for p in node._pubs["wheel_cmd"].sent] == [7]
    assert node._required(8) == {"camera"} and node._required(9) == {"camera", "estimate"}


def test_after_publish_runs_once_the_steps_outputs_are_out():
    """The planner starts its solve worker there, so the worker cannot hold the GIL while a put comes back."""
    node = _publishing_node()
    seen = []

    class Step:
        def __call__(self, tick, now, inbox):
            return {"wheel_cmd": _wheel(tick)}

        def after_publish(self):
            seen.append(len(node._pubs["wheel_cmd"].sent))

    for k in range(3):
        node._step(Step(), k, k * 0.05, {})
    assert seen == [1, 2, 3]  # each call came after that tick's message had been put
