"""The manipulator-capture algorithm: numbers in, an arm command and a phase out (no bus, no clock reads).

Phases (exact strings, as in ``messages.CaptureStatus``)::

    idle ──path will pass within reach──▶ reach ──object entering the fingers──▶ grasp ──settled──▶ holding
     ▲                                     │                                      │                  │
     └── target lost / nothing in reach ◀──┴──── no feasible grasp any more ──▶ missed ◀── object away ┘
                                                                                  │ gripper reopened
                                                                                  └──▶ reach (retry) or idle

* idle: arm in the ready pose ``q = 0`` (straight ahead: the centre of every joint range, so any reach pose is
  at most one joint limit away, and the pose ``RobotGeometry.grasp_offset`` and the planner assume), gripper open;
  the arm stays where it is while its way back would sweep the gripper into the object (:mod:`.sweep`).
* reach: the open gripper waits across the object's predicted relative path (:mod:`.grasp`), re-planned
  every step; ``attempts`` counts the entries into reach. The fingers' direction turns only as fast as the
  time to the arrival requires (``grasp.steady_direction``), and with the object at the finger tips the grasp
  point stays (``_at_the_tips``).
* grasp: closing. Closing to the object's width takes ``T_c = (gripper_open - object_size) / gripper_speed``, so
  the close starts when the object is between the finger tips and will reach the grasp point within
  ``T_c + tick / 2`` (the half tick makes the decision, taken only at steps, as often early as late).
* holding: the estimate puts the object at the grasp point and no longer moving relative to the gripper.
* missed: the object is estimated away from the gripper, or its path stopped passing within reach (no grasp plan
  for ``miss_dwell``; the plan under way is kept meanwhile): open, and once open retry (reach) or wait (idle).
* the beam: the gripper's beam-break sensor across the open fingers overrides the estimate. Broken while open
  (idle, reach, missed), the gripper closes at once; broken while closing or holding, nothing is missed. The
  camera looks at the object over the arm, which hides its near half when it is in the gripper: the estimate
  then puts it several centimetres too far (6.5 cm in the rendered paper scenario), and a controller that
  trusted only the estimate would hold an open gripper around the object and never close.

TENTATIVE: the arm moves for confirmed tracks (tracking, coasting), and for a tentative one within
``tentative_near`` of ``reach_max`` and ahead of the base's front (``object_min_x``). A track is confirmed 0.4 s
after its first detection (the estimator's initiation); an object found that near, coming at the robot, is then 5-10
cm from the finger tips with no time left to move the gripper sideways without sweeping a finger into it (bench seed
3024: 4 cm off the gripper's axis, against 2.5 cm of finger clearance, head-on at 0.2 m/s relative). A tentative
track's forecast is a position with no velocity, so the relative path is the robot's own motion towards it: enough
to put the open gripper on the object's line. Once the track is confirmed the grasp is chosen afresh, neither held
near the tentative one nor turned towards the new direction gradually: the tentative grasp aims where the object is,
and an object crossing obliquely towards the robot ran into the fingers while the new grasp was held near it (fresh
seed 2128). A closing or closed gripper does not judge a hold by it (a track begun again while the gripper hides
half the object puts it centimetres off): there a tentative track is unusable, as before. Nor does a tentative
object beside or behind the base count: with no velocity, a base that spins in its search would sweep it round
through the workspace in the relative path, and the arm would reach for where it will never be (held-out seed 1511:
the object found behind at 0.37 m, the arm out for it, and the base touching it later).

The controller keeps a model of its actuators (joints and gripper moving towards their commands at their rated
speeds) to know where the gripper is; measured joints and opening, when given, replace the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from services.common.capture_set import CaptureSet, GraspTolerances
from services.common.forecast import CONFIRMED_STATUSES, TargetForecast
from services.common.geometry import RobotGeometry
from services.common.planar import world_to_base
from services.common.robot_path import RobotPath

from .arm_kinematics import READY, ArmKinematics
from .grasp import (
    GraspPlan,
    RelativePath,
    SelectParams,
    in_gripper_frame,
    relative_path,
    select_grasp,
    steady_direction,
)
from .sweep import move_clear

PHASES = ("idle", "reach", "grasp", "holding", "missed")


_SET = GraspTolerances()  # the graspable set's tolerances have their home in services/common/capture_set.py


@dataclass(frozen=True)
class CaptureParams:
    horizon: float = 2.0  # s of relative path searched for a grasp point ("soon")
    dtau: float = 0.02  # s between path samples (3.2 mm at the object's 0.16 m/s)
    max_phi_error: float = _SET.max_phi_error  # the 2.5 cm finger clearance allows ~26 deg of drift
    reach_margin: float = _SET.reach_margin  # m
    arm_clearance: float = _SET.arm_clearance  # m: arm points kept ahead of the base's front face
    object_clearance: float = _SET.object_clearance  # m: object kept this far ahead of the base's front face
    settle: float = 0.1  # s
    phi_cost: float = 2.0  # s/rad: 20 deg of misalignment weigh like 0.7 s of waiting
    min_rel_speed: float = _SET.min_rel_speed  # m/s
    anchor_tol: float = 0.03  # m
    switch_gain: float = 0.1  # s
    lateral_slack: float = 0.01  # m added to the finger clearance for the entry test (estimate noise)
    squeeze: float = 0.01  # m commanded below the object's width so both fingers press on it
    hold_tol: float = 0.03  # m: object this close to the grasp point ...
    hold_speed: float = 0.03  # m/s: ... and this slow relative to it counts as held
    miss_dist: float = 0.06  # m: object estimated farther than this from the grasp point ...
    miss_dwell: float = 0.1  # s: ... for this long is a miss
    lost_grace: float = 0.5  # s a closed gripper ignores an unusable estimate (the gripper may hide the object)
    default_tick: float = 0.05  # s, used until two steps have shown the real period
    statuses: tuple[str, ...] = CONFIRMED_STATUSES  # "tentative" is too young to move an arm for ...
    # m: ... unless within this of reach_max (module doc, TENTATIVE): the 0.14 m an object covers at the 0.36 m/s
    # relative of a moving meeting in the estimator's 0.4 s of initiation; below -reach_max never (off)
    tentative_near: float = 0.15


@dataclass(frozen=True)
class ArmCommand:
    joints: tuple[float, float, float]  # rad
    gripper: float  # m, target opening between the fingers
    phase: str
    attempts: int
    grasp_xy: tuple[float, float] | None = None  # world point where the object is expected in the gripper
    arrival_t: float | None = None  # sim s at which it is expected there


class CaptureController:
    """One robot's capture logic. Call :meth:`step` once per control tick with non-decreasing ``now``."""

    def __init__(self, geometry: RobotGeometry, params: CaptureParams | None = None):
        self.geometry = geometry
        self.params = p = params or CaptureParams()
        tol = GraspTolerances(p.max_phi_error, p.reach_margin, p.arm_clearance, p.object_clearance, p.min_rel_speed)
        self.capture_set = cs = CaptureSet.of(geometry, tol)  # the graspable set the planners aim at
        self.kin = ArmKinematics(geometry, keep_out_x=cs.keep_out_x)
        self.select = SelectParams(
            max_phi_error=cs.max_phi_error,
            margin=cs.margin,
            object_min_x=cs.object_min_x,
            settle=p.settle,
            phi_cost=p.phi_cost,
            min_rel_speed=cs.min_rel_speed,
            anchor_tol=p.anchor_tol,
            switch_gain=p.switch_gain,
        )
        self.close_time = (geometry.gripper_open - geometry.object_size) / geometry.gripper_speed
        self.gripper_closed = max(geometry.object_size - p.squeeze, 0.0)
        self.phase, self.attempts = "idle", 0
        self.plan: GraspPlan | None = None
        self._q_cmd, self._g_cmd = READY.copy(), geometry.gripper_open
        self._q_est, self._g_est = READY.copy(), geometry.gripper_open
        self._last_now: float | None = None
        self._tick = p.default_tick
        self._since = 0.0  # time the current phase was entered
        self._reopen = 0.0  # s the gripper needs to open again after a miss
        self._away_since: float | None = None
        self._none_since: float | None = None  # reach: since when no grasp plan has been found
        self._lost_since: float | None = None
        self._rel: RelativePath | None = None  # this step's relative path (None: no usable forecast)
        self._tentative = False  # this step's forecast is a tentative track's (TENTATIVE)
        self._plan_tentative = False  # the reach under way was chosen on a tentative track's

    # ------------------------------------------------------------ the step
    def step(
        self,
        now: float,
        robot_pose: tuple[float, float, float] | None,
        robot_v: float,
        robot_omega: float,
        target: TargetForecast | None,
        arm_joints: Any = None,
        gripper: float | None = None,
        beam: bool = False,
        robot_path: RobotPath | None = None,
    ) -> ArmCommand:
        """Advance to ``now`` and return the command for the coming tick.

        ``target``: the object's forecast (:class:`services.common.forecast.TargetForecast`), or None.
        ``robot_pose`` None (no robot state yet) is treated like an unusable target. ``arm_joints`` / ``gripper``:
        measured joint angles and finger opening (``RobotState.arm``/``.gripper``), when available. ``beam``: the
        gripper's beam-break sensor (``RobotState.beam``): something is between the fingers. ``robot_path``: the
        planner's planned path (services/common/robot_path.py); where it is fresh at ``now`` the robot is
        predicted along it from ``robot_pose``, else at constant twist (``robot_v``, ``robot_omega``).
        """
        self._advance_actuators(now, arm_joints, gripper)
        if beam and self._g_est >= self.geometry.object_size and self.phase in ("idle", "reach", "missed"):
            if self.phase != "reach":
                self.attempts += 1  # a catch from idle or missed is an attempt of its own
            self._enter("grasp", now)  # something is between the open fingers: close on it, whatever the estimate
            return self._command()
        usable = robot_pose is not None and target is not None and self._usable(target, robot_pose)
        forecast = target if usable else None  # no pose: no frame to see the object in
        self._rel = None
        if beam and self.phase in ("grasp", "holding"):
            return self._command()  # the sensor sees it held: an estimate that says otherwise is wrong
        if forecast is None:
            self._on_unusable(now)
        else:
            self._lost_since = None
            p = self.params
            rel = relative_path(now, robot_pose, robot_v, robot_omega, forecast, p.horizon, p.dtau, robot_path)
            self._rel, self._tentative = rel, forecast.status == "tentative"
            getattr(self, f"_on_{self.phase}")(now, rel)
        return self._command()

    def _advance_actuators(self, now: float, arm_joints: Any, gripper: float | None) -> None:
        """Move the actuator model towards the last commands at the rated speeds over the elapsed time."""
        dt = 0.0 if self._last_now is None else max(now - self._last_now, 0.0)
        if dt > 0.0:
            self._tick = dt
        self._last_now = now
        g = self.geometry
        self._q_est += np.clip(self._q_cmd - self._q_est, -g.arm_joint_speed * dt, g.arm_joint_speed * dt)
        self._g_est += float(np.clip(self._g_cmd - self._g_est, -g.gripper_speed * dt, g.gripper_speed * dt))
        if arm_joints is not None:
            self._q_est = np.asarray(arm_joints, dtype=float).copy()
        if gripper is not None:
            self._g_est = float(gripper)

    def _usable(self, target: TargetForecast, robot_pose: tuple[float, float, float]) -> bool:
        """Is the target's status one to move the arm for (a tentative one only near, and only to reach: module
        doc, TENTATIVE)?"""
        if target.status in self.params.statuses:
            return True
        if target.status != "tentative" or self.phase in ("grasp", "holding"):
            return False
        ahead, beside = world_to_base(np.array([target.x, target.y]), *robot_pose)
        near = math.hypot(ahead, beside) <= self.geometry.reach_max + self.params.tentative_near
        return near and ahead >= self.select.object_min_x

    # ------------------------------------------------------------ phase handlers
    def _on_unusable(self, now: float) -> None:
        if self.phase in ("grasp", "holding"):
            self._lost_since = now if self._lost_since is None else self._lost_since
            if now - self._lost_since < self.params.lost_grace:
                return
        self._enter("idle", now)

    def _on_idle(self, now: float, rel: RelativePath) -> None:
        self._try_reach(now, rel, otherwise="idle")

    def _on_reach(self, now: float, rel: RelativePath) -> None:
        if self._entering(rel):
            self._enter("grasp", now)
            return
        confirmed = self._plan_tentative and not self._tentative  # TENTATIVE: chosen afresh on the confirmed track
        anchor = None if confirmed else self.plan.point
        plan = select_grasp(rel, self.kin, self._q_est, self.select, anchor=anchor)
        if plan is None:  # missed once none has been found for miss_dwell (one noisy tick is not a miss)
            self._none_since = now if self._none_since is None else self._none_since
            if now - self._none_since >= self.params.miss_dwell:
                self._enter("missed", now)
            return  # meanwhile the plan under way is kept, the arm going on to it
        self._none_since = None
        if confirmed:
            self.plan, self._plan_tentative = plan, False
            return
        # the wrist turns only as fast as the time to the arrival requires (grasp.steady_direction); with the
        # object at the finger tips the grasp point stays (moved, a finger would sweep into the object)
        held = self.plan.point if self._at_the_tips(rel) else None
        plan = steady_direction(plan, self.plan, now, self._tick, self.kin, self._q_est, self.select, held)
        self.plan = self.plan if plan is None else plan

    def _on_grasp(self, now: float, rel: RelativePath) -> None:
        if now - self._since < self.close_time:
            return  # fingers still travelling: nothing to judge yet
        dist, speed = self._object_at_gripper(rel)
        if dist <= self.params.hold_tol and speed <= self.params.hold_speed:
            self._enter("holding", now)
        elif self._away(now, dist):
            self._enter("missed", now)

    def _on_holding(self, now: float, rel: RelativePath) -> None:
        if self._away(now, self._object_at_gripper(rel)[0]):
            self._enter("missed", now)

    def _on_missed(self, now: float, rel: RelativePath) -> None:
        if now > self._since and now - self._since >= self._reopen:
            self._try_reach(now, rel, otherwise="idle")

    # ------------------------------------------------------------ helpers
    def _try_reach(self, now: float, rel: RelativePath, otherwise: str) -> None:
        plan = select_grasp(rel, self.kin, self._q_est, self.select)
        if plan is None:
            self._enter(otherwise, now)
            return
        self.plan, self._plan_tentative = plan, self._tentative
        self.attempts += 1
        self._enter("reach", now)

    def _enter(self, phase: str, now: float) -> None:
        if phase == self.phase:
            return
        if phase == "missed":
            self._reopen = max(self.geometry.gripper_open - self._g_est, 0.0) / self.geometry.gripper_speed
        if phase == "idle":
            self.plan = None
        self.phase, self._since, self._away_since, self._none_since = phase, now, None, None

    def _gripper_pose(self) -> tuple[NDArray[np.float64], float]:
        return self.kin.fk(self._q_est)

    def _entering(self, rel: RelativePath) -> bool:
        """Is the object between the finger tips, aligned, and due at the grasp point within the closing time?

        The fingers run from the palm, which stops the object with its centre on the grasp point, so their tips
        are ``finger_length - object_size / 2`` beyond it and the object's leading face is inside them once its
        centre is within ``finger_length`` of the grasp point. A fast object (a moving meeting: up to 0.36 m/s
        relative, 0.08 m of finger in 0.22 s, less than the 0.25 s close) may be closed on earlier, while its
        face is still outside the tips: the closing fingers stay clear of its sides for
        ``(gripper_open - object_size - 2 lateral) / gripper_speed``, and the face passes the tips within that.
        """
        g = self.geometry
        grasp, phi = self._gripper_pose()
        along, lateral, closing = in_gripper_frame(rel.xy[0], rel.vel[0], grasp, phi)
        if lateral > 0.5 * (g.gripper_open - g.object_size) + self.params.lateral_slack:
            return False
        clear = max(g.gripper_open - g.object_size - 2.0 * lateral, 0.0) / g.gripper_speed
        if along > g.finger_length + max(closing, 0.0) * clear or along < -0.5 * g.object_size:
            return False
        time_to_grasp = max(along, 0.0) / closing if closing > 1e-6 else (0.0 if along <= 0.0 else math.inf)
        return time_to_grasp <= self.close_time + 0.5 * self._tick

    def _at_the_tips(self, rel: RelativePath) -> bool:
        """Is the object at the open fingers' tips, overlapping their span: its leading face within half an
        object size of the tips (centre within ``finger_length + object_size / 2`` of the grasp point, ahead of
        the palm) and its centre within ``(gripper_open + object_size) / 2`` of the gripper's axis? Re-choosing
        the grasp point there moves the fingers across it (a 4.5 cm step of the point beside a robot overtaking
        the object at 0.06 m/s put a finger tip against its corner); so the point stays, the fingers turning
        about it. (Within a whole object size the point was held too early: 1.2 s before an arrival 12 cm
        beside it, seed 505.)"""
        g = self.geometry
        grasp, phi = self._gripper_pose()
        along, lateral, _ = in_gripper_frame(rel.xy[0], rel.vel[0], grasp, phi)
        near = -0.5 * g.object_size <= along <= g.finger_length + 0.5 * g.object_size
        return near and lateral <= 0.5 * (g.gripper_open + g.object_size)

    def _object_at_gripper(self, rel: RelativePath) -> tuple[float, float]:
        """Estimated distance of the object from the grasp point, and its speed relative to the gripper."""
        grasp, _ = self._gripper_pose()
        return float(np.hypot(*(rel.xy[0] - grasp))), float(np.hypot(*rel.vel[0]))

    def _away(self, now: float, dist: float) -> bool:
        """True once the object has been farther than ``miss_dist`` for ``miss_dwell`` (one noisy tick is not)."""
        if dist <= self.params.miss_dist:
            self._away_since = None
            return False
        self._away_since = now if self._away_since is None else self._away_since
        return now - self._away_since >= self.params.miss_dwell

    def _ready_or_hold(self) -> NDArray[np.float64]:
        """The ready pose, unless the way there would sweep the gripper into the object: then stay put."""
        rel = self._rel
        if rel is None or np.allclose(self._q_est, READY):
            return READY.copy()
        if move_clear(self.kin, self._q_est, READY[None, :], self._g_est, rel.tau, rel.xy)[0]:
            return READY.copy()
        return self._q_est.copy()

    def _command(self) -> ArmCommand:
        g = self.geometry
        if self.phase == "idle":
            self._q_cmd, self._g_cmd = self._ready_or_hold(), g.gripper_open
        elif self.phase == "reach":
            self._q_cmd, self._g_cmd = self.plan.joints.copy(), g.gripper_open
        elif self.phase in ("grasp", "holding"):
            self._g_cmd = self.gripper_closed  # joints stay where the close found them
        else:  # missed: open where we are; moving first could knock the object
            self._g_cmd = g.gripper_open
        plan = self.plan
        return ArmCommand(
            joints=tuple(float(a) for a in self._q_cmd),
            gripper=float(self._g_cmd),
            phase=self.phase,
            attempts=self.attempts,
            grasp_xy=None if plan is None else (float(plan.world_xy[0]), float(plan.world_xy[1])),
            arrival_t=None if plan is None else plan.arrival_t,
        )
