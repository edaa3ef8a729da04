"""A step that says what it was given, for tests/foundation/test_replay_in_process.py: as ``planner`` it answers
tick k's robot state with a wheel command whose ``left`` is that state's tick and whose ``right`` is the tick of
the capture status it joined (-1: none); as ``capture`` its status counts in ``attempts`` the tick of the plan it
joined. Every inbox is kept in ``SEEN`` (service -> [(tick, {topic: input tick})]). Below it, the graph that
wires it and the recordings it would make, for the tests."""

from __future__ import annotations

from deploy.recorder import McapSink
from messages import ArmCmd, CaptureStatus, Clock, Plan, RobotState, WheelCmd, encode, topic_key

SEEN: dict[str, list[tuple[int, dict[str, int]]]] = {}


def joined(inbox) -> dict[str, int]:
    return {topic: msgs[-1].tick for topic, msgs in inbox.items()}


class SpyStep:
    def __init__(self, ctx):
        self.service = ctx.service
        SEEN[self.service] = []
        self.closed = False

    def __call__(self, tick: int, now: float, inbox) -> dict:
        got = joined(inbox)
        SEEN[self.service].append((tick, got))
        envelope = {"tick": tick, "stamp": now, "source": self.service}
        if self.service == "planner":
            if got.get("robot_state") == 6:
                raise RuntimeError("a step that raises on tick 6")
            plan = Plan(**envelope, mode="search", planner="spy", v=0.0, omega=0.0, speed=0.0, curvature=0.0)
            wheels = WheelCmd(**envelope, left=float(got["robot_state"]), right=float(got.get("capture_status", -1)))
            return {"wheel_cmd": wheels, "plan": plan}
        return {
            "arm_cmd": ArmCmd(**envelope, joints=[0.0, 0.0, 0.0], gripper=0.05),
            "capture_status": CaptureStatus(**envelope, phase="idle", attempts=got["plan"]),
        }


STEP = SpyStep


# -- its graph and its recordings -------------------------------------------------------------------------

GRAPH = """
[services.world]
module = "sim.node"
publishes = ["clock", "robot_state"]
subscribes = ["planner/wheel_cmd"]

[services.planner]
module = "tests.foundation.replay_spy"
publishes = ["wheel_cmd", "plan"]
subscribes = ["world/robot_state", "capture/capture_status"]
lagged = ["capture/capture_status"]

[services.capture]
module = "tests.foundation.replay_spy"
publishes = ["arm_cmd", "capture_status"]
subscribes = ["planner/plan"]
"""
TICKS = 10
DT = 0.05


def head(service: str, k: int) -> dict:
    return {"tick": k, "stamp": k * DT, "source": service}


def state(k: int) -> RobotState:
    return RobotState(**head("world", k), x=0.0, y=0.0, heading=0.0, v=0.0, omega=0.0, wheel_left=0.0,
                      wheel_right=0.0, pan=0.0, tilt=0.0, arm=[0.0, 0.0, 0.0], gripper=0.05)  # fmt: skip


def recorded_outputs(k: int, tampered: int | None) -> list:
    """What the spy gives at tick k (tick 6 raises: the node holds tick 5's outputs, re-stamped)."""
    shown = 5 if k == 6 else k
    wheels = WheelCmd(**head("planner", k), left=float(shown), right=float(shown - 1))
    # its wall clock and sequence number differ from the replay's, and are not compared
    plan = Plan(**head("planner", k), mode="search", planner="spy", v=0.0, omega=0.0, speed=0.0, curvature=0.0,
                compute_ms=3.0 + k, seq=k + 1)  # fmt: skip
    status = CaptureStatus(**head("capture", k), phase="idle", attempts=99 if k == tampered else k)
    arm = ArmCmd(**head("capture", k), joints=[0.0, 0.0, 0.0], gripper=0.05)
    return [wheels, plan, status, arm]


TOPIC = {Clock: "clock", RobotState: "robot_state", WheelCmd: "wheel_cmd", Plan: "plan",
         CaptureStatus: "capture_status", ArmCmd: "arm_cmd"}  # fmt: skip


def write_recording(path, ticks: list[list]) -> None:
    with path.open("wb") as f:
        sink = McapSink(f, "r1", 0)
        for k, msgs in enumerate(ticks):
            for msg in msgs:
                sink.write(k * DT, topic_key("r1", msg.source, TOPIC[type(msg)]), encode(msg), msg)
        sink.finish()


def write_run(
    folder, tampered: int | None = None, scenario=None, report: dict | None = None, ticks: int = TICKS
) -> None:
    """A run folder of the spy graph: its scenario.json (the paper's by default), a recording of ``ticks`` ticks
    (capture's status at tick ``tampered`` altered), and ``report`` as report.json when given."""
    import json

    from deploy.recorder import RECORDING
    from services.common.config import dump_scenario, load_scenario

    folder.mkdir(parents=True, exist_ok=True)
    dump_scenario(scenario or load_scenario(), folder / "scenario.json")
    clock = {"tick_s": DT, "mode": "lockstep", "time_limit_s": 9.0}
    messages = [[Clock(**head("world", k), **clock), state(k), *recorded_outputs(k, tampered)] for k in range(ticks)]
    write_recording(folder / RECORDING, messages)
    if report is not None:
        (folder / "report.json").write_text(json.dumps(report))
