"""Codec round trips, rejections with the field named, and interop with the plain msgpack package."""

import math

import msgpack
import msgspec
import pytest

from messages import TOPICS, MessageError, decode, encode, parse_key, topic_key
from messages.types import CameraFrame, Detection, Estimate, WheelCmd
from services.common.arm_body import ArmReading

from .wire_samples import valid


def _detection(**kw):
    base = dict(
        tick=3,
        stamp=0.15,
        source="perception",
        found=True,
        detector="blob",
        score=0.9,
        u=80.5,
        v=60.25,
        x=0.2,
        y=1.5,
        cov=[1e-4, 0.0, 0.0, 2e-4],
    )
    return Detection(**(base | kw))


def test_round_trip_every_topic_type():
    det = _detection()
    assert decode("perception", "detection", encode(det)) == det
    frame = CameraFrame(
        tick=0,
        stamp=0.0,
        source="world",
        mode="render",
        width=2,
        height=1,
        encoding="rgb8",
        image=bytes(range(6)),
        fx=100.0,
        fy=100.0,
        cx=0.5,
        cy=0.0,
        pan=0.1,
        tilt=-0.3,
        cam_pos=[0.0, 0.0, 0.45],
        cam_rot=[1.0, 0, 0, 0, 1, 0, 0, 0, 1],
        robot_pose=[0, 0, 2.0],
    )
    assert decode("world", "camera", encode(frame)) == frame
    assert ArmReading.of(frame) is None  # a frame without the arm's readings (an older world's)
    with_arm = msgspec.structs.replace(frame, arm=[0.1, -0.2, 0.3], gripper=0.08)
    assert decode("world", "camera", encode(with_arm)) == with_arm
    assert ArmReading.of(with_arm) == ArmReading((0.1, -0.2, 0.3), 0.08)
    assert len(TOPICS) == 12


def test_a_detection_without_the_calibration_fields_still_decodes():
    """Flags and correlation came later: an older sender's payload decodes with their defaults."""
    plain = msgpack.unpackb(encode(_detection()), raw=False)
    for key in ("flags", "corr_time_s", "corr_share"):
        plain.pop(key)
    det = decode("perception", "detection", msgpack.packb(plain))
    assert det.flags == [] and det.corr_time_s == 0.0 and det.corr_share == 0.0
    flagged = _detection(flags=["edge"], corr_time_s=1.2, corr_share=0.7)
    assert decode("perception", "detection", encode(flagged)) == flagged


def test_a_detection_carries_the_robot_pose_optionally_and_checked():
    """The observer's pose came later: without it a payload decodes to None; with it, three finite numbers."""
    plain = msgpack.unpackb(encode(_detection()), raw=False)
    plain.pop("robot_pose")
    assert decode("perception", "detection", msgpack.packb(plain)).robot_pose is None
    posed = _detection(robot_pose=[0.5, -1.0, 3.0])
    assert decode("perception", "detection", encode(posed)).robot_pose == [0.5, -1.0, 3.0]
    for bad, fragment in (([0.5, 1.0], "length"), ([0.0, math.nan, 0.0], "not a finite")):
        with pytest.raises(MessageError) as info:
            decode("perception", "detection", msgpack.packb(plain | {"robot_pose": bad}))
        assert info.value.field.startswith("$.robot_pose") and fragment in info.value.reason


def test_plain_msgpack_reads_and_writes_the_wire():
    wire = encode(_detection())
    plain = msgpack.unpackb(wire, raw=False)
    assert plain["tick"] == 3 and plain["source"] == "perception" and plain["schema"] == 1
    assert plain["cov"] == [1e-4, 0.0, 0.0, 2e-4] and plain["u"] == 80.5
    # a non-Python client writing a map with the same field names is understood
    foreign = msgpack.packb({"tick": 7, "stamp": 0.35, "source": "planner", "left": 0.1, "right": 0.12})
    cmd = decode("planner", "wheel_cmd", foreign)
    assert isinstance(cmd, WheelCmd) and cmd.right == 0.12 and cmd.exposure_stamp is None


@pytest.mark.parametrize(
    ("payload", "field", "fragment"),
    [
        ({"tick": "x"}, "$.tick", "Expected `int`"),
        ({"tick": -1}, "$.tick", ">= 0"),
        ({"x": math.nan}, "$.x", "not a finite"),
        ({"cov": [1.0, math.inf, 0.0, 1.0]}, "$.cov[1]", "not a finite"),
        ({"cov": [1.0, 0.0, 1.0]}, "$.cov", "length"),
        ({"schema": 9}, "$.schema", "schema 9"),
    ],
)
def test_rejections_name_topic_and_field(payload, field, fragment):
    good = msgpack.unpackb(encode(_detection()), raw=False)
    with pytest.raises(MessageError) as info:
        decode("perception", "detection", msgpack.packb(good | payload))
    err = info.value
    assert err.topic == "perception/detection" and err.field == field and err.source == "perception"
    assert fragment in err.reason
    assert "perception/detection" in str(err) and field in str(err)


