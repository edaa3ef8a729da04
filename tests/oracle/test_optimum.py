"""The computed optimum (deploy/optimum.py) and the oracle bound below it: lower_bound <= optimum <= capture."""

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deploy.evaluation.closed_loop import DT, PAPER_LIMITS, Leg, Scenario, random_scenario, run_episode
from deploy.evaluation.oracle import lower_bound
from deploy.optimum import optimum, symbolic_graspable
from services.capture.controller import CaptureController
from services.capture.grasp import graspable
from services.common.geometry import RobotGeometry
from services.planner import make_planner

GEOMETRY = RobotGeometry()
B = PAPER_LIMITS.half_track
HAND = Scenario((0, 0, 0), (0.9, 0.0, 0.0), (Leg(100.0, 0.08, 0.0),), time_limit=20.0)


def _bound(scenario):
    t = np.arange(0.0, scenario.time_limit + DT / 2, DT)
    xy, heading, _, _ = scenario.object_state(t)
    return lower_bound(t, xy, heading, scenario.robot_pose, 0.0, PAPER_LIMITS, GEOMETRY)


def _run(ep):
    """An Episode's recorded trajectory in optimum()'s ``run`` form."""
    p = np.array([row[:6] for row in ep.robot_path])
    return {"t": p[:, 0], "pose": p[:, 1:4], "wheels": np.column_stack([p[:, 4] - p[:, 5] * B, p[:, 4] + p[:, 5] * B])}


def _symbolic_feasible(solver, bounds, r, u) -> bool:
    """Whether some joints meet the symbolic conditions for this r, u (a feasibility NLP from both elbows)."""
    for q0 in ([0.5, 1.5, 0.0], [-0.5, -1.5, 0.0], [0.0, 0.0, 0.0]):
        solver(x0=q0, p=np.r_[r, u], lbx=-GEOMETRY.joint_limit, ubx=GEOMETRY.joint_limit, **bounds)
        if solver.stats()["success"]:
            return True
    return False


