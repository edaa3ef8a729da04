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

from .wire_samples import PUBLISHER, valid

FUZZ = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])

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
    msg = decode(PUBLISHER[topic], topic, msgpack.packb(valid(topic)))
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
    good = valid(topic)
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
    good = valid(topic)
    for field in good:
        for extreme in EXTREMES:
            _decodes_or_rejects(topic, msgpack.packb(good | {field: extreme}, use_bin_type=True))


# ---------------------------------------------------------------- the defects of issue 17 ---------------------


def test_a_wheel_command_stamped_1e308_is_rejected_naming_the_stamp():
    with pytest.raises(MessageError) as info:
        decode("planner", "wheel_cmd", msgpack.packb(valid("wheel_cmd") | {"stamp": 1e308}))
    assert info.value.field == "$.stamp" and "out of range" in info.value.reason


def test_an_estimate_stamped_1e308_is_rejected():
    with pytest.raises(MessageError, match=r"\$\.stamp"):
        decode("estimator", "estimate", msgpack.packb(valid("estimate") | {"stamp": 1e308}))


def test_a_tracking_estimate_with_a_two_element_state_is_rejected():
    with pytest.raises(MessageError) as info:
        decode("estimator", "estimate", msgpack.packb(valid("estimate") | {"state": [1.0, 2.0]}))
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
        decode("estimator", "estimate", msgpack.packb(valid("estimate") | change))
    assert info.value.field == field
    lost = valid("estimate") | {"status": "lost"}
    assert decode("estimator", "estimate", msgpack.packb(lost)).status == "lost"  # its last state may stay
    assert decode("estimator", "estimate", msgpack.packb(lost | {"state": [], "cov": []})).state == []


def test_a_rendered_frame_must_hold_width_height_3_bytes_or_none():
    frame = valid("camera")
    with pytest.raises(MessageError, match=r"25 bytes.*24") as info:
        decode("world", "camera", msgpack.packb(frame | {"image": bytes(25)}))
    assert info.value.field == "$.image"
    assert decode("world", "camera", msgpack.packb(frame | {"image": b""})).image == b""  # recorded without images


def test_a_detection_gives_its_position_whole():
    with pytest.raises(MessageError, match="together") as info:
        decode("perception", "detection", msgpack.packb(valid("detection") | {"y": None}))
    assert info.value.field == "$.y"
    with pytest.raises(MessageError, match="without a position"):
        decode("perception", "detection", msgpack.packb(valid("detection") | {"x": None, "y": None}))


def test_a_message_must_come_from_the_service_its_key_names():
    with pytest.raises(MessageError) as info:
        decode("world", "event", msgpack.packb(valid("event") | {"source": "planner"}))
    assert info.value.field == "$.source" and info.value.source == "planner"


def test_construction_is_checked_too():
    with pytest.raises(ValueError, match=r"\$\.stamp"):
        WheelCmd(tick=0, stamp=1e308, source="planner", left=0.0, right=0.0)
    with pytest.raises(ValueError, match=r"\$\.state"):
        Estimate(tick=0, stamp=0.0, source="estimator", status="tracking", state=[1.0, 2.0], cov=[])
