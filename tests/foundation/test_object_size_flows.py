"""The scenario's object size reaches every service that uses it: perception's ground plane, the planner's
clearance, the capture service's gripper, the world's body."""

import numpy as np

from services.capture.node import CaptureStep
from services.common.camera import Intrinsics
from services.common.config import load_scenario, with_overrides
from services.common.geometry import RobotGeometry
from services.perception.node import PerceptionStep
from services.perception.pipeline import Perception
from services.planner.node import PlannerStep
from services.runtime.graph import load_graph
from services.runtime.node import RunContext
from services.runtime.session import ZenohSettings


def _ctx(service: str, size: float) -> RunContext:
    scenario = with_overrides(load_scenario(), **{"object.size_m": size})
    return RunContext(run_id="t", service=service, scenario=scenario, zenoh=ZenohSettings(), graph=load_graph())


def test_object_size_changes_the_ground_plane_and_the_clearance():
    k = Intrinsics.from_fov(160, 120, np.radians(60.0))
    planes, gaps, grips = [], [], []
    for size in (0.04, 0.06):
        step = PerceptionStep(_ctx("perception", size))
        planes.append(Perception(k, step.geometry, step.config).plane_z)
        planner_step = PlannerStep(_ctx("planner", size))
        planner_step.close()  # its solve worker: only the geometry is looked at here
        planner = planner_step.planner.planner
        gaps.append(float(planner.geometry.base_gap(0.0, 0.0, 0.0, np.array([0.5, 0.0]))))
        grips.append(CaptureStep(_ctx("capture", size)).controller.geometry.object_size)
    assert planes == [0.02, 0.03]
    # a smaller object is a smaller disc: the same centre is farther from the base
    g = RobotGeometry()
    assert np.isclose(gaps[0] - gaps[1], (0.06 - 0.04) / 2 * np.sqrt(2.0)) and np.isclose(
        gaps[1], 0.5 - g.base_length / 2 - 0.03 * np.sqrt(2)
    )
    assert grips == [0.04, 0.06]
