"""When the intercept planner keeps the reference it follows, and when a moved forecast makes it plan anew."""

from dataclasses import replace

import numpy as np
import pytest

from deploy.evaluation.closed_loop import PAPER_LIMITS, Leg, Scenario, perfect_forecast
from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry
from services.planner import make_planner
from services.planner.intercept.meeting_search import HORIZON
from services.planner.intercept.planner import MOVED, MOVED_GROWTH
from services.planner.types import RobotSnapshot

G = RobotGeometry()
ROBOT = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)


def _shifted(forecast, dy: float):
    return replace(forecast, y=forecast.y + dy, path_xy=forecast.path_xy + np.array([0.0, dy]))


def _path(forecast) -> ObjectPath:
    return ObjectPath.from_forecast(forecast, HORIZON).after(0.0)


@pytest.mark.parametrize("distance", [1.0, 3.0])
def test_reference_kept_for_forecast_changes_within_what_the_forecast_can_know(distance):
    """A capture far ahead tolerates more movement of its pose than one about to happen."""
    # an object crossing ahead, left to right: the chain's capture lies seconds ahead, more the farther it is
    forecast = perfect_forecast(Scenario((0, 0, 0), (distance, 1.0, -np.pi / 2), (Leg(100.0, 0.05, 0.0),)), 0.0)
    planner = make_planner("intercept", PAPER_LIMITS, G)
    planner.plan(0.0, 0.05, ROBOT, forecast)
    chain = planner._ref.chain
    to_go = chain.t_capture
    tolerance = MOVED + MOVED_GROWTH * to_go
    # the object shifted along its own path: the capture point of time T moves by exactly that much
    assert planner._still_holds(0.0, ROBOT, _path(_shifted(forecast, 0.8 * tolerance)))
    assert not planner._still_holds(0.0, ROBOT, _path(_shifted(forecast, 1.2 * tolerance)))
    if distance > 2.0:
        assert tolerance > MOVED + 0.1  # seconds out, decimetres of forecast noise no longer restart the plan
