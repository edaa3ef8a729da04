"""The ``moving`` planner (services/planner/moving): receding-horizon minimum-time capture, its fallback and its
progress rule, driven directly in the closed-loop simulator (no bus, no clock)."""

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from deploy.evaluation.closed_loop import FORECAST_HORIZON, PAPER_LIMITS, Leg, Scenario, perfect_forecast, run_episode
from deploy.optimum import optimum
from services.capture.controller import CaptureController
from services.common.capture_model import legs_path
from services.common.capture_set import CaptureSet
from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry
from services.planner import make_planner
from services.planner.moving import ocp as ocp_module
from services.planner.moving import planner as mp
from services.planner.moving.ocp import T_MAX, CaptureOCP, Solution, fit_legs, straight_guess
from services.planner.stages.command import command
from services.planner.types import RobotSnapshot

GEOMETRY = RobotGeometry()

# held-out shapes (issue 14): never tuned on
SHAPES = {
    "straight 0.125 m/s, robot beside it": Scenario((0.0, 0.6, 0.0), (0.0, 0.0, 0.0), (Leg(100.0, 0.125, 0.0),), 40.0),
    "robot ahead, parallel line 0.5 m off": Scenario((1.0, 0.5, 0.0), (0.0, 0.0, 0.0), (Leg(100.0, 0.1, 0.0),), 40.0),
    "robot ahead, parallel line 1 m off": Scenario(
        (1.5, -1.0, math.pi), (0.0, 0.0, 0.0), (Leg(100.0, 0.12, 0.0),), 40.0
    ),
    "circling object": Scenario(
        (0.0, 0.0, 0.0), (1.2, 0.0, math.pi / 2), (Leg(100.0, 0.12, math.radians(12.0)),), 40.0
    ),
}


def test_capture_set_is_the_controllers():
    """One source: the planner's graspable set has the capture service's numbers."""
    c = CaptureController(GEOMETRY)
    cs = CaptureSet.of(GEOMETRY)
    assert c.capture_set == cs
    assert (cs.keep_out_x, cs.object_min_x, cs.margin) == (c.kin.keep_out_x, c.select.object_min_x, c.select.margin)
    assert (cs.max_phi_error, cs.min_rel_speed) == (c.select.max_phi_error, c.select.min_rel_speed)


def test_legs_path_with_symbolic_legs_matches_the_scenario():
    """legs_path with the legs as parameters (the planner's form) is the scenario's own path, straight legs too."""
    legs = (Leg(3.0, 0.1, 0.0), Leg(4.0, 0.14, math.radians(15.0)), Leg(50.0, 0.08, math.radians(-7.0)))
    sc = Scenario((0, 0, 0), (0.5, -0.2, 1.0), legs)
    t0, s0 = sc._leg_starts()
    t, P = ca.SX.sym("t"), ca.SX.sym("P", 5, 3)
    o, o_dot = legs_path(t, list(t0), [(P[0, k], P[1, k], P[2, k]) for k in range(3)], [P[3, k] for k in range(3)],
                         [P[4, k] for k in range(3)])  # fmt: skip
    f = ca.Function("o", [t, P], [o, o_dot])
    values = np.vstack([s0.T, [leg.speed for leg in legs], [leg.turn_rate for leg in legs]])
    for when in (0.0, 1.7, 3.0, 5.2, 7.0, 12.0):
        pos, vel = (np.asarray(a).ravel() for a in f(when, values))
        xy, heading, speed, _ = sc.object_state(when)
        np.testing.assert_allclose(pos, xy[0], atol=1e-9)
        np.testing.assert_allclose(vel, speed[0] * np.array([np.cos(heading[0]), np.sin(heading[0])]), atol=1e-9)


def test_fit_legs_reproduces_a_constant_turn_forecast():
    sc = Scenario((0, 0, 0), (1.0, 0.5, 2.0), (Leg(100.0, 0.13, math.radians(9.0)),))
    path = ObjectPath.from_forecast(perfect_forecast(sc, 0.0, horizon=T_MAX + 1), T_MAX + 1)
    legs = fit_legs(path.at, 0.0)
    np.testing.assert_allclose(legs[3], 0.13, rtol=1e-3)
    np.testing.assert_allclose(legs[4], math.radians(9.0), rtol=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SHAPES))
