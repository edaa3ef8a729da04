"""The frame every planner shares, written once: search while nothing is chased, the forecast as a path, the
planner's own law, the clearance guard behind it."""

from __future__ import annotations

import numpy as np

from services.common.forecast import CHASED_STATUSES, ObjectPath, TargetForecast
from services.common.geometry import RobotGeometry, RobotLimits
from services.planner.types import PlanCommand, RobotSnapshot

from .clearance import GUARD_HORIZON, guard
from .search_turn import SearchTurn

LOST_GUARD = 4.0  # s after the last tracked estimate that its forecast, coasted, still guards the base (below)


class PlannerFrame:
    """Base of every planner: subclasses set ``horizon`` (s of forecast they look at) and implement ``chase``."""

    horizon: float = 20.0

    def __init__(self, limits: RobotLimits, geometry: RobotGeometry):
        self.limits, self.geometry = limits, geometry
        self._search = SearchTurn(limits, geometry)

    def plan(self, now: float, dt: float, robot: RobotSnapshot, target: TargetForecast | None) -> PlanCommand:
        if target is None or target.status not in CHASED_STATUSES:
            self.target_lost()
            return self._guarded_search(now, dt, robot)
        self._search.saw(target)
        return self.chase(now, dt, robot, ObjectPath.from_forecast(target, now + self.horizon).after(now))

    def guard(self, v: float, omega: float, robot: RobotSnapshot, path: ObjectPath, now: float,
              stop_after: float = np.inf, horizon: float = GUARD_HORIZON) -> tuple[float, float]:  # fmt: skip
        """The wish, or a safer one if it would carry the base into the object (clearance.guard)."""
        return guard(v, omega, robot, self.limits, self.geometry, lambda t: path.at(now + t)[0], stop_after,
                     horizon)  # fmt: skip

    def _guarded_search(self, now: float, dt: float, robot: RobotSnapshot) -> PlanCommand:
        """The search turn, through the clearance guard with the last tracked forecast coasted for LOST_GUARD s.
        A near object is lost where the camera cannot see it (under the camera's view, behind the arm), and the
        search stands still there rather than sweep it with the fingers: the object then walked into the
        standing base (rendered hard seeds 703 and 726, -1.4 cm). The guard backs the robot out of its way."""
        last = self._search.last
        if last is None or now - last.stamp > LOST_GUARD:
            return self._search.command(robot, dt)
        path = ObjectPath.from_forecast(last, now + GUARD_HORIZON + 1.0)
        return self._search.command(robot, dt, lambda v, omega: self.guard(v, omega, robot, path, now))

    def target_lost(self) -> None:
        """Forget what was kept between calls: there is nothing to chase."""

    def chase(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath) -> PlanCommand:
        raise NotImplementedError