def test_symbolic_graspable_agrees_with_graspable():
    controller = CaptureController(GEOMETRY)
    q, p = ca.SX.sym("q", 3), ca.SX.sym("p", 4)
    eq, ineq = symbolic_graspable(p[:2], p[2:], q, controller)
    g = ca.vertcat(eq, ineq)
    solver = ca.nlpsol("feas", "ipopt", {"x": q, "p": p, "f": 0, "g": g},
                       {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": 200})  # fmt: skip
    bounds = {"lbg": np.zeros(g.numel()), "ubg": np.r_[np.zeros(eq.numel()), np.full(ineq.numel(), np.inf)]}
    rng = np.random.default_rng(7)
    n = 60
    xy = np.column_stack([rng.uniform(0.15, 0.65, n), rng.uniform(-0.4, 0.4, n)])
    ang, speed = rng.uniform(-np.pi, np.pi, n), rng.uniform(0.0, 0.2, n)
    vel = speed[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    numeric = graspable(xy, vel, controller.kin, controller.select)
    # away from the numeric test's 1 deg grid: both tests on a slightly widened and narrowed arm must agree
    wide = graspable(xy, vel, controller.kin, _with_phi(controller.select, math.radians(1.5)))
    narrow = graspable(xy, vel, controller.kin, _with_phi(controller.select, math.radians(-1.5)))
    clear = wide == narrow
    assert clear.sum() >= 40 and 5 <= numeric.sum() <= 55  # both outcomes are sampled
    for i in np.flatnonzero(clear):
        assert _symbolic_feasible(solver, bounds, xy[i], vel[i]) == bool(numeric[i]), (xy[i], vel[i])


def _with_phi(select, delta):
    return replace(select, max_phi_error=select.max_phi_error + delta)


def test_hand_case_tail_capture():
    # issue 13: robot (0, 0, 0) at rest, object at (0.9, 0) moving straight away at 0.08 m/s
    ep = run_episode(make_planner("intercept", PAPER_LIMITS, GEOMETRY), HAND, GEOMETRY, record=True)
    res = optimum(HAND, PAPER_LIMITS, GEOMETRY, run=_run(ep))
    # gripper closing overlaps the object's entry (close_time 0 added): the graspable instant itself
    assert res.time_s == pytest.approx(4.8, abs=0.1)
    assert _bound(HAND) <= res.time_s <= ep.capture_time
    assert all(r.get("replay_s") is not None for r in res.starts)  # every start replays to a capture


def test_close_time_is_added():
    res = optimum(HAND, PAPER_LIMITS, GEOMETRY, close_time=0.25)
    assert res.time_s == pytest.approx(4.8 + 0.25, abs=0.1) and res.close_time == 0.25


@pytest.mark.parametrize(
    ("name", "scenario"),
    [
        ("tail", Scenario((0, 0, 0), (1.2, 0.3, 0.0), (Leg(100.0, 0.06, 0.0),), time_limit=30.0)),
        ("head-on", Scenario((0, 0, 0), (1.8, 0.0, math.pi), (Leg(100.0, 0.08, 0.0),), time_limit=30.0)),
        ("crossing", Scenario((0, 0, 0), (1.2, -0.8, math.pi / 2), (Leg(100.0, 0.08, 0.0),), time_limit=30.0)),
        ("behind", Scenario((0, 0, 0), (-1.0, 0.2, math.pi / 2), (Leg(100.0, 0.05, 0.0),), time_limit=30.0)),
    ],
)
def test_bound_below_optimum_below_planner(name, scenario):
    ep = run_episode(make_planner("intercept", PAPER_LIMITS, GEOMETRY), scenario, GEOMETRY, record=True)
    res = optimum(scenario, PAPER_LIMITS, GEOMETRY, run=_run(ep) if ep.captured else None)
    bound = _bound(scenario)
    assert res.time_s is not None and bound is not None
    assert bound <= res.time_s, name
    if ep.captured:
        assert res.time_s <= ep.capture_time, name


def test_head_on_bound_closed_form():
    # object coming straight at the robot from 1.8 m at 0.08 m/s: |c(T)| - r = 1.8 - 0.05 - 0.08 T - r = S(T)
    scenario = Scenario((0, 0, 0), (1.8, 0.0, math.pi), (Leg(100.0, 0.08, 0.0),), time_limit=30.0)
    v, a, r = PAPER_LIMITS.v_max, PAPER_LIMITS.a_max, GEOMETRY.reach_max
    expected = (1.75 - r + v**2 / (2 * a)) / (v + 0.08)
    assert expected > v / a
    assert _bound(scenario) == pytest.approx(expected, abs=1e-3)


@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(min_value=0, max_value=10**6))
def test_bound_never_above_optimum(seed):
    scenario = random_scenario(seed)
    res = optimum(scenario, PAPER_LIMITS, GEOMETRY)
    bound = _bound(scenario)
    assert bound is not None
    if res.time_s is not None:
        assert bound <= res.time_s


def test_a_moving_start_is_kept_and_can_only_be_faster_for_the_way_it_moves():
    """``robot_twist``: the optimum starts at that twist, as the replay does. Already driving at v_max towards an
    object ahead, the robot meets it sooner than from rest; spinning away from it, later (it must stop the spin
    first). At rest the result is the one without the field."""
    ahead = Scenario((0, 0, 0), (1.5, 0.0, 0.0), (Leg(100.0, 0.0, 0.0),), time_limit=20.0)
    rest = optimum(ahead, PAPER_LIMITS, GEOMETRY).time_s
    assert optimum(replace(ahead, robot_twist=(0.0, 0.0)), PAPER_LIMITS, GEOMETRY).time_s == rest
    driving = optimum(replace(ahead, robot_twist=(PAPER_LIMITS.v_max, 0.0)), PAPER_LIMITS, GEOMETRY).time_s
    # the ramp from rest to v_max costs v_max / (2 a_max) of distance-time, which a driving start saves
    assert driving == pytest.approx(rest - PAPER_LIMITS.v_max / (2 * PAPER_LIMITS.a_max), abs=0.1)
    beside = Scenario((0, 0, 0), (0.0, -1.0, 0.0), (Leg(100.0, 0.0, 0.0),), time_limit=20.0)  # to the right
    spin = PAPER_LIMITS.v_max / PAPER_LIMITS.half_track  # full rate to the left, away from it
    beside_rest = optimum(beside, PAPER_LIMITS, GEOMETRY).time_s
    assert optimum(replace(beside, robot_twist=(0.0, spin)), PAPER_LIMITS, GEOMETRY).time_s > beside_rest
    ep = run_episode(make_planner("intercept", PAPER_LIMITS, GEOMETRY), replace(ahead, robot_twist=(0.2, 0.0)),
                     GEOMETRY, record=True)  # fmt: skip
    assert ep.robot_path[0][4] == pytest.approx(0.2, abs=PAPER_LIMITS.a_max * DT)  # the replay starts moving too