def test_held_out_shapes_caught_near_the_optimum(name):
    """Each held-out shape is caught, within 25 % of the computed optimum and no later than `intercept`."""
    sc = SHAPES[name]
    ep = run_episode(make_planner("moving", PAPER_LIMITS, GEOMETRY), sc, GEOMETRY)
    base = run_episode(make_planner("intercept", PAPER_LIMITS, GEOMETRY), sc, GEOMETRY)
    best = optimum(sc, PAPER_LIMITS, GEOMETRY).time_s
    assert ep.captured and base.captured
    assert ep.capture_time <= 1.25 * best, (ep.capture_time, best)
    assert ep.capture_time <= base.capture_time + 0.05
    assert ep.min_gap > 0.0


def test_same_scenario_same_capture():
    """No clock is read: a solve spread over ticks runs the same iterations, so a scenario gives one result."""
    sc = SHAPES["straight 0.125 m/s, robot beside it"]
    a = run_episode(make_planner("moving", PAPER_LIMITS, GEOMETRY), sc, GEOMETRY, record=True)
    b = run_episode(make_planner("moving", PAPER_LIMITS, GEOMETRY), sc, GEOMETRY, record=True)
    assert a.captured and a.capture_time == b.capture_time and a.robot_path == b.robot_path


def _inputs(now=0.0, horizon=FORECAST_HORIZON):
    sc = SHAPES["robot ahead, parallel line 0.5 m off"]
    robot = RobotSnapshot(*sc.robot_pose, v=0.05, omega=0.1)
    return now, 0.05, robot, perfect_forecast(sc, now, horizon)


def test_failed_solves_fall_back_to_intercept(monkeypatch):
    """A solve that fails gives the intercept planner's command for that tick, exactly."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)

    def failing(t0, state, P, guess, lam=None, kind="warm", mu=None):
        planner.ocp.last_lam = None
        status = "Infeasible_Problem_Detected"
        return Solution(t0, 1.0, guess.X, guess.A, guess.q, ok=False, iterations=8, status=status, feasible=False)

    monkeypatch.setattr(planner.ocp, "solve", failing)
    reference = make_planner("intercept", PAPER_LIMITS, GEOMETRY)
    for k in range(3):
        args = _inputs(0.05 * k)
        assert planner.plan(*args) == reference.plan(*args)
    assert planner.plan_ is None and planner.failures == 3


def test_a_cold_solve_spread_over_calls_finishes_while_the_robot_turns_under_it():
    """Seed 1230 from its detection: the object 2.1 m behind, the fallback turning the robot while the first cold
    solve runs over several calls. Resumed at IPOPT's cold barrier each call, five cold solves were abandoned
    at 60 iterations in turn and the first plan came 2.45 s in; resumed at the barrier each had reached, the first
    plan comes within 0.5 s."""
    legs = (Leg(3.38, 0.0436, 0.409), Leg(4.04, 0.0566, -0.381), Leg(3.04, 0.0831, -0.432), Leg(60.0, 0.116, 0.02))
    sc = Scenario((0.0, 0.0, -1.34), (0.63, 2.05, 3.28), legs)
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    x, y, heading = sc.robot_pose
    v = omega = 0.0
    for k in range(10):
        now = 0.05 * k
        cmd = planner.plan(now, 0.05, RobotSnapshot(x, y, heading, v=v, omega=omega), perfect_forecast(sc, now))
        v, omega = cmd.v, cmd.omega
        x, y, heading = x + v * math.cos(heading) * 0.05, y + v * math.sin(heading) * 0.05, heading + omega * 0.05
    assert planner.plan_ is not None and planner.failures == 0
    assert planner.plan_.T < 12.0  # the earliest meeting: the optimum from here is 10.4 s


def _solution(t0, T):
    return Solution(t0, T, np.zeros((13, 5)), np.zeros((12, 2)), np.zeros(3), ok=True, iterations=5)


def test_progress_rule_drops_a_plan_that_slides_with_the_clock():
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    for k in range(100):  # the meeting stays 2 s ahead: it slides as fast as the clock
        planner._check_progress(0.05 * k, _solution(0.05 * k, 2.0))
    assert planner.replaced == 1 and planner._side == -1.0
    steady = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    for k in range(100):  # the meeting holds at t = 5.5 s
        steady._check_progress(0.05 * k, _solution(0.05 * k, 5.5 - 0.05 * k))
    far = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    for k in range(100):  # a far meeting that slides: the forecast's doing, not a stall
        far._check_progress(0.05 * k, _solution(0.05 * k, 10.0))
    assert steady.replaced == 0 and far.replaced == 0


def test_object_near_but_not_taken_backs_the_robot_off():
    """An object beside the base for longer than a capture takes: the robot backs away, then re-plans."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    sc = Scenario((0.0, 0.0, 0.0), (0.0, 0.3, 0.0), (Leg(100.0, 0.011, 0.0),))  # creeping along the robot's side
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)
    n = round((mp.NEAR_STALL + 0.2) / 0.05)
    stalls, backing = [], []
    for k in range(n):
        cmd = planner.plan(0.05 * k, 0.05, robot, perfect_forecast(sc, 0.05 * k))
        stalls.append(planner._stalled_at)
        if planner._backing:
            backing.append(cmd.v)
    assert max(stalls) > 0.0
    assert len(backing) >= 2 and max(backing) <= 0.0 and min(backing) < 0.0


