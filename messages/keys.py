"""Key expressions: the one place that spells them.

Data:       capture/<run_id>/<service>/<topic>      (service = the publisher)
Liveliness: capture/<run_id>/alive/<service>
Counters:   capture/<run_id>/stats/<service>        (a queryable answering NodeStats)

Runs sharing one zenoh network never see each other because every key starts with the run id.
"""

from __future__ import annotations

import re

from .types import (
    ArmCmd,
    CameraFrame,
    CaptureStatus,
    Clock,
    Detection,
    Estimate,
    Event,
    Message,
    PanTiltCmd,
    Plan,
    RobotState,
    Truth,
    WheelCmd,
)

PREFIX = "capture"

#: topic -> message type: the wire contract of each topic. Who publishes it is the graph's to say
#: (deploy/graph.toml); the topic names are fixed by the design contract.
TOPICS: dict[str, type[Message]] = {
    "clock": Clock,
    "robot_state": RobotState,
    "camera": CameraFrame,
    "truth": Truth,
    "event": Event,
    "detection": Detection,
    "pan_tilt_cmd": PanTiltCmd,
    "estimate": Estimate,
    "wheel_cmd": WheelCmd,
    "plan": Plan,
    "arm_cmd": ArmCmd,
    "capture_status": CaptureStatus,
}

_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")


def check_name(kind: str, name: str) -> str:
    """Run ids and service names become key chunks: no '/', '*', '$', '#', '?' or '@'."""
    if not _NAME.match(name):
        raise ValueError(f"{kind} {name!r} must be letters, digits, '_' or '-'")
    return name


def topic_key(run_id: str, service: str, topic: str) -> str:
    return f"{PREFIX}/{check_name('run id', run_id)}/{service}/{topic}"


def run_keys(run_id: str) -> str:
    """Every data key of a run (for recorders and `capture echo`)."""
    return f"{PREFIX}/{check_name('run id', run_id)}/**"


def alive_key(run_id: str, service: str) -> str:
    return f"{PREFIX}/{check_name('run id', run_id)}/alive/{service}"


def alive_pattern(run_id: str) -> str:
    return f"{PREFIX}/{check_name('run id', run_id)}/alive/*"


def stats_key(run_id: str, service: str) -> str:
    return f"{PREFIX}/{check_name('run id', run_id)}/stats/{service}"


def parse_key(key: str) -> tuple[str, str, str]:
    """Split a data key into (run_id, service, topic); ValueError when it is not one."""
    parts = str(key).split("/")
    if len(parts) != 4 or parts[0] != PREFIX:
        raise ValueError(f"{key!r} is not a key of the form {PREFIX}/<run_id>/<service>/<topic>")
    return parts[1], parts[2], parts[3]


def message_type(topic: str) -> type[Message]:
    try:
        return TOPICS[topic]
    except KeyError:
        raise ValueError(f"unknown topic {topic!r}; known: {', '.join(TOPICS)}") from None
