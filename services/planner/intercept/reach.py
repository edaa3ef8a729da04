"""The time bound of the intercept planner: how soon the robot can stand in the capture pose of time T.

For each candidate capture time T on the predicted path and each side of the path, the capture pose is the
right-angle heading psi and the axle midpoint ``grasp_offset`` behind the capture point c(T). The robot gets
there along [brake] - turn - straight - turn - approach straight (APPROACH long, along psi), the turns being arcs
of radius RADII (the smallest a turn on the spot), each timed with the wheel limits (profile.py). The earliest
T whose time fits, with a margin for what the model leaves out (curvature changes take time at bounded wheel
acceleration), is the intercept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry, RobotLimits
from services.common.planar import advance_arc, unit
from services.planner.stages.approach import BRAKE_SHARE
from services.planner.stages.capture_pose import axle_for_grasp, capture_point
from services.planner.stages.clearance import MIN_CLEARANCE
from services.planner.types import RobotSnapshot

from .dubins import csc
from .profile import arc_caps, chain_time, curvature_jump_caps, distance_at, segment_time

RADII = np.array([1e-3, 0.15, 0.3, 0.6])  # m; 1 mm is a turn on the spot
APPROACH = 0.20  # m of straight run along psi at the end, so the grasp point meets the path head-on
MARGIN_S, MARGIN_SHARE = 0.2, 0.05  # time margin: fixed + share of the path time
TRANSITION = 0.4  # s a curvature change may take at a junction (it caps the speed there)
SIDES = np.array([-1.0, 1.0])  # psi = object heading + side * 90 deg
TURNS = np.array([1.0, -1.0])  # left, right


@dataclass(frozen=True)
class Chain:
    """One candidate path, scalars: the segments' curvature, length, caps and the junction speeds."""

    t_capture: float
    side: float
    key: tuple
    start: tuple[float, float, float]  # where the chain proper begins (after braking a turn the other way)
    delay: float  # s before it begins (braking that turn, or a reverse motion)
    curvature: np.ndarray  # (5,) 1/m, 0 for straights
    length: np.ndarray  # (5,) m
    cap: np.ndarray
    accel: np.ndarray
    u: np.ndarray  # (6,) junction speeds
    time: float  # driving time of the chain (without margin)
    capture_xy: np.ndarray
    psi: float
    remaining_turn: np.ndarray  # (5,) rad still to turn on each segment


@dataclass(frozen=True, eq=False)
class Candidates:
    """All chains for a set of capture times, axes (T, side, s1, r1, s2, r2), flattened after T."""

    t: np.ndarray  # (n,)
    time: np.ndarray  # (n, C) driving time + margin, inf where impossible
    shape: tuple  # the unflattened (n, side, s1, r1, s2, r2)
    fields: dict  # per-chain arrays, broadcastable to shape (+ a trailing segment axis for some)

    def feasible(self, now: float) -> np.ndarray:
        return self.time <= (self.t - now)[:, None]

    def field(self, name: str, i: int, j: int):
        """One field of chain j at capture time i."""
        arr = np.asarray(self.fields[name])
        index = (i, *np.unravel_index(j, self.shape[1:]))
        # a broadcast axis (length 1) is read at 0: the same value for every chain along it
        return arr[tuple(0 if arr.shape[d] == 1 else index[d] for d in range(len(self.shape)))]


def evaluate(times: np.ndarray, path: ObjectPath, robot: RobotSnapshot, limits: RobotLimits, grasp_offset: float):
    """Driving time to the capture pose of every capture time in ``times`` along every chain."""
    # the planners brake at BRAKE_SHARE of a_max (approach.py); timing every ramp so keeps the model and the
    # driving consistent, and the robot's full-rate speed-ups then only put it ahead of the plan
    v_max, a_max, b = limits.v_max, BRAKE_SHARE * limits.a_max, limits.half_track
    xy, heading = path.at(times)
    n = len(times)
    c = capture_point(xy, heading, path.speed).reshape(n, 1, 1, 1, 1, 1, 2)
    psi = heading.reshape(n, 1, 1, 1, 1, 1) + _SIDE * np.pi / 2
    pre = axle_for_grasp(c, psi, grasp_offset) - APPROACH * unit(psi)
    cap1, acc1 = arc_caps(_R1, v_max, a_max, b)
    cap2, acc2 = arc_caps(_R2, v_max, a_max, b)
    v0 = max(robot.v, 0.0)
    xs, ys, ths, t_unturn = _unturned_start(robot, _S1, v0, a_max / b)
    # straight run to slow down to what the first arc can be entered at (its cap, and the curvature jump)
    entry1 = np.minimum(cap1, a_max * TRANSITION * _R1 / b)
    brake = np.maximum(v0**2 - entry1**2, 0.0) / (2 * a_max)
    x0, y0 = xs + brake * np.cos(ths), ys + brake * np.sin(ths)
    p = csc(x0, y0, ths, pre[..., 0], pre[..., 1], psi, _S1, _R1, _S2, _R2)
    shape = p.a1.shape
    length = _segments(shape, brake, _R1 * p.a1, p.l, _R2 * p.a3, APPROACH)
    cap = _segments(shape, max(v0, 1e-9), cap1, v_max, cap2, v_max)
    cap = np.where(length > 1e-9, cap, v_max)  # an empty segment must not slow its neighbours down
    accel = _segments(shape, a_max, acc1, a_max, acc2, a_max)
    inner = curvature_jump_caps(_CURVATURE, length, a_max * TRANSITION, b)
    drive, u = chain_time(length, cap, accel, v0, inner)
    can_stop = u[..., 0] >= v0 - 1e-6
    reverse_stop = max(-robot.v, 0.0) / a_max
    total = drive + reverse_stop + t_unturn
    time = np.where(p.valid & can_stop, total * (1 + MARGIN_SHARE) + MARGIN_S, np.inf)
    fields = {"side": _SIDE, "s1": _S1, "r1": _R1, "s2": _S2, "r2": _R2, "a1": p.a1, "a3": p.a3, "x0": xs,
              "y0": ys, "th0": ths, "t0": t_unturn + reverse_stop, "length": length, "cap": cap, "accel": accel,
              "u": u, "drive": total, "psi": psi, "cx": c[..., 0], "cy": c[..., 1]}  # fmt: skip
    return Candidates(t=np.asarray(times, dtype=float), time=time.reshape(n, -1), shape=shape, fields=fields)


