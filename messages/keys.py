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

#: (publisher, topic) -> message type. Topic names are fixed by DESIGN.md.
TOPICS: dict[tuple[str, str], type[Message]] = {
    ("world", "clock"): Clock,
    ("world", "robot_state"): RobotState,
    ("world", "camera"): CameraFrame,
    ("world", "truth"): Truth,
    ("world", "event"): Event,
    ("perception", "detection"): Detection,
    ("perception", "pan_tilt_cmd"): PanTiltCmd,
    ("estimator", "estimate"): Estimate,
    ("planner", "wheel_cmd"): WheelCmd,
    ("planner", "plan"): Plan,
    ("capture", "arm_cmd"): ArmCmd,
    ("capture", "capture_status"): CaptureStatus,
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


def message_type(service: str, topic: str) -> type[Message]:
    try:
        return TOPICS[(service, topic)]
    except KeyError:
        known = ", ".join(f"{s}/{t}" for s, t in TOPICS)
        raise ValueError(f"unknown topic {service}/{topic}; known: {known}") from None