@pytest.mark.parametrize("loss, stalls", [(0.5, True), (mp.NEAR_LOST + 0.5, False)])
def test_the_stall_clock_goes_on_through_a_short_loss_of_the_track(loss, stalls):
    """The object beside the base, its track lost for ``loss`` s 1 s in: a short loss leaves the clock running
    (seed 1266 stayed within reach 7.2 s, the clock restarted by a 0.6 s loss), a long one restarts it."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    sc = Scenario((0.0, 0.0, 0.0), (0.0, 0.3, 0.0), (Leg(100.0, 0.011, 0.0),))
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(round((mp.NEAR_STALL + loss + 0.1) / 0.05)):
        now = 0.05 * k
        lost = 1.0 <= now < 1.0 + loss
        planner.plan(now, 0.05, robot, None if lost else perfect_forecast(sc, now))
    assert (planner._stalled_at > 0.0) == stalls


def test_a_back_off_ends_once_the_object_is_out_of_reach():
    """After a stall the robot backs off until the object is BACK_OFF_CLEAR beyond the arm's reach, at most
    BACK_OFF_MAX s, then the intercept planner drives (HAND_OVER)."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    sc = Scenario((0.0, 0.0, 0.0), (0.3, 0.0, np.pi), (Leg(100.0, 0.0, 0.0),))  # still, just ahead of the gripper
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)
    planner._stall(0.0)
    assert planner._backing
    for k in range(5):
        cmd = planner.plan(0.05 * k, 0.05, robot, perfect_forecast(sc, 0.05 * k))
        assert planner._backing and cmd.v < 0.0
    far = replace(robot, x=-(GEOMETRY.reach_max + mp.BACK_OFF_CLEAR))  # the robot backed clear
    planner.plan(0.3, 0.05, far, perfect_forecast(sc, 0.3))
    assert not planner._backing and planner._hand_over_until == pytest.approx(0.3 + mp.HAND_OVER)
    planner._stall(1.0)
    planner.plan(1.0 + mp.BACK_OFF_MAX, 0.05, robot, perfect_forecast(sc, 1.0 + mp.BACK_OFF_MAX))
    assert not planner._backing  # never clear, but not for longer than BACK_OFF_MAX