def test_garbage_and_missing_fields():
    with pytest.raises(MessageError, match="malformed"):
        decode("perception", "detection", b"\xc1\x00")
    with pytest.raises(MessageError, match="missing required field `found`"):
        decode(
            "perception",
            "detection",
            msgpack.packb({"tick": 1, "stamp": 0.0, "source": "p", "detector": "b"}),
        )
    with pytest.raises(MessageError, match="Expected `object`"):
        decode("estimator", "estimate", msgpack.packb([1, 2, 3]))


def test_constructing_with_nan_is_refused_at_the_sender_too():
    with pytest.raises(ValueError, match=r"\$\.state\[2\]"):
        Estimate(
            tick=0,
            stamp=0.0,
            source="estimator",
            status="tracking",
            state=[0, 0, math.nan, 0, 0],
            cov=[0.0] * 25,
        )


def test_keys_are_namespaced_by_run():
    key = topic_key("run42", "estimator", "estimate")
    assert key == "capture/run42/estimator/estimate"
    assert parse_key(key) == ("run42", "estimator", "estimate")
    with pytest.raises(ValueError):
        topic_key("bad/run", "world", "clock")
    with pytest.raises(ValueError):
        parse_key("capture/run42/alive")
    with pytest.raises(ValueError, match="unknown topic"):
        decode("world", "nope", b"")


PATH = {"path_t": [0.2, 0.3], "path_x": [0.1, 0.11], "path_y": [0.2, 0.2], "path_heading": [1.0, 1.02],
        "path_v": [0.1, 0.1], "path_omega": [0.2, 0.2]}  # fmt: skip


def _plan(**kw) -> bytes:
    return msgpack.packb(valid("plan") | PATH | kw)


def test_a_plan_carries_its_robot_path_and_an_old_plan_without_one_still_decodes():
    plan = decode("planner", "plan", _plan())
    assert plan.path_t == [0.2, 0.3] and plan.path_omega == [0.2, 0.2]
    assert decode("planner", "plan", msgpack.packb(valid("plan"))).path_t == []  # a payload from before the path


@pytest.mark.parametrize(
    ("change", "field", "fragment"),
    [
        ({"path_v": [0.1]}, "$.path_x", "one length"),
        ({"path_t": [0.3, 0.3]}, "$.path_t[1]", "increase strictly"),
        ({"path_x": [0.1, math.inf]}, "$.path_x[1]", "not a finite"),
        ({name: [0.1 * i for i in range(65)] for name in ("path_t", "path_x", "path_y", "path_heading", "path_v",
                                                          "path_omega")}, "$.path_t", "length"),
    ],
)  # fmt: skip
def test_a_bad_plan_path_is_rejected_naming_the_field(change, field, fragment):
    with pytest.raises(MessageError) as info:
        decode("planner", "plan", _plan(**change))
    assert info.value.field == field and fragment in info.value.reason


def _long_path(n: int = 500, **at) -> bytes:
    """An estimate whose forecast path has ``n`` samples, with the elements of ``at`` ({index: value}) in path_x."""
    xs = [1.0 + 0.001 * i for i in range(n)]
    for i, x in at.items():
        xs[int(i)] = x
    path = {"path_t": [0.05 * i for i in range(n)], "path_x": xs, "path_y": [2.0] * n, "path_std": [0.01] * n}
    return msgpack.packb(valid("estimate") | path)


@pytest.mark.parametrize(
    ("at", "fragment"),
    [({"317": math.nan}, "not a finite"), ({"0": -math.inf}, "not a finite"), ({"499": 2e6}, "out of range")],
)
def test_one_bad_element_of_a_long_list_is_named(at, fragment):
    """Lists are checked as a whole first (min, max, fsum); a bad element anywhere is still found and named."""
    assert len(decode("estimator", "estimate", _long_path()).path_x) == 500
    with pytest.raises(MessageError) as info:
        decode("estimator", "estimate", _long_path(**at))
    assert info.value.field == f"$.path_x[{next(iter(at))}]" and fragment in info.value.reason


def test_a_negative_path_std_is_refused():
    body = valid("estimate") | {"path_std": [0.01, -0.01]}
    with pytest.raises(MessageError) as info:
        decode("estimator", "estimate", msgpack.packb(body))
    assert info.value.field == "$.path_std" and ">= 0" in info.value.reason
