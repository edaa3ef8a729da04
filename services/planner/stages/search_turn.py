"""Search (mode "search"): with no object to chase, the base turns on the spot to help the camera find it.

The camera sweeps its pan joint at the joints' full 2 rad/s, first to the left (perception.active_camera). A
robot that stands still meanwhile sees an object on its right only on the sweep's way back: 3 to 5 s into the
run for an object 70 to 150 deg to the right. Turned at the wheels' full rate the same way
(omega = v_max / b = 1.33 rad/s for the paper's robot), the base adds its rate to the pan's until the pan
reaches its stop (1.5 s), and the camera, held there while the base turns on, covers the rest of the circle at
the base's rate: it has looked everywhere about 1.6 s into the run.

The turn goes towards where the object was last known, usually also the side the camera sweeps first (it sweeps
towards where it last saw the object drift). With nothing known, that is the left, as the camera's first sweep.
Each planner's own law then turns the robot to the object once it is found; a robot that was already turning that
way has gained the time.

The fingers reach ``reach_max`` ahead of the axle and would sweep the floor round it, so the robot does not
turn with the object last known within ``reach_max + SPIN_MARGIN`` (0.73 m); it then brakes to a stop as it
always did, and the clearance guard, given the last forecast coasted (``PlannerFrame``, LOST_GUARD), backs it out
of the way of an object that would walk into the standing base. An object never seen cannot be kept clear of
so: one that starts out of the camera's view and within that circle would be swept. The bench's objects start
0.5 to 2.5 m away (hard generator), the paper's farther; and the camera, tilted to see the floor from 0.3 m on,
sees a near object ahead in its first frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from services.common.geometry import RobotGeometry, RobotLimits
from services.planner.stages.command import command
from services.planner.types import PlanCommand, RobotSnapshot, TargetForecast

SPIN_MARGIN = 0.2  # m kept between the swept fingers and the object's last known position


class SearchTurn:
    """Which way the base turns while nothing is tracked (module doc): remembers where the object was."""

    def __init__(self, limits: RobotLimits, geometry: RobotGeometry):
        self.limits = limits
        self.spin_clear = geometry.reach_max + SPIN_MARGIN
        self.last: TargetForecast | None = None  # the last tracked target's forecast

    def saw(self, target: TargetForecast) -> None:
        """Remember a tracked target's forecast (where it was, where it was going)."""
        self.last = target

    def direction(self, robot: RobotSnapshot) -> float:
        """+1 (left), -1 (right) or 0 (stand still: the object was last known too close to turn)."""
        if self.last is None:
            return 1.0
        dx, dy = self.last.x - robot.x, self.last.y - robot.y
        if math.hypot(dx, dy) < self.spin_clear:
            return 0.0
        bearing = math.atan2(dy, dx) - robot.heading
        return 1.0 if math.sin(bearing) >= 0.0 else -1.0

    def command(self, robot: RobotSnapshot, dt: float, guard: Callable | None = None) -> PlanCommand:
        """Brake the linear speed and turn on the spot at the full rate the wheels allow; ``guard`` (v, omega) ->
        (v, omega), when given, may replace that wish with a safer one (PlannerFrame)."""
        v, omega = 0.0, self.direction(robot) * self.limits.turn_rate_max
        if guard is not None:
            v, omega = guard(v, omega)
        return command("search", v, omega, robot, self.limits, dt)