def test_a_back_off_moves_away_from_an_object_behind_the_axle():
    """An object behind the base is backed off from forward: reversing drove into it, the guard held the robot
    to a creep and the object stayed within reach (held-out seed 1511, a 6.4 s stall)."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    sc = Scenario((0.0, 0.0, 0.0), (-0.3, 0.05, 0.0), (Leg(100.0, 0.0, 0.0),))  # still, behind the base
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)
    planner._stall(0.0)
    speeds = []
    for k in range(10):
        cmd = planner.plan(0.05 * k, 0.05, robot, perfect_forecast(sc, 0.05 * k))
        speeds.append(cmd.v)
        robot = replace(robot, v=cmd.v, x=robot.x + cmd.v * 0.05)
    assert planner._backing and min(speeds) > 0.0
    assert speeds[-1] == pytest.approx(PAPER_LIMITS.a_max * 0.05 * 10)  # full acceleration forward


@pytest.mark.parametrize(
    "to_meeting, v, horizon",
    [(0.4, 0.0, 0.5), (0.4, 0.15, 1.1), (1.5, 0.05, 1.6), (5.0, 0.2, 2.0), (-0.2, 0.0, 0.1)],
)
def test_the_guard_looks_to_the_meeting_but_no_less_than_the_robot_brakes_in(to_meeting, v, horizon):
    """The plan's command is guarded up to its meeting (the gripper takes the object there; held for the whole
    horizon it ran the base into the object after the grasp, and the guard braked 20-40 % of the end game's
    ticks), never less than braking to a stop needs (v / a_max), never more than GUARD_HORIZON."""
    assert mp._guard_horizon(to_meeting, v, PAPER_LIMITS) == pytest.approx(horizon, abs=1e-9)


def test_the_guard_checks_only_its_horizon():
    """A wish that meets a standing object 1.5 s ahead passes a 1 s horizon and is replaced over 2 s."""
    from services.planner.stages.clearance import guard

    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.2, 0.0)
    obj = np.array([0.17 + 0.03 + 0.05 + 0.2 * 1.5, 0.0])  # base front + object half + clearance + 1.5 s at 0.2

    def at(times):
        return np.tile(obj, (len(times), 1))

    assert guard(0.2, 0.0, robot, PAPER_LIMITS, GEOMETRY, at, horizon=1.0) == (0.2, 0.0)
    assert guard(0.2, 0.0, robot, PAPER_LIMITS, GEOMETRY, at) != (0.2, 0.0)


def test_the_published_path_is_the_plan_tracked_through_the_wheel_limiter():
    """A plan that speeds up straight from rest: the path the command carries starts at the robot, every 0.1 s
    over 2.5 s, accelerates at a_max (the limiter) to the plan's speed and lies where that drive takes it."""
    lim, dt, vm = PAPER_LIMITS, 0.05, 0.18
    X = np.zeros((13, 5))
    X[:, 0] = np.linspace(0.0, 1.0, 13)  # positions are not used: the path follows the plan's wheel speeds
    X[1:, 3:5] = vm
    plan = Solution(t0=3.0, T=6.0, X=X, A=np.zeros((12, 2)), q=np.zeros(3), ok=True, iterations=0)
    robot = RobotSnapshot(x=1.0, y=2.0, heading=math.pi / 2, v=0.0, omega=0.0)
    cmd = command("straight", vm, 0.0, robot, lim, dt)
    path = mp.tracked_path(plan, 3.0, dt, robot, cmd, lim)
    np.testing.assert_allclose(path.t, 3.0 + 0.1 * np.arange(26), atol=1e-9)
    assert (path.x[0], path.y[0], path.v[0]) == (1.0, 2.0, pytest.approx(lim.a_max * dt))
    assert np.all(np.diff(path.v) <= 2 * lim.a_max * dt + 1e-9) and path.v[-1] == pytest.approx(vm)
    ticks = np.arange(1, 51) * dt
    d = float(np.sum(np.minimum(lim.a_max * ticks, vm) * dt))  # each tick at its limited speed
    assert path.y[-1] - 2.0 == pytest.approx(d, abs=1e-6) and path.x[-1] == pytest.approx(1.0, abs=1e-9)
    assert float(path.poses(6.0)[1]) > path.y[-1]  # past its end it drives on at its last speed


