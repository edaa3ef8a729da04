"""The planned robot path from the planner's step to the capture service's, through the wire (issue 14)."""

import math

import numpy as np
import pytest

from messages import decode, encode
from messages.types import Estimate, RobotState
from services.capture.node import CaptureStep, planned_path
from services.common.config import load_scenario, with_overrides
from services.planner.node import PlannerStep
from services.runtime.graph import load_graph
from services.runtime.node import RunContext
from services.runtime.session import ZenohSettings

from .wire_samples import valid

TICK = 0.05


def _ctx(service: str, **settings) -> RunContext:
    scenario = with_overrides(load_scenario(), **{"planner.name": "moving"}, **settings)
    return RunContext(run_id="t", service=service, scenario=scenario, zenoh=ZenohSettings(), graph=load_graph())


def _inputs(k: int) -> dict:
    """The robot at rest at the origin facing +x, an object 1.2 m ahead-left crossing at 0.1 m/s."""
    t = k * TICK
    at_rest = {"x": 0.0, "y": 0.0, "heading": 0.0, "v": 0.0, "omega": 0.0, "wheel_left": 0.0, "wheel_right": 0.0}
    rs = RobotState(**(valid("robot_state") | {"tick": k, "stamp": t} | at_rest))
    obj = [1.2, 0.4 - 0.1 * t, -math.pi / 2, 0.1, 0.0]
    path_t = [t + 0.1 * i for i in range(40)]
    est = Estimate(tick=k, stamp=t, source="estimator", status="tracking", state=obj, cov=np.eye(5).ravel().tolist(),
                   path_t=path_t, path_x=[1.2] * 40, path_y=[obj[1] - 0.1 * (s - t) for s in path_t])  # fmt: skip
    return {"robot_state": [rs], "estimate": [est]}


@pytest.mark.parametrize("solve", ["in_tick", "off_tick"])
def test_the_moving_planners_path_reaches_the_capture_service_and_is_used_there(solve):
    planner = PlannerStep(_ctx("planner", **{"planner.lockstep_solve": solve}))
    capture = CaptureStep(_ctx("capture"))
    plan = None
    try:
        for k in range(8):  # a cold start takes a few calls, each solved after its tick (the node's order)
            plan = planner(k, k * TICK, _inputs(k))["plan"]
            if plan.path_t:
                break
            planner.after_publish()
    finally:
        planner.close()
    assert plan.path_t, "the moving planner published no path"
    wire = decode("planner", "plan", encode(plan))  # the path survives the wire (validated on decode)
    assert wire.path_t[0] == pytest.approx(k * TICK) and 20 <= len(wire.path_t) <= 64
    assert wire.path_t[-1] - wire.path_t[0] == pytest.approx(2.5)
    path = planned_path(wire)
    assert path.fresh_at((k + 1) * TICK)  # a tick old, as the lagged edge delivers it
    assert (path.x[0], path.y[0]) == (0.0, 0.0) and path.v[-1] > 0.05  # from the robot, driving off
    seen = []
    capture.controller.step = lambda *a, **kw: seen.append(kw["robot_path"]) or _ready(capture)
    capture(k + 1, (k + 1) * TICK, _inputs(k + 1) | {"plan": [wire]})
    assert seen and seen[0] is not None and np.array_equal(seen[0].t, path.t)
    assert planned_path(decode("planner", "plan", encode(planner.fallback(0, 0.0)["plan"]))) is None


def _ready(capture):
    ctl = capture.controller
    return type(ctl)._command(ctl)


def test_lockstep_solves_off_the_tick_unless_the_scenario_says_in_tick_and_realtime_always_off_it():
    steps = {
        "in_tick": PlannerStep(_ctx("planner", **{"planner.lockstep_solve": "in_tick"})),
        "off_tick": PlannerStep(_ctx("planner")),
        "realtime": PlannerStep(_ctx("planner", **{"clock.mode": "realtime"})),
    }
    try:
        assert steps["in_tick"].worker is None
        assert steps["off_tick"].worker.lockstep and not steps["realtime"].worker.lockstep
    finally:
        for step in steps.values():
            step.close()
