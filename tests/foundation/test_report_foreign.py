"""The report survives whatever reached the recording (issue 17): strangers' keys and payloads are counted."""

from __future__ import annotations

from types import SimpleNamespace

from deploy.launcher import RunResult
from deploy.recorder import McapSink, Recording
from deploy.report import build_report
from messages import Event, Truth, encode
from services.common.config import load_scenario
from services.runtime.graph import load_graph

RUN = "r1"


def _truth(k: int, **kw) -> Truth:
    base = dict(tick=k, stamp=k * 0.05, source="world", object_x=1.0 + 0.01 * k, object_y=1.0, object_heading=0.0,
                object_speed=0.2, object_turn_rate=0.0, robot_x=0.0, robot_y=0.0, robot_heading=0.0, robot_v=0.0,
                robot_omega=0.0, wheel_left=0.0, wheel_right=0.0, captured=False)  # fmt: skip
    return Truth(**(base | kw))


def _write(path, records, bad_keys=()) -> None:
    """Records ``[wall_s, key, payload]`` as the recorder writes them (raw only, as for a payload that does not
    decode), plus msgpack channels whose ``key`` metadata is no bus key (a foreign writer's file)."""
    with path.open("wb") as f:
        sink = McapSink(f, RUN, t0_ns=1_000_000_000)
        for wall, key, payload in records:
            sink.write(wall, key, payload, None)
        for i, key in enumerate(bad_keys):
            cid = sink._writer.register_channel(f"/bad{i}", "msgpack", 0, {"key": key})
            sink._writer.add_message(cid, log_time=2_000_000_000, data=b"ab", publish_time=0)
        sink.finish()


def test_foreign_keys_and_payloads_are_counted_and_the_report_is_built(tmp_path):
    path = tmp_path / "recording.mcap"
    capture = Event(tick=20, stamp=1.0, source="world", kind="capture", captured=True, x=1.0, y=1.0)
    forged = Event(tick=2, stamp=0.1, source="evil", kind="capture", captured=True, x=0.0, y=0.0)
    _write(path, [
        *[[0.01 * k, f"capture/{RUN}/world/truth", encode(_truth(k))] for k in range(30)],
        [0.2, f"capture/{RUN}/world/event", encode(capture)],
        [0.3, f"capture/{RUN}/evil/x", b"\xc1\x00"],  # the 2-byte message of issue 17
        [0.3, f"capture/{RUN}/evil/event", encode(forged)],  # well-formed, but evil does not publish events
        [0.3, f"capture/{RUN}/evil/truth", encode(_truth(3, source="evil", object_x=1e5))],
        [0.4, f"capture/{RUN}/estimator/estimate", b"ab"],
        [0.4, f"capture/{RUN}/world/truth", b""],
    ], bad_keys=(f"capture/{RUN}/only-three-parts", "17"))  # fmt: skip
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 40])  # the summary and footer cut off, as by a run killed mid-write
    graph = load_graph()
    rec = Recording(path, publishers=graph.publishers)
    assert len(rec["truth"]) == 30 and len(rec["event"]) == 1
    assert rec.foreign == 3 and rec.undecodable == 4
    result = RunResult(0, "captured", RUN, tmp_path, publishers=graph.publishers)
    report = build_report(load_scenario(), rec, result)
    assert report["captured"] and report["capture_time_s"] == 1.0
    assert report["messages"]["foreign"] == 3 and report["messages"]["undecodable"] == 4
    assert report["report_errors"] == {}


def test_a_metric_that_raises_costs_its_key_not_the_report(tmp_path, monkeypatch):
    from deploy.evaluation import metrics as ev

    path = tmp_path / "recording.mcap"
    _write(path, [[0.01 * k, f"capture/{RUN}/world/truth", encode(_truth(k))] for k in range(5)])

    def broken(*_args):
        raise OverflowError("math range error")

    monkeypatch.setattr(ev, "lower_bound_s", broken)
    report = build_report(load_scenario(), Recording(path), RunResult(0, "", RUN, tmp_path))
    assert report["lower_bound_s"] is None and "OverflowError" in report["report_errors"]["lower_bound_s"]
    assert report["ticks"] == 5


def test_sequence_gaps_count_what_a_publisher_sent_and_the_recording_misses():
    from deploy.recorder import sequence_gaps

    assert sequence_gaps([1, 2, 3, 4]) == 0
    assert sequence_gaps([1, 2, 4, 6]) == 2  # 3 and 5 lost
    assert sequence_gaps([1, 2, 2, 3]) == 0  # a repeat is not a loss
    assert sequence_gaps([1, 2, 3, 1, 2, 4]) == 1  # restarted after 3, then 3 of the second run lost
    assert sequence_gaps([3, 4]) == 2  # the first two never arrived
    assert sequence_gaps([0, 0, 0]) == 0 and sequence_gaps([]) == 0  # unstamped (a stranger's, an old recording)


def test_a_published_message_carries_its_count_on_the_topic():
    from messages import WheelCmd, decode
    from tests.foundation.bare_node import bare_node

    sent = []
    node = bare_node(())
    node.ctx.service, node.published = "planner", {"wheel_cmd": 0}
    node._pubs = {"wheel_cmd": SimpleNamespace(put=sent.append)}
    for k in range(3):
        node.publish("wheel_cmd", WheelCmd(tick=k, stamp=0.05 * k, source="planner", left=0.1, right=0.1))
    assert [decode("planner", "wheel_cmd", p).seq for p in sent] == [1, 2, 3]