@pytest.mark.parametrize("v, omega", [(0.19, 0.12), (-0.19, 0.12)])
def test_a_wheel_speed_past_the_limit_is_solved_from_the_limit(v, omega):
    """A measured twist whose outer wheel runs past v_max (a push: 0.204 m/s seen in the paper run) crossed the
    first node's bounds and IPOPT raised on every warm solve."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    sc = SHAPES["robot ahead, parallel line 0.5 m off"]
    for k in range(12):  # cold starts, resumed ones, then warm re-solves of the plan
        now = 0.05 * k
        speed, turn = (0.05, 0.0) if k < 10 else (v, omega)
        cmd = planner.plan(now, 0.05, RobotSnapshot(*sc.robot_pose, v=speed, omega=turn), perfect_forecast(sc, now))
        assert abs(cmd.v) <= PAPER_LIMITS.v_max + 1e-9
    assert planner.plan_ is not None and planner.solves >= 3


def _unsure(args, std_per_s):
    """The inputs with a forecast whose position std grows by ``std_per_s`` m per second ahead (None: none)."""
    now, dt, robot, f = args
    std = None if std_per_s is None else std_per_s * (f.path_t - now)
    return now, dt, robot, replace(f, path_std=std)


FAR_TEST_HORIZON = mp.FAR_MEETING + 6.0  # s of forecast: the far meetings below are within it


@pytest.mark.parametrize(
    "std_per_s, T, fallback",
    [
        (0.1, mp.FAR_MEETING + 2.0, True),  # far, and the forecast unsure there: the intercept planner drives
        (0.003, mp.FAR_MEETING + 2.0, False),  # far, but the forecast certain of it (3 cm std): the plan drives
        (0.2, mp.FAR_MEETING - 2.0, False),  # near: the plan drives however unsure
        (0.0, mp.FAR_MEETING + 2.5, False),  # a certain forecast (the closed loop's): none too far within it ...
        (0.0, FAR_TEST_HORIZON + 2.0, True),  # ... but past its horizon the path is nobody's prediction
        (None, mp.FAR_MEETING + 2.0, True),  # a forecast stating no std: the meeting's time alone
        (None, mp.FAR_MEETING - 2.0, False),
    ],
)
def test_a_far_meeting_is_driven_to_by_the_intercept_planner(monkeypatch, std_per_s, T, fallback):
    """A plan meeting the object FAR_MEETING ahead where the forecast is unsure (FAR_STD, or no std stated) aims
    through a forecast that will change: the intercept planner's command, exactly; a near one drives the plan's
    wheel speeds."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    X = np.zeros((13, 5))
    X[:, 3:5] = 0.12  # the plan drives straight at 0.12 m/s

    def solved(t0, state, P, guess, lam=None, kind="warm", mu=None):
        planner.ocp.last_lam = None
        return Solution(t0, T, X, np.zeros((12, 2)), np.zeros(3), ok=True, iterations=5)

    monkeypatch.setattr(planner.ocp, "solve", solved)
    reference = make_planner("intercept", PAPER_LIMITS, GEOMETRY)
    args = _unsure(_inputs(0.0, FAR_TEST_HORIZON), std_per_s)
    planner.plan(*args), reference.plan(*args)  # the first call solves; the plan drives from the next
    args = _unsure(_inputs(0.05, FAR_TEST_HORIZON), std_per_s)
    assert planner.plan_ is not None
    assert (planner.plan(*args) == reference.plan(*args)) is fallback


@pytest.mark.parametrize(
    "velocity, limit",
    [
        ((0.16, 0.0), mp.FAR_MEETING_RECEDING),  # straight away at 0.16 m/s: a tail chase closing at 0.04 m/s
        ((0.12, 0.0), mp.FAR_MEETING_RECEDING),  # away faster than RECEDING v_max (0.10 m/s)
        ((0.08, 0.0), mp.FAR_MEETING),  # away, slower than that: the robot closes at 0.12 m/s or more
        ((0.0, 0.16), mp.FAR_MEETING),  # across the line of sight
        ((-0.16, 0.0), mp.FAR_MEETING),  # towards the robot
        ((0.16 * math.cos(1.2), 0.16 * math.sin(1.2)), mp.FAR_MEETING),  # 69 deg off: 0.058 m/s away
    ],
)
def test_the_far_limit_is_shorter_behind_a_receding_object(velocity, limit):
    """The meeting time behind an object moving away moves seconds with each cm/s of its forecast speed (the
    closing speed is v_max less the object's), so there the plan is trusted only FAR_MEETING_RECEDING ahead."""
    t = np.arange(0.0, 3.0, 0.1)
    xy = np.array([1.0, 0.5]) + np.outer(t, velocity)
    path = ObjectPath(t=t, xy=xy, heading=np.full(len(t), math.atan2(velocity[1], velocity[0])),
                      speed=float(np.hypot(*velocity)), turn_rate=0.0)  # fmt: skip
    robot = RobotSnapshot(x=0.0, y=0.5, heading=0.3, v=0.1, omega=0.0)  # the object 1 m ahead along +x
    assert mp.far_limit(0.0, robot, path, PAPER_LIMITS) == limit
    assert mp.FAR_MEETING_RECEDING < mp.FAR_MEETING


