"""Where and when the gripper should wait for the object: the object's path relative to the moving robot.

The robot's pose at ``now + tau`` is ``P(tau)``: along the planner's planned path where the controller is given a
fresh one (services/common/robot_path.py: the measured pose carried along the plan's displacement; past the
path's end at its last twist), else at its current speed ``v`` and turn rate ``omega`` (the constant-twist arc).
While the plan accelerates or turns the constant twist is wrong by ``a tau^2 / 2`` (0.3 m over the 2 s horizon
at 0.15 m/s^2), which puts the grasp point late. The object's world position ``o(tau)`` comes from the forecast.
The arm is fixed in the base frame, so what matters is the object in the base frame of the *predicted* pose::

    r(tau) = R(-h(tau)) (o(tau) - p(tau)),      u(tau) = dr / dtau

``u`` is the object's velocity relative to the gripper (it includes the robot's own turning). The object enters
the fingers moving along ``phi + pi``, so the fingers must point against ``u``: ``phi = atan2(-u)``. For a
stationary robot this is the brief's ``phi = object heading + pi`` expressed in the base frame; for a moving robot
it is what actually slides the object between the fingers.

A sample ``r(tau)`` is a feasible grasp point when the arm reaches it with a direction within ``max_phi_error``
of ``atan2(-u)`` (the arm taking up what it can of the heading error), the object there is clear of the base, and
the arm can get there first: ``tau >= max_i |q_i - q_now_i| / joint_speed + settle``, and its way there keeps the
palm and fingers off the object (:mod:`.sweep`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from services.common.forecast import ObjectPath, TargetForecast
from services.common.planar import base_to_world, unit, world_to_base, wrap
from services.common.robot_path import RobotPath, predict_robot

from .arm_kinematics import ArmKinematics
from .sweep import move_clear


@dataclass(frozen=True)
class RelativePath:
    """The object seen from the robot's predicted base frame, sampled at ``tau`` seconds after ``now``."""

    now: float
    tau: NDArray[np.float64]  # (K,)
    xy: NDArray[np.float64]  # (K, 2) base-frame position r(tau)
    vel: NDArray[np.float64]  # (K, 2) base-frame relative velocity u(tau)
    robot: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]  # predicted x, y, heading


@dataclass(frozen=True)
class GraspPlan:
    """A grasp point on the relative path, the finger direction and joints that realise it, and its time."""

    point: NDArray[np.float64]  # base frame
    phi: float
    joints: NDArray[np.float64]
    arrival_t: float  # absolute sim s at which the object reaches ``point``
    world_xy: NDArray[np.float64]  # ``point`` in the world at ``arrival_t`` (for logs and plots)


@dataclass(frozen=True)
class SelectParams:
    max_phi_error: float  # rad: largest misalignment of the fingers against the relative motion
    margin: float  # m: wrist kept this far inside the arm's outer reach
    object_min_x: float  # m: smallest base-frame x of the object centre (clear of the base's front)
    settle: float  # s: the arm must be in place this long before the object arrives
    phi_cost: float  # s/rad: how much later a grasp may be to be this much better aligned
    min_rel_speed: float  # m/s: below this the object does not enter the fingers by itself
    anchor_tol: float  # m: keep the previous grasp point if the path still passes this close to it ...
    switch_gain: float  # s: ... unless another grasp point is better by this much cost


def relative_path(
    now: float,
    pose: tuple[float, float, float],
    v: float,
    omega: float,
    target: TargetForecast,
    horizon: float,
    dtau: float,
    path: RobotPath | None = None,
) -> RelativePath:
    """Sample ``r(tau)`` and ``u(tau)`` over ``[0, horizon]`` every ``dtau``; the robot along ``path`` when it is
    fresh at ``now`` (:func:`services.common.robot_path.predict_robot`), else at constant twist."""
    tau = np.arange(0.0, horizon + 0.5 * dtau, dtau)
    rx, ry, rh = predict_robot(pose, now, v, omega, now + tau, path)
    obj, _ = ObjectPath.from_forecast(target, now + horizon).at(now + tau)
    xy = world_to_base(obj, rx, ry, rh)
    return RelativePath(now, tau, xy, np.gradient(xy, dtau, axis=0), (rx, ry, rh))


def select_grasp(
    rel: RelativePath,
    kin: ArmKinematics,
    q_now: NDArray[np.float64],
    p: SelectParams,
    anchor: NDArray[np.float64] | None = None,
) -> GraspPlan | None:
    """The grasp plan for this path, or None when the object will not pass within reach in time.

    The choice is the feasible sample of least cost ``tau + phi_cost |phi - atan2(-u)|`` (early, and aligned
    where alignment costs little time). With an anchor (the plan being executed) the feasible sample nearest
    to it is kept instead when within ``anchor_tol`` and not ``switch_gain`` worse: estimate noise then slides
    the gripper a little rather than making it jump, yet a much better grasp coming into the horizon is taken.
    """
    idx = _plausible(rel, kin, p)
    if len(idx) == 0:
        return None
    phi_want = np.arctan2(-rel.vel[idx, 1], -rel.vel[idx, 0])
    phi, q, ok = kin.closest_reachable_phi_batch(rel.xy[idx], phi_want, p.max_phi_error, q_now, p.margin)
    t_move = np.max(np.abs(q - q_now), axis=-1) / kin.g.arm_joint_speed
    ok &= rel.tau[idx] >= t_move + p.settle
    if ok.any():  # the gripper must not sweep into the object on its way there (sweep.py)
        ok[ok] = move_clear(kin, q_now, q[ok], kin.g.gripper_open, rel.tau, rel.xy)
    if not ok.any():
        return None
    idx, phi, q = idx[ok], phi[ok], q[ok]
    cost = rel.tau[idx] + p.phi_cost * np.abs(wrap(phi - phi_want[ok]))
    j = int(np.argmin(cost))
    if anchor is not None:
        dist = np.hypot(*(rel.xy[idx] - anchor).T)
        near = int(np.argmin(dist))
        if dist[near] <= p.anchor_tol and cost[near] <= cost[j] + p.switch_gain:
            j = near
    k = idx[j]
    rx, ry, rh = (a[k] for a in rel.robot)
    return GraspPlan(
        point=rel.xy[k],
        phi=float(phi[j]),
        joints=q[j],
        arrival_t=rel.now + float(rel.tau[k]),
        world_xy=base_to_world(rel.xy[k], rx, ry, rh),
    )


