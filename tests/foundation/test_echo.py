"""`capture echo` prints one decoded line per message, images summarised, bad payloads named."""

import json

from deploy.echo import format_message
from messages import encode
from messages.types import CameraFrame, WheelCmd


def test_format_decodes_and_summarises_images():
    cmd = WheelCmd(tick=4, stamp=0.2, source="planner", left=0.1, right=0.12)
    line = format_message("capture/r1/planner/wheel_cmd", encode(cmd))
    key, body = line.split(" ", 1)
    assert key == "capture/r1/planner/wheel_cmd" and json.loads(body)["right"] == 0.12
    frame = CameraFrame(tick=0, stamp=0.0, source="world", mode="render", width=2, height=1, encoding="rgb8",
                        image=bytes(6), fx=1.0, fy=1.0, cx=0.5, cy=0.0, pan=0.0, tilt=0.0, cam_pos=[0.0, 0.0, 0.4],
                        cam_rot=[1.0, 0, 0, 0, 1, 0, 0, 0, 1], robot_pose=[0.0, 0.0, 0.0])  # fmt: skip
    assert '"image":"<6 bytes>"' in format_message("capture/r1/world/camera", encode(frame))


def test_format_names_bad_payloads():
    assert "undecodable" in format_message("capture/r1/planner/wheel_cmd", b"\xc1")
    assert "undecodable" in format_message("capture/r1/alive/world", b"")
