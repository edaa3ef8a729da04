"""The ``intercept`` planner: to the capture pose of the earliest capture time the robot can make, re-planned
every call, finished with the shared right-angle approach (approach.py).

Each call:
1. Final approach (mode "capture"): the robot faces the path at about a right angle and its heading ray meets
   the path just ahead of the grasp point, no later than the plan's meeting and not before the grasp point
   can be there.
2. Otherwise re-plan: search the earliest capture time T whose capture pose some chain reaches in time
   (reach.py: both sides of the path, all turn radii; coarse capture times first, the promising ones then on
   the fine grid), of those the quickest whose base keeps clear of the object.
3. Follow the plan as a reference path with feedback (tracking.py). The reference is kept while the robot is
   on it and in time and the forecast still puts the capture pose where it was (within a tolerance that grows
   with the time still to go, as the forecast's error does); a new plan replaces it when it meets the object at
   least SWITCH earlier.
4. With no capture time in reach, the tail chase (tail.py): the robot pursues the object and the arm takes it
   over its tail, fingers ahead. That is the object nearly as fast as the robot and moving away, whose
   right-angle capture would need tens of seconds of overtaking; a still object with no chain clear of it
   is faced from where the robot stands.
The shared guard (clearance.py) backs every command up against a forecast that changed under the plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry, RobotLimits
from services.common.planar import wrap
from services.planner.guided.guidance import motion_mode
from services.planner.stages.approach import (
    BRAKE_SHARE,
    ApproachTarget,
    approach_command,
    heading_when_stopped,
    nearest_right_angle,
    ray_crossings,
    time_to_cover,
    turn_rate_to,
)
from services.planner.stages.capture_pose import capture_point, grasp_point
from services.planner.stages.clearance import GUARD_HORIZON, MIN_CLEARANCE
from services.planner.stages.command import command
from services.planner.stages.frame import PlannerFrame
from services.planner.types import PlanCommand, RobotSnapshot

from .meeting_search import HORIZON, CaptureSearch
from .tail import tail_chase, tail_time
from .tracking import LOST, Reference

LATE_RESEARCH = 0.5  # s: with nothing in time, the full search for a chain in time runs this often
EARLIER_WINDOW = 10.0  # s ahead searched for an earlier plan while one is held
SWITCH = 0.5  # s: a new plan must meet the object this much earlier to replace the one being followed
MOVED = 0.08  # m / rad: the forecast moved the capture pose this much: the reference is out of date ...
MOVED_GROWTH = 0.03  # m/s, rad/s: ... plus this much per second still to go (the forecast is that unsure there)
ENTER_SLACK = 0.3  # s: the final approach may meet the object this much later than the plan would
SPIN_CURVATURE = 100.0  # 1/m: sharper than this a turn is a turn on the spot (mode "rotate")
ENTER_HEADING, KEEP_HEADING = np.radians(10.0), np.radians(25.0)  # final approach: square enough to enter / stay
ENTER_RANGE = (-0.02, 0.45)  # m of e_n, the path ahead of the grasp point, to enter the final approach
KEEP_BEHIND = -0.05  # m: the grasp point this far past the held point: overshot, plan anew
MISSED = 1.0  # s after the object was due at the held point: missed, plan anew
TAIL_CAPTURE_GAP = 0.2  # m: a tail chase this close to its goal is the capture (mode "capture")


def _ray_distance(robot: RobotSnapshot, point: np.ndarray, geometry: RobotGeometry) -> float:
    """How far the grasp point is from ``point`` when the heading ray passes through it."""
    return float(np.hypot(point[0] - robot.x, point[1] - robot.y)) - geometry.capture_offset


class Phase(Enum):
    """What the intercept planner is doing; :meth:`InterceptPlanner.chase` holds every transition."""

    SEARCH = "search"  # nothing chased: the shared search turn
    FOLLOW = "follow"  # following the reference chain to the capture pose (self._ref)
    APPROACH = "approach"  # the final right-angle approach onto a held path point (self._held)
    TAIL = "tail"  # the tail chase


@dataclass(frozen=True)
class SearchJob:
    """One search for the earliest capture: up to ``until``, for an earlier plan than the one held (``holding``)
    or for any; ``epoch``: the planner state it was asked from."""

    epoch: int
    now: float
    robot: RobotSnapshot
    path: ObjectPath
    until: float
    holding: bool


class InterceptPlanner(PlannerFrame):
    """Earliest-intercept planner (see module doc)."""

    horizon = HORIZON

    def __init__(self, limits: RobotLimits, geometry: RobotGeometry):
        super().__init__(limits, geometry)
        self.phase = Phase.SEARCH
        self._ref: Reference | None = None  # the plan being followed (FOLLOW), or the one a TAIL chase beats
        self._k = 0  # the robot's place on the reference
        self._held: ApproachTarget | None = None  # the approach target (APPROACH)
        self._searcher = CaptureSearch(limits, geometry)
        self._late_until = -np.inf  # the full search found nothing in time: it waits until then to look again
        self._tailing = False  # the last choice between a tail chase and the reference (hysteresis, _chase_tail)
        self.solve_off_tick = False  # realtime: a worker runs the searches the ticks ask for (solve_worker.py)
        self._asked: SearchJob | None = None  # the newest tick's search, off the tick
        self._epoch = 0  # bumped when the target is lost: a search asked for before then is not committed

    def target_lost(self) -> None:
        self.phase, self._ref = Phase.SEARCH, None
        self._asked, self._epoch = None, self._epoch + 1

    def chase(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath) -> PlanCommand:
        """The transitions: an APPROACH holds while its target works; otherwise the plan is renewed and the
        final approach entered where the heading ray meets the path square and in time; failing that, TAIL or
        FOLLOW, whichever captures SWITCH earlier (with hysteresis)."""
        final = self._hold(now, robot, path) if self.phase is Phase.APPROACH else None
        if final is None:
            self._replan(now, robot, path)
            deadline = self._ref.chain.t_capture + ENTER_SLACK if self._ref is not None else np.inf
            final = self._enter_approach(now, robot, path, deadline)
        self._held = final
        if final is not None:
            self.phase, self._ref = Phase.APPROACH, None
            v, omega, goal, e_n = approach_command(robot, final, self.limits, self.geometry.capture_offset)
            v, omega = self.guard(v, omega, robot, path, now, stop_after=e_n)
            return command("capture", v, omega, robot, self.limits, dt, intercept_xy=final.point,
                           intercept_t=final.t_arrive, heading_target=goal)  # fmt: skip
        if self._chase_tail(now, robot, path):
            self.phase = Phase.TAIL
            return self._tail_chase(robot, path, now, dt)
        self.phase = Phase.FOLLOW
        return self._track(robot, path, now, dt)

    def _chase_tail(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> bool:
        """Tail chase when no chain is in time, or when it would meet the object SWITCH earlier (tail.py);
        once chasing, a chain must be SWITCH earlier than the tail capture to take over again."""
        t_tail = tail_time(now, robot, path, self.limits, self.geometry)
        if self._ref is None:
            self._tailing = True
        else:
            lead = self._ref.chain.t_capture - t_tail
            self._tailing = lead > (-SWITCH if self._tailing else SWITCH)
        return self._tailing

    def _tail_chase(self, robot: RobotSnapshot, path: ObjectPath, now: float, dt: float) -> PlanCommand:
        """No chain reaches a capture pose in time: catch the object over its tail (tail.py); a still object
        with no chain clear of it: stop and face it. Either way the guard keeps the base clear."""
        if path.still:
            obj = path.xy[0]
            goal = float(np.arctan2(obj[1] - robot.y, obj[0] - robot.x))
            v, omega = self.guard(0.0, turn_rate_to(goal - robot.heading, self.limits), robot, path, now)
            return command("rotate", v, omega, robot, self.limits, dt, intercept_xy=obj, intercept_t=now,
                           heading_target=goal)  # fmt: skip
        tail = tail_chase(now, robot, path, self.limits, self.geometry)
        # the wish stops when the gap is closed, but the object moves on meanwhile: so may the robot
        stop_after = max(tail.gap, 0.0) + max(tail.v_along, 0.0) * GUARD_HORIZON
        v, omega = self.guard(tail.v, tail.omega, robot, path, now, stop_after)
        mode = "capture" if tail.gap <= TAIL_CAPTURE_GAP else motion_mode(v, omega)
        return command(mode, v, omega, robot, self.limits, dt, intercept_xy=tail.aim_xy, intercept_t=tail.aim_t,
                       heading_target=tail.heading_goal)  # fmt: skip

    # -- 1. final approach ------------------------------------------------------------------------------
    def _enter_approach(self, now: float, robot: RobotSnapshot, path: ObjectPath, deadline: float):
        """The final approach's target where the robot may enter it now, else None.

        Entered where the heading ray meets the path: that path point is then held (updated from the forecast
        at the object's time there, :meth:`_hold`) and the heading ray kept on it, so the grasp point goes exactly
        there even where the path curves tightly, with the heading within ENTER_HEADING of the right angle.
        """
        grasp = grasp_point(robot.x, robot.y, robot.heading, self.geometry.capture_offset)
        settled = heading_when_stopped(robot, self.limits)
        stop = max(robot.v, 0.0) ** 2 / (2 * BRAKE_SHARE * self.limits.a_max)
        if path.still:
            crossings = [(path.xy[0], now, float(path.heading[0]), _ray_distance(robot, path.xy[0], self.geometry))]
        else:
            crossings = ray_crossings(grasp, robot.heading, path, *ENTER_RANGE)
        for point, when, obj_heading, e_n in crossings:
            if when > deadline:
                break
            bearing = float(np.arctan2(point[1] - robot.y, point[0] - robot.x))  # = heading, unless still
            psi = nearest_right_angle(obj_heading, bearing)
            square = max(abs(wrap(psi - bearing)), abs(wrap(bearing - settled))) <= ENTER_HEADING
            if not square or stop > e_n + 0.01:
                continue  # not square to the path there, turning too fast to stay so, or too fast to stop
            if not path.still and when - now < time_to_cover(e_n, robot.v, self.limits):
                continue  # the object would pass before the grasp point is on its path
            if self._parked_clear(robot, path, when - now):
                return ApproachTarget(point=point, psi=psi, e_n=e_n, t_arrive=when, aim=True)
        return None

    def _hold(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> ApproachTarget | None:
        """The held approach target, updated; None once it no longer works (overshot, geometry, missed)."""
        held = self._held
        point, heading = path.at(held.t_arrive) if held.t_arrive >= now else (held.point, None)
        e_n = _ray_distance(robot, point, self.geometry)
        axle = np.array([robot.x, robot.y])
        bearing = float(np.arctan2(point[1] - axle[1], point[0] - axle[0]))
        psi = held.psi if heading is None else nearest_right_angle(float(heading), bearing)
        if e_n < KEEP_BEHIND or abs(wrap(bearing - psi)) > KEEP_HEADING or now > held.t_arrive + MISSED:
            return None
        return ApproachTarget(point=point, psi=psi, e_n=e_n, t_arrive=held.t_arrive, aim=True)

    def _parked_clear(self, robot: RobotSnapshot, path: ObjectPath, wait: float) -> bool:
        """Base clear of the object while it comes (the robot barely moves in the final approach)."""
        obj, _ = path.at(path.t[0] + np.arange(0.0, max(wait, 0.0) + 0.5, 0.2))
        return bool(np.min(self.geometry.base_gap(robot.x, robot.y, robot.heading, obj)) >= MIN_CLEARANCE)

    # -- 2. re-plan -------------------------------------------------------------------------------------
    def _replan(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> None:
        """Keep the reference if it still holds, take a (sufficiently) earlier plan if there is one: the search
        in the tick (lockstep), or left for the worker (``solve_off_tick``: realtime, ../solve_worker.py)."""
        job = self._search_job(now, robot, path)
        if job is None:
            return
        if self.solve_off_tick:
            self._asked = job
        else:
            self.commit_solve(job, self.run_solve(job))

    def _search_job(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> SearchJob | None:
        keep = self._ref is not None and self._still_holds(now, robot, path)
        if not keep:
            self._ref = None
        if not keep and now < self._late_until:
            return None  # the full search found nothing in time a moment ago: it waits a little before the next
        # holding a plan in time, a new one must be SWITCH earlier; the nearest EARLIER_WINDOW is searched for it
        # (later ones come into it soon enough), clearly feasible ones only
        until = min(self._ref.chain.t_capture - SWITCH, now + EARLIER_WINDOW) if keep else now + HORIZON
        return SearchJob(self._epoch, now, robot, path, until, keep) if until > now else None

    def take_solve(self) -> SearchJob | None:
        """Off the tick: the search the newest tick asked for (called under the ticks' lock)."""
        job, self._asked = self._asked, None
        return job

    def run_solve(self, job: SearchJob):
        """The search (only the searcher's own cache is touched: off the tick it runs outside the lock)."""
        if job.holding:
            return self._searcher.earliest(job.now, job.robot, job.path, job.until, near=0.0, refines=1)
        return self._searcher.earliest(job.now, job.robot, job.path, job.until)

    def commit_solve(self, job: SearchJob, chain) -> None:
        """The chain found becomes the reference: in the tick always; off it only if the target was not lost
        since and the chain still beats the reference the ticks hold by SWITCH."""
        if job.epoch != self._epoch:
            return
        if not job.holding:
            self._late_until = -np.inf if chain is not None else job.now + LATE_RESEARCH
        if chain is None or (self._ref is not None and chain.t_capture > self._ref.chain.t_capture - SWITCH):
            return
        self._ref = Reference.from_chain(chain, self.limits.half_track)
        self._k = 0

    def _still_holds(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> bool:
        """Is the robot on the reference, in time, and is the capture pose still where the forecast puts it?"""
        ref = self._ref
        self._k = ref.locate(robot, self._k, self.limits.half_track)
        e_y, _ = ref.errors(robot, self._k)
        if abs(e_y) > LOST:
            return False
        chain = ref.chain
        if now + ref.t_go[self._k] > chain.t_capture:
            return False
        xy, heading = path.at(chain.t_capture)
        moved = np.hypot(*(capture_point(xy, heading, path.speed) - chain.capture_xy))
        turned = abs(wrap(heading + chain.side * np.pi / 2 - chain.psi))
        # the forecast's error grows with how far ahead it looks: a capture pose 20 s out moves by decimetres with
        # every degree per second of turn-rate noise, and re-planning for that restarted the chain each tick (the
        # robot never got past its first segment); the tolerance closes in to MOVED as the capture comes
        tolerance = MOVED + MOVED_GROWTH * max(chain.t_capture - now, 0.0)
        return bool(moved <= tolerance and turned <= tolerance)

    # -- 3. follow ----------------------------------------------------------------------------------------
    def _track(self, robot: RobotSnapshot, path: ObjectPath, now: float, dt: float) -> PlanCommand:
        ref = self._ref
        self._k = ref.locate(robot, self._k, self.limits.half_track)
        v, omega = self.guard(*ref.command(robot, self._k, self.limits), robot, path, now)
        kappa = abs(ref.curvature[self._k])
        mode = "straight" if kappa == 0.0 else ("rotate" if kappa > SPIN_CURVATURE else "curve")
        chain = ref.chain
        return command(mode, v, omega, robot, self.limits, dt, intercept_xy=chain.capture_xy,
                       intercept_t=chain.t_capture, heading_target=chain.psi)  # fmt: skip