# the chain parameters on their own axes (T, side, s1, r1, s2, r2)
_SIDE = SIDES.reshape(1, -1, 1, 1, 1, 1)
_S1 = TURNS.reshape(1, 1, -1, 1, 1, 1)
_R1 = RADII.reshape(1, 1, 1, -1, 1, 1)
_S2 = TURNS.reshape(1, 1, 1, 1, -1, 1)
_R2 = RADII.reshape(1, 1, 1, 1, 1, -1)
_CURVATURE = np.stack(np.broadcast_arrays(0.0, _S1 / _R1, 0.0, _S2 / _R2, 0.0), axis=-1)


def _unturned_start(robot: RobotSnapshot, s1, v0: float, turn_accel: float):
    """Start of chains whose first turn goes against the current one: first the current turn is braked.

    Braking omega0 at a_max / b takes |omega0| / (a_max / b) and turns on by omega0 |omega0| / (2 a_max / b);
    chains turning the same way start from the pose as it is (the turn already under way is a head start).
    Returns the start x, y, heading and the time spent, shaped like s1.
    """
    w0 = robot.omega
    t_stop = abs(w0) / turn_accel
    overshoot = w0 * abs(w0) / (2 * turn_accel)
    against = np.asarray(s1) * w0 < 0
    mid = robot.heading + 0.5 * overshoot
    xs = robot.x + np.where(against, v0 * t_stop * np.cos(mid), 0.0)
    ys = robot.y + np.where(against, v0 * t_stop * np.sin(mid), 0.0)
    return xs, ys, robot.heading + np.where(against, overshoot, 0.0), np.where(against, t_stop, 0.0)


def _segments(shape, *values) -> np.ndarray:
    """Per-segment values on a last axis, each broadcast to the full candidate shape."""
    out = np.empty((*shape, len(values)))
    for k, v in enumerate(values):
        out[..., k] = v
    return out


def chain_at(cands: Candidates, i: int, j: int) -> Chain:
    """The candidate (capture time i, chain j) as a Chain."""

    def f(name):
        return cands.field(name, i, j)

    s1, r1, s2, r2 = (float(f(k)) for k in ("s1", "r1", "s2", "r2"))
    return Chain(
        t_capture=float(cands.t[i]),
        side=float(f("side")),
        key=(float(f("side")), s1, r1, s2, r2),
        start=(float(f("x0")), float(f("y0")), float(f("th0"))),
        delay=float(f("t0")),
        curvature=np.array([0.0, s1 / r1, 0.0, s2 / r2, 0.0]),
        length=np.array(f("length"), dtype=float),
        cap=np.array(f("cap"), dtype=float),
        accel=np.array(f("accel"), dtype=float),
        u=np.array(f("u"), dtype=float),
        time=float(f("drive")),
        capture_xy=np.array([f("cx"), f("cy")], dtype=float),
        psi=float(f("psi")),
        remaining_turn=np.array([0.0, f("a1"), 0.0, f("a3"), 0.0]),
    )


def chain_poses(chain: Chain, times: np.ndarray) -> np.ndarray:
    """Poses (k, 3) along the chain at times after its start; parked at its end afterwards."""
    seg_t = segment_time(chain.length, chain.u[:-1], chain.u[1:], chain.cap, chain.accel)
    starts = chain.delay + np.concatenate([[0.0], np.cumsum(seg_t)])
    x, y, h = chain.start
    out = np.tile([x, y, h], (len(times), 1))  # before the chain begins: roughly where it begins
    for k in range(len(chain.length)):
        sel = (times >= starts[k]) & ((times < starts[k + 1]) | (k == len(chain.length) - 1))
        d = distance_at(times[sel] - starts[k], chain.length[k], chain.u[k], chain.u[k + 1], chain.cap[k],
                        chain.accel[k])  # fmt: skip
        out[sel] = np.column_stack(advance_arc(x, y, h, 1.0, chain.curvature[k], d))
        x, y, h = (float(a) for a in advance_arc(x, y, h, 1.0, chain.curvature[k], chain.length[k]))
    return out


WINDOW = np.array([-0.5, -0.25, 0.0, 0.25, 0.5])  # s: the base keeps clear of the object's path this long around


def clear_of_object(chain: Chain, path: ObjectPath, now: float, geometry: RobotGeometry, step: float = 0.2) -> bool:
    """Does the base keep MIN_CLEARANCE from the object along the chain and while it waits in the pose?"""
    until = max(chain.t_capture - now, chain.time) + 0.5
    times = np.arange(0.0, until + step, step)
    poses = chain_poses(chain, times)
    obj, _ = path.at(now + times[:, None] + WINDOW[None, :])
    gap = geometry.base_gap(poses[:, 0:1], poses[:, 1:2], poses[:, 2:3], obj)
    return bool(np.min(gap) >= MIN_CLEARANCE)
