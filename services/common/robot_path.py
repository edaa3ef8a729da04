"""The robot's planned path as numbers: what the planner publishes (``Plan.path_*``) and the capture service
predicts the robot by (docs/planner.md, "The planned path").

Samples ``(t_i, x_i, y_i, h_i)`` in the world frame at absolute sim times, each with the twist ``(v_i, omega_i)``
the robot moves on from it. Between samples the pose is linear in ``t`` (x, y and the unwrapped heading: at 0.1 s
and 0.2 m/s the chord of a 0.3 rad/s arc is within 0.1 mm of it); past the last sample the robot goes on at that
sample's constant twist (the exact arc, ``planar.advance_arc``), so a path shorter than a horizon still covers it.

The path is used by its *shape*, not its place: :meth:`RobotPath.carry` applies the planned displacement from
``t_from`` to ``t`` (in the frame of the planned pose at ``t_from``) to a measured pose::

    P(t) = M  o  (P_plan(t_from)^-1  o  P_plan(t))

A published path is a tick old and the robot is off it by its tracking error (limiter, guard, physics); the
measured pose is where the robot is, the plan says how it will accelerate and turn from there. Carrying is
composable (a to b, then b to c, is a to c), so a pose carried to a command's effect time and carried on from
there is the same prediction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .planar import advance_arc, base_to_world, world_to_base

PATH_DT = 0.1  # s between published samples
PATH_AHEAD = 2.5  # s the planner's path covers (the capture service's 2 s horizon, a tick-old path, a margin)
PATH_MAX_AGE = 0.25  # s: a path whose first sample is older than this is stale (five ticks at the default clock)
_EPS = 1e-9


@dataclass(frozen=True)
class RobotPath:
    """Planned robot samples (module doc); arrays of one length >= 1, ``t`` strictly increasing."""

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    heading: NDArray[np.float64]
    v: NDArray[np.float64]
    omega: NDArray[np.float64]

    @classmethod
    def of(cls, t, x, y, heading, v, omega) -> RobotPath | None:
        """From sequences (a message's lists); None when empty. Raises ValueError on unequal lengths or a
        non-increasing time."""
        arrays = [np.asarray(a, dtype=float).ravel() for a in (t, x, y, heading, v, omega)]
        if len({a.size for a in arrays}) > 1:
            raise ValueError(f"robot path arrays of unequal lengths {[a.size for a in arrays]}")
        if arrays[0].size == 0:
            return None
        if np.any(np.diff(arrays[0]) <= 0.0):
            raise ValueError("robot path times must increase strictly")
        arrays[3] = np.unwrap(arrays[3])
        return cls(*arrays)

    def fresh_at(self, t: float, max_age: float = PATH_MAX_AGE) -> bool:
        """Whether the path covers ``t`` and is recent there: it begins at or before ``t``, at most ``max_age``
        before (later than that the forecast and the plan have moved on)."""
        return self.t[0] - _EPS <= t <= self.t[0] + max_age

    def poses(self, times: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """Planned (x, y, heading) at absolute ``times`` (>= ``t[0]``; earlier ones are held at the first sample)."""
        times = np.asarray(times, dtype=float)
        x, y, h = (np.interp(times, self.t, a) for a in (self.x, self.y, self.heading))
        past = times > self.t[-1]
        if np.any(past):
            ex, ey, eh = advance_arc(self.x[-1], self.y[-1], self.heading[-1], self.v[-1], self.omega[-1],
                                     times[past] - self.t[-1])  # fmt: skip
            x, y, h = np.array(x, copy=True), np.array(y, copy=True), np.array(h, copy=True)
            x[past], y[past], h[past] = ex, ey, eh
        return x, y, h

    def carry(self, pose: tuple[float, float, float], t_from: float, times: ArrayLike):
        """The measured ``pose`` at ``t_from`` carried along the planned displacement to ``times`` (module doc)."""
        fx, fy, fh = self.poses(t_from)
        px, py, ph = self.poses(times)
        rel = world_to_base(np.stack([px, py], axis=-1), fx, fy, fh)  # planned displacement in the t_from frame
        out = base_to_world(rel, pose[0], pose[1], pose[2])
        return out[..., 0], out[..., 1], pose[2] + (ph - fh)


def predict_robot(
    pose: tuple[float, float, float],
    stamp: float,
    v: float,
    omega: float,
    times: ArrayLike,
    path: RobotPath | None = None,
    max_age: float = PATH_MAX_AGE,
):
    """The robot's (x, y, heading) at absolute ``times`` from its measured ``pose`` at ``stamp``: along the
    planned path where one is given and fresh at ``stamp``, else at the measured constant twist (v, omega)."""
    times = np.asarray(times, dtype=float)
    if path is not None and path.fresh_at(stamp, max_age):
        return path.carry(pose, stamp, times)
    return advance_arc(pose[0], pose[1], pose[2], v, omega, times - stamp)
