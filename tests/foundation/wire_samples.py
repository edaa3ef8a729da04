"""A valid message of every topic, as the plain MessagePack map its publisher would send (for fuzzing)."""

from __future__ import annotations

from services.runtime.graph import load_graph

#: topic -> the service that publishes it (the graph's)
PUBLISHER = load_graph().publishers


def valid(topic: str) -> dict:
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