def steady_direction(
    plan: GraspPlan,
    held: GraspPlan,
    now: float,
    tick: float,
    kin: ArmKinematics,
    q_now: NDArray[np.float64],
    p: SelectParams,
    point: NDArray[np.float64] | None = None,
) -> GraspPlan | None:
    """The chosen plan with its finger direction moved from the held plan's towards it only as fast as the time
    to the arrival requires (the wrist-chatter rule).

    Where the object moves slowly relative to the gripper (the robot driving beside it), the direction of its
    relative velocity ``u`` is poorly known: an error e of ``u`` turns it by about ``e / |u|`` (0.02 m/s at
    0.05 m/s: 0.4 rad), so re-chosen every tick the wanted direction jumps and the wrist followed it at full
    speed (a 1.1 rad reversal within two ticks), its reaction pushing the base over its speed limit. Holding the
    direction while it is within tolerance left the fingers 9-19 deg off the motion at the grasp. What counts is
    the direction at the arrival, so each tick the direction moves the share

        alpha = tick / max(t_a - now - settle - t_move, 2 tick)

    of the way from the held to the chosen one: t_a is the arrival, t_move the time the arm needs at full speed
    to reach the chosen pose, so the denominator is the slack the arm has. A steady choice is reached at a
    constant wrist rate as the slack runs out; a noisy one is averaged over the slack (a first-order filter
    whose time constant is the time left), so a flip lasting a tick moves the wrist by tick / slack of it. Near
    the arrival, where the object is close and its relative motion best known, the filter follows closely, but
    never more than halfway in a tick (noise then passes at half its size, a steady change is taken within a
    few ticks). Not clipped to ``max_phi_error`` of each tick's wish: noise beyond the tolerance would come
    through (+-25 deg against 20 deg flipped the wrist by 10 deg every tick). The grasp point is the chosen one,
    or ``point`` when given (the controller holds it while the object is at the finger tips); where the arm
    cannot reach it with the filtered direction, the chosen plan is taken as it is, or, for a held point, None.
    """
    t_move = float(np.max(np.abs(plan.joints - q_now))) / kin.g.arm_joint_speed
    slack = plan.arrival_t - now - p.settle - t_move
    alpha = min(1.0, tick / max(slack, 2.0 * tick))
    phi = float(wrap(held.phi + alpha * wrap(plan.phi - held.phi)))
    q = kin.ik(plan.point if point is None else point, phi, prefer=q_now, margin=p.margin)
    if q is None:
        return plan if point is None else None
    if point is None:
        return replace(plan, phi=phi, joints=q)
    return replace(plan, point=point, phi=phi, joints=q, world_xy=held.world_xy)


def _plausible(rel: RelativePath, kin: ArmKinematics, p: SelectParams) -> NDArray[np.intp]:
    """Indices of the samples worth an IK: moving, clear of the base, within the arm's outer circle, not now."""
    g = kin.g
    speed = np.hypot(rel.vel[:, 0], rel.vel[:, 1])
    dist = np.hypot(*(rel.xy - kin.mount).T)
    return np.flatnonzero(
        (speed >= p.min_rel_speed)
        & (rel.xy[:, 0] >= p.object_min_x)
        & (dist <= g.l1 + g.l2 + g.l3)
        & (rel.tau >= p.settle)
    )


def graspable(xy: NDArray[np.float64], vel: NDArray[np.float64], kin: ArmKinematics, p: SelectParams) -> NDArray:
    """Which base-frame object positions ``xy (N, 2)`` moving at relative velocities ``vel (N, 2)`` the open
    gripper could be waiting at right now: moving, clear of the base, and reachable with the fingers within
    ``max_phi_error`` of pointing against the motion (:func:`select_grasp`'s test without the timing)."""
    speed = np.hypot(vel[:, 0], vel[:, 1])
    ok = (speed >= p.min_rel_speed) & (xy[:, 0] >= p.object_min_x)
    phi_want = np.arctan2(-vel[:, 1], -vel[:, 0])
    _, _, reach = kin.closest_reachable_phi_batch(xy, phi_want, p.max_phi_error, None, p.margin)
    return ok & reach


def in_gripper_frame(
    point: NDArray[np.float64], vel: NDArray[np.float64], grasp: NDArray[np.float64], phi: float
) -> tuple[float, float, float]:
    """The object relative to a gripper at ``grasp`` with fingers along ``phi``: ``(along, lateral, closing)``.

    ``along = (r - g) . e_phi`` (> 0: still outside, towards the finger tips), ``lateral = |(r - g) x e_phi|``,
    ``closing = -u . e_phi`` (> 0: moving in between the fingers).
    """
    e = unit(phi)
    d = point - grasp
    return float(d @ e), abs(float(d[0] * e[1] - d[1] * e[0])), float(-(vel @ e))
