"""The ``moving`` planner: aim at the earliest graspable meeting, wherever in the arm's workspace and at whatever
speed the robot has there, by receding-horizon minimum-time optimal control (ocp.py), tracked between solves,
with the ``intercept`` planner as its fallback.

Each call (docs/planner.md, "The moving planner"):
1. The forecast becomes legs (ocp.fit_legs) and the robot's state (x, y, heading, u_l, u_r) the start.
2. The NLP runs at most ITER_PER_TICK IPOPT iterations from the last iterate shifted to now (primal and dual
   warm start), or, with none, from a straight drive to the object timed at the fallback's meeting. A solve
   that does not finish goes on from its iterate at the next call: a long solve is spread over ticks, the cost
   of one call stays bounded, and in lockstep the same seed gives the same iterates (no clock is read). With
   ``solve_off_tick`` (realtime, and lockstep by default) the step runs after the tick, on a worker
   (../solve_worker.py).
3. A finished solve (converged, or its iterate feasible) becomes the plan; the robot then gets the plan's wheel
   speeds at the middle of the coming tick (ocp.Solution.wheels_at), through the clearance guard, which looks
   as far as the plan's meeting (:func:`_guard_horizon`).
4. The command carries the robot path the plan drives (:func:`tracked_path`: the tracker rolled out over
   PATH_AHEAD s), which the capture service predicts the robot by.
5. Fallback: no plan yet, a plan older than PLAN_STALE, a meeting far ahead (far_limit) where the forecast is
   unsure (FAR_STD), or the progress rule (below) tripped: the ``intercept`` planner's command for this tick (a
   planner of its own, kept here, never copied). The solves go on meanwhile, so the plan takes over once its
   meeting comes near.
Challenge: a warm re-solve stays in its plan's basin, so a fallback meeting CHALLENGE_MARGIN earlier than the
plan's is tried as a cold start (at most every CHALLENGE_EVERY s); it replaces the plan only if it meets earlier.
The long way round: a plan that turns the robot more than half round one way (a local minimum the warm
re-solves keep, entered from the search's spin) is challenged likewise by a cold start turning the short way to
its meeting point.
Progress rule (no stalls): a plan whose meeting is near (SLIDE_NEAR) but slides later about as fast as the clock
(less than SLIDE of the elapsed time gained over SLIDE_WINDOW) is replaced: the next solves start cold, the
guess beside the path on the other side, the intercept planner driving meanwhile. An object near the gripper
for longer than a capture takes (NEAR_STALL; the clock goes on through a loss of the track shorter than
NEAR_LOST) without being taken, and not about to be (``_capturing``: a steady meeting within CAPTURE_MODE_T),
is a stall: the robot moves away from it along its heading until the object is out of reach (at most
BACK_OFF_MAX s), the intercept planner drives for HAND_OVER s, and the plan is replaced likewise.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from services.common.capture_set import CaptureSet
from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry, RobotLimits
from services.common.planar import advance_arc_scalar, world_to_base
from services.common.robot_path import PATH_AHEAD, PATH_DT, RobotPath
from services.common.wheels import body_speeds, limit_wheels, wheel_speeds
from services.planner.guided.guidance import motion_mode
from services.planner.intercept.planner import InterceptPlanner
from services.planner.stages.clearance import GUARD_HORIZON, GUARD_STEP
from services.planner.stages.command import command
from services.planner.stages.frame import PlannerFrame
from services.planner.types import PlanCommand, RobotSnapshot

from .ocp import T_MAX, WARM_MU, CaptureOCP, Solution, fit_legs, shift, straight_guess

ITER_PER_TICK = 8  # IPOPT iterations per call: a warm re-solve takes 5-10, a cold one 15-20 (spread)
COLD_ITER_LIMIT = 60  # iterations a solve may take in all before it is abandoned
PLAN_STALE = 1.0  # s: a plan not renewed for this long is not trusted (the forecast has moved on)
CAPTURE_MODE_T = 1.0  # s to the meeting: the Plan message says "capture"
SLIDE_WINDOW = 4.0  # s over which a near plan's capture time must come closer ...
SLIDE = 0.2  # ... by at least this share of the elapsed time ...
SLIDE_NEAR = 4.0  # s: ... when the meeting is this close (farther out a forecast's change moves it by seconds)
NEAR_STALL = 3.0  # s the object may be within the arm's reach of the axle without being taken: a capture takes
# about 1 s from there (on the 200-episode bench 197 of 200 stayed within reach at most 1.5 s); at 5 s the back-off,
# which must first brake the robot from the object's speed, left the object within reach past the criterion's 5 s
# (seed 1242: a finger pushing the object in a tail chase, 6.3 s)
NEAR_CAPTURING_STEADY = 0.5  # s: ... unless the plan is taking it: its meeting within CAPTURE_MODE_T, and no more
NEAR_CAPTURING_SLIP = 0.1  # s later than the plan of this long ago had it (seed 1211, perfect forecast from its
# detection: found within reach behind the robot, turned to over 2 s, the stall fired 0.33 s before a meeting
# steady for 0.85 s, and the back-off made a capture 3.3 s after the detection one of 12.0 s)
NEAR_LOST = 1.0  # s: a loss of the track this short does not restart the stall clock (seed 1266: the object was
# lost for 0.6 s 3 s into a stall, and the clock started afresh; it stayed within reach 7.2 s)
BACK_OFF_MAX = 2.0  # s of backing away once stalled, at most ...
BACK_OFF_CLEAR = 0.05  # m: ... ending once the object is this far beyond the arm's reach (a 1 s back-off at half
# speed, as before, moved the robot less than 0.1 m: an object 0.4 m away, or one coming at it, stayed in reach)
HAND_OVER = 1.0  # s the intercept planner drives after a back-off, while the new cold starts are solved
FAR_MEETING = 12.0  # s: a meeting farther ahead is aimed at through a forecast the object will have changed by
# then; the intercept planner drives until the meeting comes within this. It drives slowly there (it paces its
# reference to a right-angle capture pose), so each step out has paid: 6 -> 9 s took the 200-episode bench's p90
# 1.606 -> 1.548; 9 -> 12 s took it 1.605 -> 1.546 and that of 200 fresh seeds 1.544 -> 1.467, no held-out
# episode worse by over 0.05 (docs/planner.md "The far limit by closing speed") ...
FAR_MEETING_RECEDING = 6.0  # s: ... or within this behind an object moving away faster than RECEDING v_max, which
RECEDING = 0.5  # the robot closes on at v_max less its speed: there the meeting's time moves seconds with each
# cm/s of the forecast's speed (the paper's case, a tail chase: plans 11-26 s ahead flipped sides of the path,
# 63.5 s against intercept's 22.2 s; at 9 s, 24.55 s against 22.3 s rendered)
FAR_STD = 0.05  # m: ... unless the forecast is certain of it: its position std there at most this (a perfect
# forecast, the closed loop's; an object on a known track). Not the estimator's: its std, from white process
# noise, cannot foresee a leg change, and at 0.5 m (its std 6 s ahead of a 0.1 m/s object) slow first legs that
# sped up were aimed at far ahead (hard seeds 921, 926: 11.0 -> 18.5 s, 12.7 -> 44.4 s; docs/planner.md)
CHALLENGE_MARGIN = 1.0  # s: a fallback meeting this much before the plan's is tried as a cold start ...
CHALLENGE_EVERY = 1.0  # s: ... at most this often (a warm re-solve stays in its basin: seed 903 planned 10 s past
# the intercept planner's meeting for 20 s, every far plan refined, the near basin never tried)
SIDE_OFFSET = 0.3  # m beside the object's path where a cold guess ends
DT_DEFAULT = 0.05  # s: the tick the NLP's first-node bounds assume (the world's default clock)


@dataclass(frozen=True)
class SolveJob:
    """One solve step's inputs, prepared from the planner's state (``epoch``: the state they were taken from)."""

    epoch: int
    now: float
    state: np.ndarray
    legs: np.ndarray
    guess: Solution
    lam: tuple | None
    kind: str
    cold: bool
    mu: float = WARM_MU


class MovingPlanner(PlannerFrame):
    """Receding-horizon minimum-time planner (module doc)."""

    horizon = T_MAX + 1.0

    def __init__(self, limits: RobotLimits, geometry: RobotGeometry, dt: float = DT_DEFAULT):
        super().__init__(limits, geometry)
        self.capture_set = CaptureSet.of(geometry)
        self.ocp = CaptureOCP(limits, self.capture_set, dt, max_iter=ITER_PER_TICK)
        self.fallback = InterceptPlanner(limits, geometry)
        self.plan_: Solution | None = None  # the plan being tracked
        self._iterate: Solution | None = None  # the solve under way (its iterate), with its multipliers
        self._lam = self._plan_lam = None  # their multipliers
        self._cold = False  # the solve under way started cold
        self._queue: list[Solution] = []  # cold starts still to try
        self._hint: float | None = None  # the fallback's meeting time, for the cold starts
        self._spent = 0  # iterations the solve under way has taken
        self._history: deque[tuple[float, float]] = deque()  # (now, capture time) of each renewed plan
        self._near_since: float | None = None
        self._chased_at = -np.inf  # the last call with a target (the stall clock survives a short loss)
        self._stalled_at = -np.inf
        self._backing = False  # backing off after a stall
        self._hand_over_until = -np.inf  # the intercept planner drives until then after a back-off
        self._challenged_at = -np.inf  # when a cold start at the fallback's meeting was last queued
        self._side = 1.0  # the side of the object's path the next cold guess aims from (flipped by a stall)
        self.solves = self.failures = self.replaced = 0  # finished, abandoned, dropped plans (for the benchmark)
        self.solve_off_tick = False  # the steps in the tick, unless a worker takes them (services/planner/node.py)
        self._asked: tuple | None = None  # the newest tick's solve inputs, off the tick
        self._epoch = 0  # bumped whenever the plan is dropped: a solve prepared before then is not committed

    def target_lost(self) -> None:
        self.plan_, self._iterate, self._lam, self._spent, self._queue = None, None, None, 0, []
        self._epoch += 1
        self._history.clear()
        self.fallback.target_lost()

    def chase(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath) -> PlanCommand:
        self._watch_near(now, robot, path)
        if self.solve_off_tick:  # during a back-off too: the next plan is ready after it
            self._asked = (now, robot, path, self._hint)
        else:
            self._solve(now, robot, path, self._hint)
        if self._backing:
            if self._distance(now, robot, path) <= self.geometry.reach_max + BACK_OFF_CLEAR and (
                now - self._stalled_at < BACK_OFF_MAX
            ):
                return self._back_off(now, dt, robot, path)
            self._backing, self._hand_over_until = False, now + HAND_OVER
        plan = self.plan_
        far = plan is not None and _far(plan.t0 + plan.T, now, path, far_limit(now, robot, path, self.limits))
        if plan is None or far or now - plan.t0 > PLAN_STALE or now < self._hand_over_until:
            cmd = self.fallback.chase(now, dt, robot, path)
            self._hint = cmd.intercept_t
            return cmd
        left, right = plan.wheels_at(now + dt / 2)
        t_meet = plan.t0 + plan.T
        v, omega = self.guard(*body_speeds(left, right, self.limits.half_track), robot, path, now,
                              horizon=_guard_horizon(t_meet - now, robot.v, self.limits))  # fmt: skip
        mode = "capture" if t_meet - now < CAPTURE_MODE_T else motion_mode(v, omega)
        cmd = command(mode, v, omega, robot, self.limits, dt, intercept_xy=path.at(t_meet)[0],
                      intercept_t=t_meet, heading_target=float(plan.X[-1, 2]))  # fmt: skip
        return replace(cmd, path=tracked_path(plan, now, dt, robot, cmd, self.limits))

    # -- the solve ---------------------------------------------------------------------------------------
    def _solve(self, now: float, robot: RobotSnapshot, path: ObjectPath, t_hint: float | None) -> None:
        """One solve step in the tick (lockstep): prepared, run and committed at once."""
        job = self.prepare_solve(now, robot, path, t_hint)
        self._commit_ipopt(job, *self._run_ipopt(job))

    @property
    def solve_off_tick(self) -> bool:
        """Realtime: a worker runs the solve steps, and the fallback's searches, that the ticks ask for."""
        return self._off_tick

    @solve_off_tick.setter
    def solve_off_tick(self, on: bool) -> None:
        self._off_tick = self.fallback.solve_off_tick = on

    def take_solve(self) -> tuple[SolveJob | None, object] | None:
        """Off the tick: the solve step the newest tick asked for, prepared, and the fallback's search; None if
        neither. Called under the lock the ticks hold (solve_worker.py)."""
        asked, self._asked = self._asked, None
        step = None if asked is None else self.prepare_solve(*asked)
        search = self.fallback.take_solve()
        return None if step is None and search is None else (step, search)

    def run_solve(self, job: tuple[SolveJob | None, object]) -> tuple:
        """The IPOPT call and the fallback's search (no planner state touched: run outside the lock)."""
        step, search = job
        return (None if step is None else self._run_ipopt(step)), (
            None if search is None else self.fallback.run_solve(search)
        )

    def commit_solve(self, job: tuple[SolveJob | None, object], result: tuple) -> None:
        """Both results into the planners' state (under the lock)."""
        (step, search), (solved, found) = job, result
        if step is not None:
            self._commit_ipopt(step, *solved)
        if search is not None:
            self.fallback.commit_solve(search, found)

    def prepare_solve(self, now: float, robot: RobotSnapshot, path: ObjectPath, t_hint: float | None) -> SolveJob:
        """The next ITER_PER_TICK iterations: the next cold start while any are queued, else the solve under way,
        else the plan's warm re-solve."""
        state = np.r_[robot.x, robot.y, robot.heading, wheel_speeds(robot.v, robot.omega, self.limits.half_track)]
        if self._iterate is None and not self._queue and not self._trusted(now):
            self._queue = self._cold_guesses(now, state, robot, path, t_hint)  # nothing to go on: start afresh
            self.plan_ = None
        self._challenge(now, state, path, t_hint)
        if self._iterate is not None:  # a solve under way goes on
            guess, lam, cold, kind = shift(self._iterate, now, state, self.ocp.n), self._lam, self._cold, "warm"
            mu = self._iterate.mu  # on from the barrier it had reached
        elif self._queue:
            guess, lam, cold, kind, self._spent, mu = self._queue.pop(0), None, True, "cold", 0, WARM_MU
        else:
            guess, lam, cold, kind = shift(self.plan_, now, state, self.ocp.n), self._plan_lam, False, "warm"
            self._spent, mu = 0, WARM_MU
        legs = fit_legs(path.at, now).ravel(order="F")
        return SolveJob(self._epoch, now, state, legs, guess, lam, kind, cold, mu)

    def _run_ipopt(self, job: SolveJob) -> tuple[Solution, tuple | None]:
        sol = self.ocp.solve(job.now, job.state, job.legs, job.guess, job.lam, job.kind, job.mu)
        return sol, self.ocp.last_lam

    def _commit_ipopt(self, job: SolveJob, sol: Solution, lam) -> None:
        """A finished solve becomes the plan (a cold one only if it meets the object earlier); an unfinished one
        goes on at the next step; one prepared before a replace or a lost target is dropped."""
        if job.epoch != self._epoch:
            return
        self._spent += sol.iterations
        if sol.ok:
            self._iterate = None
            self.solves += 1
            if not job.cold or self.plan_ is None or sol.t0 + sol.T < self._plan_meet(job.now) - 0.05:
                self.plan_, self._plan_lam = sol, lam
                self._check_progress(job.now, sol)
        elif self._spent >= COLD_ITER_LIMIT or not sol.converging:
            self._iterate = None  # abandoned
            self.failures += 1
        else:
            self._iterate, self._lam, self._cold = sol, lam, job.cold  # goes on at the next step

    def _challenge(self, now: float, state, path: ObjectPath, t_hint: float | None) -> None:
        """Queue a cold start against the plan, at most every CHALLENGE_EVERY s: the warm re-solves refine the plan
        within its basin and never look at another; the cold solve replaces the plan only if it finishes with an
        earlier meeting (``_commit_ipopt``). The challenger is a straight drive to the fallback's meeting when that
        is CHALLENGE_MARGIN before the plan's, else, when the plan turns more than pi one way, a drive turning the
        short way to the plan's own meeting. A meeting within 1 s is the capture's now: a cold solve (2-3 calls)
        would land after it."""
        plan = self.plan_
        if self._queue or plan is None or now - self._challenged_at < CHALLENGE_EVERY:
            return
        t_plan = plan.t0 + plan.T
        if t_hint is not None and t_hint - now >= 1.0 and t_hint <= t_plan - CHALLENGE_MARGIN:
            T, short = t_hint - now, False
        elif t_plan - now >= 1.0 and np.max(np.abs(plan.X[:, 2] - plan.X[0, 2])) > math.pi:
            T, short = t_plan - now, True
        else:
            return
        guess = straight_guess(now, state, lambda t: path.at(now + t)[0], T, self.ocp.n, self.limits, short=short)
        self._queue = [guess]
        self._challenged_at = now

    def _trusted(self, now: float) -> bool:
        """Whether the plan is one to warm-start from: there is one, its meeting is ahead, and a solve renewed it
        within PLAN_STALE (seed 1123: a warm solve slid the plan to a meeting 26 s ahead, every later re-solve
        from it failed, and for 9 s none started cold: the intercept planner drove the whole episode)."""
        plan = self.plan_
        return plan is not None and now - plan.t0 < min(plan.T, PLAN_STALE)

    def _plan_meet(self, now: float) -> float:
        return np.inf if self.plan_ is None else self.plan_.t0 + self.plan_.T

    def _cold_guesses(self, now: float, state, robot: RobotSnapshot, path: ObjectPath, t_hint) -> list[Solution]:
        """A straight drive to just short of the object at the fallback planner's meeting (or a time from the
        distance), and one at twice that time aimed SIDE_OFFSET beside its path (on ``_side``, which a stall
        flips): two basins of the problem, each solved from cold (15-20 iterations)."""
        obj = path.at(now)[0]
        dist = float(np.hypot(obj[0] - robot.x, obj[1] - robot.y))
        T = dist / self.limits.v_max + 1.0 if t_hint is None or t_hint <= now else t_hint - now
        T = float(np.clip(T, 1.0, T_MAX / 2 - 1.0))
        guesses = [straight_guess(now, state, lambda t: path.at(now + t)[0], T, self.ocp.n, self.limits)]
        xy, heading = path.at(now + 2 * T)
        aim = xy + self._side * SIDE_OFFSET * np.array([-np.sin(heading), np.cos(heading)])
        guesses.append(straight_guess(now, state, lambda _t: aim, 2 * T, self.ocp.n, self.limits, stand_off=0.0))
        return guesses

    # -- the progress rule -------------------------------------------------------------------------------
    def _check_progress(self, now: float, sol: Solution) -> None:
        """Drop a plan whose capture time slides later nearly as fast as the clock (module doc)."""
        t_meet = sol.t0 + sol.T
        self._history.append((now, t_meet))
        while self._history and now - self._history[0][0] > SLIDE_WINDOW:
            self._history.popleft()
        then, t_then = self._history[0]
        gained = (now - then) - (t_meet - t_then)  # how much closer the meeting came, beyond what time passed
        if now - then >= 0.9 * SLIDE_WINDOW and t_meet - now < SLIDE_NEAR and gained < SLIDE * (now - then):
            self._replace()

    def _watch_near(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> None:
        """Note how long the object has been within the arm's reach of the axle without being taken."""
        if now - self._chased_at > NEAR_LOST:
            self._near_since = None  # lost for long: what it did meanwhile is not known
        self._chased_at = now
        if self._distance(now, robot, path) > self.geometry.reach_max:
            self._near_since = None
        elif self._near_since is None:
            self._near_since = now
        elif now - self._near_since > NEAR_STALL and not self._capturing(now):
            self._stall(now)

    def _capturing(self, now: float) -> bool:
        """Whether the plan is taking the object: renewed within PLAN_STALE, its meeting ahead within
        CAPTURE_MODE_T and no more than NEAR_CAPTURING_SLIP later than the plan of NEAR_CAPTURING_STEADY ago had
        it. A meeting that passes without a capture slides, and the stall fires then."""
        plan = self.plan_
        if plan is None or now - plan.t0 > PLAN_STALE:
            return False
        t_meet = plan.t0 + plan.T
        then = next((t for at, t in reversed(self._history) if at <= now - NEAR_CAPTURING_STEADY), None)
        return 0.0 < t_meet - now < CAPTURE_MODE_T and then is not None and t_meet <= then + NEAR_CAPTURING_SLIP

    def _distance(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> float:
        obj = path.at(now)[0]
        return float(np.hypot(obj[0] - robot.x, obj[1] - robot.y))

    def _replace(self) -> None:
        """Drop the plan and the solve under way: the next call starts cold, from the other side."""
        self.plan_, self._iterate, self._lam, self._spent, self._queue = None, None, None, 0, []
        self._epoch += 1
        self._history.clear()
        self._side = -self._side
        self.replaced += 1

    def _stall(self, now: float) -> None:
        """The object is near and not taken: back off, then re-plan from the other side."""
        self._stalled_at, self._near_since, self._backing = now, None, True
        self._replace()

    def _back_off(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath) -> PlanCommand:
        """Move away from the object along the heading, at full speed (faster than any object the robot can
        catch comes at it), the guard watching: in reverse from an object ahead of the axle, forward from one
        behind it (reversing into that one, the guard held the robot to a creep forward and the object stayed
        within reach: held-out seed 1511, a stall of 6.4 s, 4.4x its optimum)."""
        ahead = world_to_base(path.at(now)[0], robot.x, robot.y, robot.heading)[0]
        away = -1.0 if ahead >= 0.0 else 1.0
        v, omega = self.guard(away * self.limits.v_max, 0.0, robot, path, now)
        return command("straight", v, omega, robot, self.limits, dt)


def _guard_horizon(to_meeting: float, v: float, limits: RobotLimits) -> float:
    """How far ahead the guard checks the plan's command: to the meeting, where the gripper takes the object,
    but never less than the robot needs to brake to a stop, in case the meeting slips (clearance.guard)."""
    return min(GUARD_HORIZON, max(to_meeting, abs(v) / limits.a_max) + GUARD_STEP)


def far_limit(now: float, robot: RobotSnapshot, path: ObjectPath, limits: RobotLimits) -> float:
    """How far ahead a meeting may be aimed at: FAR_MEETING, or FAR_MEETING_RECEDING while the object's speed
    away from the robot (along the line of sight, over the forecast's next 0.5 s) is above RECEDING v_max."""
    los = path.at(now)[0] - np.array([robot.x, robot.y])
    away = float(np.dot(path.velocity(now, 0.5), los)) / max(float(np.hypot(*los)), 1e-6)
    return FAR_MEETING_RECEDING if away > RECEDING * limits.v_max else FAR_MEETING


def _far(t_meet: float, now: float, path: ObjectPath, limit: float = FAR_MEETING) -> bool:
    """Whether a meeting at ``t_meet`` is too far ahead to aim at: more than ``limit`` ahead (far_limit), where
    the forecast is not sure of the object (std above FAR_STD, or none stated)."""
    if t_meet - now <= limit:
        return False
    std = path.std_at(t_meet)
    return std is None or std > FAR_STD


def tracked_path(plan: Solution, now: float, dt: float, robot: RobotSnapshot, cmd: PlanCommand,
                 limits: RobotLimits, ahead: float = PATH_AHEAD, every: float = PATH_DT) -> RobotPath:  # fmt: skip
    """The robot's path if the plan is tracked as :meth:`MovingPlanner.chase` tracks it: this tick the command
    just made, each later tick the plan's wheel speeds at the tick's middle, through the wheel limiter as the
    world applies them, on the tick's arc (the guard's future interventions are not foreseen). Sampled every
    ``every`` s (whole ticks) over ``ahead`` s from ``now``, each sample with the twist of the tick it begins;
    past the plan's end its wheel speeds are held, as the tracker holds them."""
    b, v_max, dv = limits.half_track, limits.v_max, limits.a_max * dt
    n, stride = math.ceil(ahead / dt - 1e-9), max(1, round(every / dt))
    tn = plan.t0 + np.linspace(0.0, plan.T, len(plan.X))
    mid = now + (np.arange(n) + 0.5) * dt
    wish_l, wish_r = np.interp(mid, tn, plan.X[:, 3]).tolist(), np.interp(mid, tn, plan.X[:, 4]).tolist()
    wish_l[0], wish_r[0] = cmd.wheel_left, cmd.wheel_right
    left, right = wheel_speeds(robot.v, robot.omega, b)
    x, y, h = robot.x, robot.y, robot.heading
    rows = []
    for j in range(n):  # plain floats: 50 ticks in well under a millisecond
        left, right = limit_wheels(wish_l[j], wish_r[j], left, right, v_max, dv)
        v, w = body_speeds(left, right, b)
        if j % stride == 0:
            rows.append((now + j * dt, x, y, h, v, w))
        x, y, h = advance_arc_scalar(x, y, h, v, w, dt)
    rows.append((now + n * dt, x, y, h, v, w))
    return RobotPath.of(*np.array(rows).T)
