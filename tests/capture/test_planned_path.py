"""The capture controller with the planner's robot path, and the wrist-chatter rule (issue 14)."""

import itertools
import math

import numpy as np
import pytest

from services.capture import CaptureController
from services.capture.grasp import relative_path, select_grasp
from services.common.forecast import TargetForecast
from services.common.geometry import RobotGeometry, RobotLimits
from services.common.planar import advance_arc, base_to_world, world_to_base
from services.common.robot_path import PATH_MAX_AGE, RobotPath

from .scripted import TICK, ScriptedRun, phases

G = RobotGeometry()
LIMITS = RobotLimits.of(G, v_max=0.2, a_max=0.15)  # the scenario defaults
POSE = (1.0, -0.5, math.radians(40.0))


def accelerating(t0: float = 0.0, seconds: float = 12.0, dt: float = 0.1) -> RobotPath:
    """From rest at POSE, straight ahead at a_max up to v_max (what a moving plan does at its start)."""
    t = t0 + np.arange(0.0, seconds, dt)
    s, a, vm = t - t0, LIMITS.a_max, LIMITS.v_max
    v = np.minimum(a * s, vm)
    d = np.where(s < vm / a, 0.5 * a * s**2, 0.5 * vm**2 / a + vm * (s - vm / a))
    c, sn = math.cos(POSE[2]), math.sin(POSE[2])
    return RobotPath.of(t, POSE[0] + c * d, POSE[1] + sn * d, np.full(t.size, POSE[2]), v, np.zeros(t.size))


def crossing_state(x_ahead: float, y_left: float) -> np.ndarray:
    """An object ``(x_ahead, y_left)`` in the base frame at POSE, crossing to the robot's right at 0.16 m/s."""
    return np.array([*base_to_world(np.array([x_ahead, y_left]), *POSE), POSE[2] - math.pi / 2, 0.16, 0.0])


def forecast(state: np.ndarray, t: float = 0.0) -> TargetForecast:
    path_t = t + np.arange(0.0, 3.0, 0.1)
    px, py, _ = advance_arc(*state, path_t - t)
    return TargetForecast.from_state("tracking", state, t, path_t, np.stack([px, py], axis=-1))


def grasp_error(plan, state: np.ndarray, truth: RobotPath) -> float:
    """How far from the plan's grasp point the object really is, relative to the real robot, at the planned
    arrival."""
    robot = [float(a) for a in truth.poses(plan.arrival_t)]
    obj = np.array(advance_arc(*state, plan.arrival_t)[:2])
    return float(np.hypot(*(world_to_base(obj, *robot) - plan.point)))


def test_an_accelerating_planned_path_gives_the_right_grasp_time_where_constant_twist_is_late():
    ctl, truth = CaptureController(G), accelerating()
    state = crossing_state(0.42, 0.35)  # nearer (0.25 m) the early grasp's swing would sweep a finger through it
    target = forecast(state)
    planned = relative_path(0.0, POSE, 0.0, 0.0, target, 2.0, 0.02, truth)
    twist = relative_path(0.0, POSE, 0.0, 0.0, target, 2.0, 0.02, None)  # at rest now: stays, it assumes
    with_path, at_twist = (select_grasp(r, ctl.kin, np.zeros(3), ctl.select) for r in (planned, twist))
    assert grasp_error(with_path, state, truth) < 0.005  # the object is where the gripper waits, when it waits
    assert grasp_error(at_twist, state, truth) > 0.05
    assert at_twist.arrival_t - with_path.arrival_t > 0.3  # constant twist chose a grasp point too late


def test_a_stale_plan_falls_back_to_the_constant_twist():
    target = forecast(crossing_state(0.42, 0.25), t=1.0)
    stale = accelerating(t0=1.0 - PATH_MAX_AGE - 0.01)
    a = relative_path(1.0, POSE, 0.1, 0.05, target, 2.0, 0.02, stale)
    b = relative_path(1.0, POSE, 0.1, 0.05, target, 2.0, 0.02, None)
    np.testing.assert_array_equal(a.xy, b.xy)
    fresh = relative_path(1.0, POSE, 0.1, 0.05, target, 2.0, 0.02, accelerating(t0=1.0 - TICK))
    assert not np.allclose(fresh.xy, b.xy)


def test_the_robot_accelerating_along_its_plan_catches_on_target_timed_from_the_first_reach():
    def run(give_path: bool) -> tuple[ScriptedRun, list]:
        state = crossing_state(0.6, 0.4)
        r = ScriptedRun(robot_pose=POSE, object_pose=tuple(state[:3]), legs=[(math.inf, 0.16, 0.0)],
                        robot_path=accelerating(), give_path=give_path)  # fmt: skip
        return r, r.run(4.0)

    (told, told_records), (blind, blind_records) = run(True), run(False)
    for r, records in ((told, told_records), (blind, blind_records)):  # re-planned every tick, both get there
        assert phases(records)[-2:] == ["grasp", "holding"]
        assert r.contact[0][1] <= 0.02 and r.contact[0][2] <= 0.02
    # but the grasp time chosen at the first reach is the real one only with the path
    first_told, first_blind = (next(r.cmd for r in x if r.cmd.phase == "reach") for x in (told_records, blind_records))
    assert abs(first_told.arrival_t - told.contact[0][0]) <= 0.1
    assert first_blind.arrival_t - blind.contact[0][0] > 0.5


def test_a_noisy_small_relative_velocity_does_not_flip_the_wrist():
    """The robot beside the object: 0.04 m/s relative, its direction off by +-25 deg alternately each tick."""
    ctl = CaptureController(G)
    q = np.zeros(3)
    wrist, wish, points = [], [], set()
    base = np.array([0.5, 0.05])  # ahead of the gripper, drifting in along -x at 0.04 m/s
    for k in range(30):
        t = k * TICK
        heading = POSE[2] + math.pi + (1 if k % 2 else -1) * math.radians(25.0)
        xy = base_to_world(base - np.array([0.04 * t, 0.0]), *POSE)
        cmd = ctl.step(t, POSE, 0.0, 0.0, forecast(np.array([*xy, heading, 0.04, 0.0]), t), arm_joints=q)
        q = q + np.clip(np.array(cmd.joints) - q, -G.arm_joint_speed * TICK, G.arm_joint_speed * TICK)
        if cmd.phase == "reach":
            points.add(tuple(np.round(ctl.plan.point, 9)))
            wrist.append(sum(cmd.joints))
            wish.append(heading + math.pi - POSE[2])  # against the motion, in the base frame
    assert len(wrist) > 20
    wish_jumps = [abs(math.remainder(b - a, math.tau)) for a, b in itertools.pairwise(wish)]
    jumps = [abs(math.remainder(b - a, math.tau)) for a, b in itertools.pairwise(wrist[1:])]
    assert min(wish_jumps) == pytest.approx(math.radians(50.0))
    # averaged over the arm's slack, never more than halfway a tick: no reversal, a fifth of the wish's travel
    assert max(jumps) < math.radians(25.0), f"the wrist jumped {math.degrees(max(jumps)):.1f} deg in a tick"
    assert sum(jumps) < 0.2 * sum(wish_jumps)
    assert len(points) == 1  # the object at the finger tips from the start: the grasp point stays
