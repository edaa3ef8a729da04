"""No payload crashes a decoder: property-based fuzzing of every topic's message type (issue 17).

Random bytes, random MessagePack maps, valid messages with one field swapped for a wrong-shaped or extreme value:
``decode`` either returns a message whose every float is finite and within its bound, or raises MessageError,
nothing else. Valid messages round-trip. The defects of issue 17 each have a test here.
"""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from messages import TOPICS, MessageError, decode, encode
from messages.types import MAX_REAL, Estimate, WheelCmd

FUZZ = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: a valid message per topic (the publisher is the key's service, as the graph has it)
PUBLISHER = {"clock": "world", "robot_state": "world", "camera": "world", "truth": "world", "event": "world",
             "detection": "perception", "pan_tilt_cmd": "perception", "estimate": "estimator",
             "wheel_cmd": "planner", "plan": "planner", "arm_cmd": "capture", "capture_status": "capture"}  # fmt: skip


def _valid(topic: str) -> dict:
    env = {"tick": 4, "stamp": 0.2, "source": PUBLISHER[topic]}
    body = {
        "clock": {"tick_s": 0.05, "mode": "lockstep", "time_limit_s": 90.0},
        "robot_state": {"x": 0.1, "y": 0.2, "heading": 1.0, "v": 0.1, "omega": 0.0, "wheel_left": 0.1,
                        "wheel_right": 0.1, "pan": 0.0, "tilt": -0.3, "arm": [0.0, 0.1, 0.2], "gripper": 0.08},
        "camera": {"mode": "render", "width": 4, "height": 2, "encoding": "rgb8", "image": bytes(24), "fx": 50.0,
                   "fy": 50.0, "cx": 2.0, "cy": 1.0, "pan": 0.0, "tilt": -0.2, "cam_pos": [0.0, 0.0, 0.4],
                   "cam_rot": [1.0, 0, 0, 0, 1, 0, 0, 0, 1], "robot_pose": [0.0, 0.0, 0.0]},
        "truth": {"object_x": 1.0, "object_y": 2.0, "object_heading": 0.5, "object_speed": 0.1,
                  "object_turn_rate": 0.0, "robot_x": 0.0, "robot_y": 0.0, "robot_heading": 0.0, "robot_v": 0.0,
                  "robot_omega": 0.0, "wheel_left": 0.0, "wheel_right": 0.0, "captured": False},
        "event": {"kind": "capture", "reason": "caught", "captured": True, "x": 1.0, "y": 2.0},
        "detection": {"found": True, "detector": "blocks", "score": 0.9, "u": 10.0, "v": 20.0, "x": 1.0, "y": 2.0,
                      "cov": [1e-4, 0.0, 0.0, 1e-4]},
        "pan_tilt_cmd": {"pan": 0.1, "tilt": -0.2},
        "estimate": {"status": "tracking", "state": [1.0, 2.0, 0.5, 0.1, 0.0], "cov": [0.01] * 25, "nis": 1.0,
                     "path_t": [0.2, 0.3], "path_x": [1.0, 1.01], "path_y": [2.0, 2.0]},
        "wheel_cmd": {"left": 0.1, "right": 0.12, "exposure_stamp": 0.15},
        "plan": {"mode": "curve", "planner": "intercept", "v": 0.1, "omega": 0.2, "speed": 0.1, "curvature": 2.0},
        "arm_cmd": {"joints": [0.0, 0.1, 0.2], "gripper": 0.08},
        "capture_status": {"phase": "reach", "attempts": 1},
    }[topic]  # fmt: skip
    return env | body


EXTREMES = [math.inf, -math.inf, math.nan, 1e308, -1e308, 1e7, 2**63 - 1, -(2**63), 2**64 - 1, "", "x" * 5000,
            None, True, [], [1.0] * 20_000, {}, {"a": 1}, b"\x00" * 3, [[1.0]], [math.nan, 1.0]]  # fmt: skip
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**63), 2**64 - 1), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20), st.binary(max_size=20), st.sampled_from(EXTREMES),
)  # fmt: skip
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner,
                      max_size=4), max_leaves=12)  # fmt: skip


def _decodes_or_rejects(topic: str, payload: bytes) -> None:
    try:
        msg = decode(PUBLISHER[topic], topic, payload)
    except MessageError:
        return
    assert isinstance(msg, TOPICS[topic])
    for name in msg.__struct_fields__:
        value = getattr(msg, name)
        for x in value if isinstance(value, list) else [value]:
            if isinstance(x, float):
                assert math.isfinite(x) and abs(x) <= 1e12, (name, x)
    assert abs(msg.stamp) <= MAX_REAL