@pytest.mark.parametrize("challenge", [True, False])
def test_a_far_plan_is_challenged_by_a_cold_start_at_the_fallbacks_meeting(monkeypatch, challenge):
    """Warm re-solves stay in their basin (seed 903: a plan 10 s past the intercept planner's meeting for 20 s):
    a cold start at the fallback's meeting, when that is CHALLENGE_MARGIN earlier, replaces the plan if it
    finishes earlier; at most once per CHALLENGE_EVERY."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    far_meeting, colds = 25.0, []

    def solve(t0, state, P, guess, lam=None, kind="warm", mu=None):  # every solve converges in its guess's basin
        planner.ocp.last_lam = None
        if kind == "cold":
            colds.append(t0)
        return Solution(t0, guess.T, guess.X, guess.A, guess.q, ok=True, iterations=5)

    monkeypatch.setattr(planner.ocp, "solve", solve)
    if not challenge:
        monkeypatch.setattr(mp, "CHALLENGE_MARGIN", math.inf)
    planner.plan_, planner._plan_lam = _solution(0.0, far_meeting), None
    for k in range(1, 41):  # 2 s: the far plan lets the intercept planner drive, its meeting the hint
        planner.plan(*_inputs(0.05 * k))
    meet = planner.plan_.t0 + planner.plan_.T
    if challenge:
        assert meet < far_meeting - mp.CHALLENGE_MARGIN and planner._hint == pytest.approx(meet, abs=1.0)
        assert len(colds) == 1  # the near plan is kept: no second challenge while it is the earlier
    else:
        assert meet == pytest.approx(far_meeting) and colds == []


def test_a_plan_no_solve_renews_is_dropped_for_cold_starts_after_plan_stale(monkeypatch):
    """Seed 1123: every re-solve from a far plan failed, and the plan, its meeting 26 s ahead, blocked the cold
    starts until its time ran out. Once not renewed for PLAN_STALE it is not warm-started from any more."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    colds = []

    def solve(t0, state, P, guess, lam=None, kind="warm", mu=None):
        planner.ocp.last_lam = None
        if kind == "cold":
            colds.append(t0)
            return Solution(t0, guess.T, guess.X, guess.A, guess.q, ok=True, iterations=5)
        status = "Infeasible_Problem_Detected"  # every re-solve from the plan fails
        return Solution(t0, guess.T, guess.X, guess.A, guess.q, ok=False, iterations=8, status=status)

    monkeypatch.setattr(planner.ocp, "solve", solve)
    monkeypatch.setattr(mp, "CHALLENGE_MARGIN", math.inf)  # this test is about the stale plan alone
    planner.plan_, planner._plan_lam = _solution(0.0, 25.0), None
    for k in range(1, 31):
        planner.plan(*_inputs(0.05 * k))
    assert colds and min(colds) >= mp.PLAN_STALE - 1e-9  # not before the plan went stale
    assert planner.plan_.t0 >= mp.PLAN_STALE - 1e-9 and planner.plan_.T < 25.0 - mp.PLAN_STALE


def _loop_problem(turns: float = 1.0):
    """The OCP, the inputs of a robot at rest with the object behind it, and a guess that drives to the meeting
    turning ``turns`` times round on the way (a warm re-solve from the search's spin kept such plans)."""
    ocp = CaptureOCP(PAPER_LIMITS, CaptureSet.of(GEOMETRY), 0.05, max_iter=200)
    sc = SHAPES["robot ahead, parallel line 0.5 m off"]
    path = ObjectPath.from_forecast(perfect_forecast(sc, 0.0), 20.0)
    legs = fit_legs(path.at, 0.0).ravel(order="F")
    state = np.r_[sc.robot_pose, 0.0, 0.0]
    guess = straight_guess(0.0, state, lambda t: path.at(t)[0], 6.0, ocp.n, PAPER_LIMITS, short=True)
    looped = replace(guess, X=guess.X.copy())
    looped.X[:, 2] += np.linspace(0.0, turns * 2 * np.pi, len(looped.X))
    return ocp, sc, state, legs, guess, looped


