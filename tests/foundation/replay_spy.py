"""A step that says what it was given, for tests/foundation/test_replay_in_process.py: as ``planner`` it answers
tick k's robot state with a wheel command whose ``left`` is that state's tick and whose ``right`` is the tick of
the capture status it joined (-1: none); as ``capture`` its status counts in ``attempts`` the tick of the plan it
joined. Every inbox is kept in ``SEEN`` (service -> [(tick, {topic: input tick})])."""

from __future__ import annotations

from messages import ArmCmd, CaptureStatus, Plan, WheelCmd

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
        head = {"tick": tick, "stamp": now, "source": self.service}
        if self.service == "planner":
            if got.get("robot_state") == 6:
                raise RuntimeError("a step that raises on tick 6")
            plan = Plan(**head, mode="search", planner="spy", v=0.0, omega=0.0, speed=0.0, curvature=0.0)
            wheels = WheelCmd(**head, left=float(got["robot_state"]), right=float(got.get("capture_status", -1)))
            return {"wheel_cmd": wheels, "plan": plan}
        return {
            "arm_cmd": ArmCmd(**head, joints=[0.0, 0.0, 0.0], gripper=0.05),
            "capture_status": CaptureStatus(**head, phase="idle", attempts=got["plan"]),
        }


STEP = SpyStep