@pytest.mark.parametrize("topic", sorted(TOPICS))
def test_valid_messages_round_trip(topic):
    msg = decode(PUBLISHER[topic], topic, msgpack.packb(_valid(topic)))
    assert decode(PUBLISHER[topic], topic, encode(msg)) == msg


@pytest.mark.parametrize("topic", sorted(TOPICS))
@FUZZ
@given(data=st.binary(max_size=64))
def test_random_bytes_never_raise_but_message_error(topic, data):
    _decodes_or_rejects(topic, data)


@pytest.mark.parametrize("topic", sorted(TOPICS))
@FUZZ
@given(data=st.data())
def test_one_field_wrong_shaped_or_extreme(topic, data):
    good = _valid(topic)
    field = data.draw(st.sampled_from([*good, "unknown_field"]))
    bad = good | {field: data.draw(values)}
    _decodes_or_rejects(topic, msgpack.packb(bad, use_bin_type=True))


@pytest.mark.parametrize("topic", sorted(TOPICS))
@FUZZ
@given(data=st.dictionaries(st.text(max_size=12), values, max_size=8))
def test_random_maps(topic, data):
    _decodes_or_rejects(topic, msgpack.packb(data, use_bin_type=True))


@pytest.mark.parametrize("topic", sorted(TOPICS))
def test_every_field_at_every_extreme(topic):
    good = _valid(topic)
    for field in good:
        for extreme in EXTREMES:
            _decodes_or_rejects(topic, msgpack.packb(good | {field: extreme}, use_bin_type=True))


# ---------------------------------------------------------------- the defects of issue 17 ---------------------


def test_a_wheel_command_stamped_1e308_is_rejected_naming_the_stamp():
    with pytest.raises(MessageError) as info:
        decode("planner", "wheel_cmd", msgpack.packb(_valid("wheel_cmd") | {"stamp": 1e308}))
    assert info.value.field == "$.stamp" and "out of range" in info.value.reason


def test_an_estimate_stamped_1e308_is_rejected():
    with pytest.raises(MessageError, match=r"\$\.stamp"):
        decode("estimator", "estimate", msgpack.packb(_valid("estimate") | {"stamp": 1e308}))


def test_a_tracking_estimate_with_a_two_element_state_is_rejected():
    with pytest.raises(MessageError) as info:
        decode("estimator", "estimate", msgpack.packb(_valid("estimate") | {"state": [1.0, 2.0]}))
    assert info.value.field == "$.state" and "tracking" in info.value.reason


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"status": "none"}, "$.state"),  # no track, but a state
        ({"status": "tracking", "cov": [0.1] * 4}, "$.cov"),
        ({"path_x": [1.0]}, "$.path_x"),  # paths of unequal length
        ({"tick": 10**12}, "$.tick"),
    ],
)
def test_estimate_shapes_per_status(change, field):
    with pytest.raises(MessageError) as info:
        decode("estimator", "estimate", msgpack.packb(_valid("estimate") | change))
    assert info.value.field == field
    lost = _valid("estimate") | {"status": "lost"}
    assert decode("estimator", "estimate", msgpack.packb(lost)).status == "lost"  # its last state may stay
    assert decode("estimator", "estimate", msgpack.packb(lost | {"state": [], "cov": []})).state == []


def test_a_rendered_frame_must_hold_width_height_3_bytes_or_none():
    frame = _valid("camera")
    with pytest.raises(MessageError, match=r"25 bytes.*24") as info:
        decode("world", "camera", msgpack.packb(frame | {"image": bytes(25)}))
    assert info.value.field == "$.image"
    assert decode("world", "camera", msgpack.packb(frame | {"image": b""})).image == b""  # recorded without images


def test_a_detection_gives_its_position_whole():
    with pytest.raises(MessageError, match="together") as info:
        decode("perception", "detection", msgpack.packb(_valid("detection") | {"y": None}))
    assert info.value.field == "$.y"
    with pytest.raises(MessageError, match="without a position"):
        decode("perception", "detection", msgpack.packb(_valid("detection") | {"x": None, "y": None}))


def test_a_message_must_come_from_the_service_its_key_names():
    with pytest.raises(MessageError) as info:
        decode("world", "event", msgpack.packb(_valid("event") | {"source": "planner"}))
    assert info.value.field == "$.source" and info.value.source == "planner"


def test_construction_is_checked_too():
    with pytest.raises(ValueError, match=r"\$\.stamp"):
        WheelCmd(tick=0, stamp=1e308, source="planner", left=0.0, right=0.0)
    with pytest.raises(ValueError, match=r"\$\.state"):
        Estimate(tick=0, stamp=0.0, source="estimator", status="tracking", state=[1.0, 2.0], cov=[])