def test_the_plans_heading_stays_within_turn_span(monkeypatch):
    """Unbounded, a guess turning twice round converges to a plan with a loop in it (a local minimum: 9.2 s
    where the way without the loop takes 5.0); with TURN_SPAN the same guess gives a plan within the span."""
    ocp, _, state, legs, _, looped = _loop_problem(turns=2.0)
    monkeypatch.setattr(ocp_module, "TURN_SPAN", np.inf)
    free = ocp.solve(0.0, state, legs, looped, kind="cold")
    assert free.ok and np.max(np.abs(free.X[:, 2] - state[2])) > 2 * np.pi
    monkeypatch.undo()
    bounded = ocp.solve(0.0, state, legs, looped, kind="cold")
    assert bounded.ok and np.all(np.abs(bounded.X[:, 2] - state[2]) <= ocp_module.TURN_SPAN + 1e-6)
    assert bounded.T < free.T - 2.0


def test_a_plan_the_long_way_round_is_replaced_by_the_short_way():
    """A plan turning more than pi one way is challenged by a cold start turning the short way, which replaces
    it when it meets earlier (here by more than half a second)."""
    ocp, sc, state, legs, guess, looped = _loop_problem()
    long_way = ocp.solve(0.0, state, legs, looped, kind="cold")
    short = ocp.solve(0.0, state, legs, guess, kind="cold")
    assert np.max(np.abs(long_way.X[:, 2] - state[2])) > np.pi and short.T < long_way.T - 0.5
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    planner.plan_, planner._plan_lam = long_way, None
    robot = RobotSnapshot(*sc.robot_pose, v=0.0, omega=0.0)
    for _k in range(8):  # the challenge is queued at the first call and solved cold over the next few
        planner.plan(0.0, 0.05, robot, perfect_forecast(sc, 0.0))
        if planner.plan_ is not long_way:
            break
    plan = planner.plan_
    assert plan is not long_way and np.max(np.abs(plan.X[:, 2] - state[2])) <= np.pi
    assert plan.T < long_way.T - 0.5


def _planner_with_meetings(history):
    """A moving planner whose plans, renewed at each (now, meeting) of ``history``, met the object then."""
    planner = make_planner("moving", PAPER_LIMITS, GEOMETRY)
    for now, t_meet in history:
        planner.plan_ = _solution(now, t_meet - now)
        planner._history.append((now, t_meet))
    return planner


def test_a_steady_meeting_within_the_capture_time_is_a_capture_not_a_stall():
    ticks = [0.05 * k for k in range(40)]  # 2 s of renewals, the last at 1.95 s
    steady = _planner_with_meetings([(t, 2.5) for t in ticks])
    assert steady._capturing(1.95)
    slides = _planner_with_meetings([(t, 2.3 + 0.5 * t) for t in ticks])  # later by 0.25 s in the last 0.5 s
    assert not slides._capturing(1.95)
    far = _planner_with_meetings([(t, 4.0) for t in ticks])  # 2 s ahead: not yet the capture
    assert not far._capturing(1.95)
    new = _planner_with_meetings([(1.8, 2.5), (1.95, 2.5)])  # no plan of half a second ago to compare with
    assert not new._capturing(1.95)
    passed = _planner_with_meetings([(t, 1.9) for t in ticks])  # the meeting is behind: it did not happen
    assert not passed._capturing(1.95)


def test_a_robot_turning_to_an_object_found_within_reach_behind_it_is_not_stalled():
    """Seed 1211 from its detection, the forecast perfect: the object within reach behind the spinning robot
    from the start, turned to for 2 s, met 3.3 s in. The stall clock ran out 0.33 s before that meeting, and the
    back-off made it a capture 11.9 s in."""
    sc = Scenario((0.0, 0.0, -3.083), (0.382, 0.187, -3.400), (Leg(5.68, 0.0812, -0.426), Leg(60.0, 0.141, 0.22)),
                  robot_twist=(0.0, 1.333))  # fmt: skip
    ep = run_episode(make_planner("moving", PAPER_LIMITS, GEOMETRY), sc, GEOMETRY, PAPER_LIMITS)
    assert ep.captured and ep.capture_time < mp.NEAR_STALL + 1.0 and ep.min_gap > 0.05
