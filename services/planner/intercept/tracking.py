"""Following a chain (reach.py) as a fixed reference path, with feedback, until the plan changes.

Re-solving the chain from the current pose every step makes a plan near its deadline brittle: a curvature
change that the wheel accelerations cannot make at once leaves the robot a little off, and the re-solved
chain can then be of a very different shape. Tracking the chain instead corrects such small errors with
feedback; the planner re-plans every call but keeps the reference while it is in time (intercept.py).

Progress along the reference is measured in wheel distance, |ds| + b |dtheta|, so a turn on the spot has
length too and the robot's place on it is found by its heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.common.geometry import RobotLimits
from services.common.planar import advance_arc, wrap
from services.planner.stages.approach import turn_rate_to
from services.planner.types import RobotSnapshot

from .profile import segment_time
from .reach import Chain

DS = 0.01  # m of wheel distance between reference samples
WINDOW = 40  # samples ahead searched for the robot's place (0.4 m of wheel distance: 2 s at full speed)
K_LATERAL, K_HEADING = 25.0, 7.0  # 1/m^2, 1/m: path-following feedback (natural freq. 1 rad/s at 0.2 m/s)
HEADING_GUARD = np.radians(12.0)  # further off the reference heading: stop and turn back onto it first
LOST = 0.08  # m off the reference: it no longer describes the robot's motion


@dataclass(frozen=True, eq=False)
class Reference:
    chain: Chain
    xy: np.ndarray  # (M, 2) axle positions
    heading: np.ndarray
    curvature: np.ndarray
    speed: np.ndarray  # highest speed allowed there (segment cap, and still able to brake for what follows)
    t_go: np.ndarray  # driving time from the sample to the end at the profile's speeds

    @classmethod
    def from_chain(cls, chain: Chain, half_track: float) -> Reference:
        parts = [_segment_samples(chain, j, half_track) for j in range(len(chain.length))]
        parts = [p for p in parts if p is not None]
        xy, heading, curvature, speed, t_in = (np.concatenate([p[i] for p in parts]) for i in range(5))
        seg_t = segment_time(chain.length, chain.u[:-1], chain.u[1:], chain.cap, chain.accel)
        seg_of = np.concatenate([np.full(len(p[0]), p[5]) for p in parts])
        after = np.concatenate([np.cumsum(seg_t[::-1])[::-1][1:], [0.0]])  # time of the segments after each
        end = _end_pose(chain)
        return cls(
            chain=chain,
            xy=np.vstack([xy, end[:2]]),
            heading=np.concatenate([heading, [end[2]]]),
            curvature=np.concatenate([curvature, [0.0]]),
            speed=np.concatenate([speed, [0.0]]),
            t_go=np.concatenate([t_in + after[seg_of], [0.0]]),
        )

    def locate(self, robot: RobotSnapshot, k_from: int, half_track: float) -> int:
        """Index of the sample nearest the robot's pose, searched from k_from on (progress never goes back)."""
        sl = slice(k_from, min(k_from + WINDOW, len(self.heading)))
        d = self.xy[sl] - np.array([robot.x, robot.y])
        cost = np.einsum("ij,ij->i", d, d) + (half_track * wrap(robot.heading - self.heading[sl])) ** 2
        return k_from + int(np.argmin(cost))

    def errors(self, robot: RobotSnapshot, k: int) -> tuple[float, float]:
        """Lateral offset (left positive) and heading error of the robot from sample k."""
        th = self.heading[k]
        dx, dy = robot.x - self.xy[k, 0], robot.y - self.xy[k, 1]
        return float(-np.sin(th) * dx + np.cos(th) * dy), float(wrap(robot.heading - th))

    def command(self, robot: RobotSnapshot, k: int, limits: RobotLimits) -> tuple[float, float]:
        """(v, omega): the reference's speed and curvature with feedback on lateral and heading error."""
        e_y, e_th = self.errors(robot, k)
        if abs(e_th) > HEADING_GUARD:
            return 0.0, turn_rate_to(-e_th, limits)
        v = float(self.speed[k])
        return v, v * float(self.curvature[k]) - abs(v) * (K_LATERAL * e_y + K_HEADING * np.sin(e_th))


def _segment_samples(chain: Chain, j: int, b: float):
    """Samples of segment j: poses, curvature, allowed speed, time to the segment's end, segment index."""
    length, kappa = float(chain.length[j]), float(chain.curvature[j])
    if length <= 1e-9:
        return None
    n = max(1, int(np.ceil(length * (1.0 + b * abs(kappa)) / DS)))
    d = np.arange(n) * (length / n)
    x0, y0, h0 = _pose_before(chain, j)
    x, y, h = advance_arc(x0, y0, h0, 1.0, kappa, d)
    cap, a, u_in, u_out = chain.cap[j], chain.accel[j], chain.u[j], chain.u[j + 1]
    brake = np.sqrt(u_out**2 + 2 * a * (length - d))
    speed = np.minimum(cap, brake)
    reach = np.minimum(speed, np.sqrt(u_in**2 + 2 * a * d))  # the speed actually reached there
    t_in = segment_time(length - d, reach, u_out, cap, a)
    return np.column_stack([x, y]), h, np.full(n, kappa), speed, t_in, j


def _pose_before(chain: Chain, j: int) -> tuple[float, float, float]:
    x, y, h = chain.start
    for k in range(j):
        x, y, h = (float(a) for a in advance_arc(x, y, h, 1.0, chain.curvature[k], chain.length[k]))
    return x, y, h


def _end_pose(chain: Chain) -> np.ndarray:
    return np.array(_pose_before(chain, len(chain.length)))
