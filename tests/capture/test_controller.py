"""The capture controller against a scripted object and a perfect estimate (see ``scripted.py``)."""

import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from services.capture import PHASES, CaptureController, CaptureParams
from services.common.forecast import CONFIRMED_STATUSES, TargetForecast
from services.common.geometry import RobotGeometry
from services.common.planar import base_to_world

from .scripted import TICK, ScriptedRun, phases

G = RobotGeometry()
D = math.radians
STRAIGHT = [(math.inf, 0.16, 0.0)]
POSE = (1.0, -0.5, D(40.0))  # an arbitrary robot pose, so the world->base transform is exercised


def crossing(pose=POSE, x_ahead=0.38, y_left=1.0, **kw) -> ScriptedRun:
    """An object crossing in front of the robot from its left to its right, ``x_ahead`` ahead of the axle."""
    start = base_to_world(np.array([x_ahead, y_left]), *pose)
    return ScriptedRun(robot_pose=pose, object_pose=(*start, pose[2] - math.pi / 2), legs=STRAIGHT, **kw)


def assert_contact_on_target(run: ScriptedRun, tol: float = 0.02) -> None:
    assert run.contact, "the fingers never closed on the object's width"
    _, real, predicted = run.contact[0]
    assert real <= tol, f"object {real * 100:.1f} cm from the grasp point when the fingers met it"
    assert predicted <= tol, f"object {predicted * 100:.1f} cm from the predicted grasp point"


def test_idle_without_target_keeps_ready_pose_and_open_gripper():
    cmd = CaptureController(G).step(0.0, POSE, 0.0, 0.0, None)
    assert (cmd.phase, cmd.attempts) == ("idle", 0)
    assert cmd.joints == (0.0, 0.0, 0.0)
    assert cmd.gripper == G.gripper_open
    assert set(PHASES) == {"idle", "reach", "grasp", "holding", "missed"}


def test_stationary_robot_catches_a_crossing_object():
    run = crossing()
    records = run.run(9.0)
    assert phases(records) == ["idle", "reach", "grasp", "holding"]
    assert records[-1].cmd.attempts == 1
    assert_contact_on_target(run)
    first_grasp = next(r for r in records if r.cmd.phase == "grasp")
    # the close starts ahead of the object's arrival by the fingers' travel time (within half a tick)
    ctl = CaptureController(G)
    assert first_grasp.cmd.arrival_t - first_grasp.t == pytest.approx(ctl.close_time, abs=0.5 * TICK + 0.01)
    reach = [r for r in records if r.cmd.phase == "reach"]
    assert all(r.cmd.gripper == G.gripper_open for r in reach)
    holding = [r for r in records if r.cmd.phase == "holding"]
    assert all(r.cmd.gripper < G.object_size for r in holding)  # squeezing
    # fingers point against the object's motion: +y of the base frame (it comes from the left)
    phi = sum(holding[-1].cmd.joints)
    assert abs(math.remainder(phi - math.pi / 2, 2 * math.pi)) < D(5.0)


def test_actuator_model_alone_suffices_and_a_short_dropout_keeps_holding():
    run = crossing(measured=False, hide=(5.6, 5.9))  # contact at about 5.3 s
    records = run.run(7.0)
    assert phases(records) == ["idle", "reach", "grasp", "holding"]
    assert_contact_on_target(run)


@pytest.mark.parametrize(
    ("v", "omega", "x_ahead"), [(0.1, 0.0, 0.92), (0.15, 0.05, 1.0), (0.2, 0.0, 1.42), (0.1, -0.1, 0.92)]
)
def test_moving_robot_catches_with_the_relative_path(v, omega, x_ahead):
    # placed so that the robot, driving on, meets the crossing object within about 5 s
    run = crossing(pose=(0.0, 0.0, 0.3), x_ahead=x_ahead, y_left=0.8, robot_v=v, robot_omega=omega)
    records = run.run(8.0)
    assert phases(records) == ["idle", "reach", "grasp", "holding"]
    assert_contact_on_target(run)


def test_object_passing_through_gives_missed_reopens_and_retries():
    run = crossing(sticky=False)
    records = run.run(12.0)
    seq = phases(records)
    assert seq[:4] == ["idle", "reach", "grasp", "missed"]
    assert seq[-1] == "idle"  # gone out of reach at last
    assert "holding" not in seq
    for prev, rec in itertools.pairwise(records):
        if rec.cmd.phase == "missed":
            assert rec.cmd.gripper == G.gripper_open
        if rec.cmd.phase == "reach" and prev.cmd.phase != "reach":
            assert rec.cmd.attempts == prev.cmd.attempts + 1
    assert records[-1].cmd.attempts == seq.count("reach")


def test_target_turning_out_of_reach_gives_missed_then_a_new_attempt():
    # the object heads for the workspace, turns away before arriving, loops round and comes back head-on
    legs = [
        (4.0, 0.16, 0.0),
        (1.0, 0.16, D(90.0)),
        (2.0, 0.16, 0.0),
        (1.0, 0.16, D(-90.0)),
        (0.5, 0.16, 0.0),
        (1.0, 0.16, D(-90.0)),
        (math.inf, 0.16, 0.0),
    ]
    run = ScriptedRun(robot_pose=(0.0, 0.0, 0.0), object_pose=(0.38, 1.0, -math.pi / 2), legs=legs)
    records = run.run(13.0)
    assert phases(records) == ["idle", "reach", "missed", "idle", "reach", "grasp", "holding"]
    assert records[-1].cmd.attempts == 2
    assert_contact_on_target(run)


@pytest.mark.parametrize("status", [None, "lost", "none", "tentative"])
def test_unusable_target_returns_to_idle_and_ready_pose(status):
    ctl = CaptureController(G)
    records = crossing().run(4.0, ctl)
    assert records[-1].cmd.phase == "reach"
    target = None if status is None else TargetForecast.from_state(status, (0.0, 0.0, 0.0, 0.1, 0.0), 0.0)
    cmd = ctl.step(4.05, POSE, 0.0, 0.0, target)
    assert cmd.phase == "idle"
    assert cmd.joints == (0.0, 0.0, 0.0)
    assert cmd.gripper == G.gripper_open
    assert cmd.grasp_xy is None


def _head_on_gripper_offset(tentative_near: float) -> float:
    """An object 0.62 m ahead and 4 cm to the right, coming straight at a robot that drives at it at 0.1 m/s
    (bench seed 3024, where it accelerated to that), its track tentative (a position, no velocity) for its
    first 0.4 s: how far the gripper's axis is from the object's line when the track is confirmed."""
    ctl = CaptureController(G, CaptureParams(tentative_near=tentative_near))
    v, lateral = 0.1, -0.04
    for k in range(9):
        t = k * TICK
        pose = (POSE[0] + v * t * math.cos(POSE[2]), POSE[1] + v * t * math.sin(POSE[2]), POSE[2])
        obj = base_to_world(np.array([0.62 - (0.12 + v) * t, lateral]), *pose)
        ctl.step(t, pose, v, 0.0, TargetForecast.from_state("tentative", (*obj, 0.0, 0.0, 0.0), t))
    grasp, phi = ctl.kin.fk(ctl._q_est)
    assert abs(phi) < D(30.0)  # the fingers still face the object's way in
    return abs(float(grasp[1]) - lateral)


def test_a_near_tentative_track_moves_the_gripper_onto_its_line():
    """TENTATIVE: a near object may reach the finger tips before its track is confirmed. The gripper moves onto
    its line while it is tentative; held at the ready pose, the right finger (2.5 cm of clearance) would meet
    the object's face."""
    clearance = 0.5 * (G.gripper_open - G.object_size)
    assert _head_on_gripper_offset(tentative_near=0.15) < 0.5 * clearance
    assert _head_on_gripper_offset(tentative_near=-1.0) > clearance  # off: the ready pose, 4 cm beside it


@pytest.mark.parametrize("lateral", [0.03, 0.0, -0.03])
def test_a_grasp_begun_on_a_tentative_track_is_chosen_afresh_once_confirmed(lateral):
    """TENTATIVE: the reach begun on a tentative track (a position, no velocity) aims where the object is now. An
    object crossing obliquely towards the robot then ran into the fingers while the confirmed track's grasp was
    held near the tentative one (fresh seed 2128: 0.58 m ahead, crossing at 0.12 m/s); chosen afresh, it is
    caught. (Held near it, all three miss.)"""
    start = base_to_world(np.array([0.6, lateral]), *POSE)
    run = ScriptedRun(robot_pose=POSE, object_pose=(*start, POSE[2] - D(135.0)), legs=[(math.inf, 0.124, 0.0)],
                      robot_v=0.08, tentative_until=0.4)  # fmt: skip
    records = run.run(4.0)
    assert records[4].cmd.phase == "reach"  # reaching while tentative (0.2 s)
    assert phases(records)[-2:] == ["grasp", "holding"]
    assert_contact_on_target(run)


def test_a_tentative_track_behind_a_spinning_base_does_not_move_the_arm():
    """TENTATIVE: with no velocity, a spin would sweep a tentative object behind the base round through the
    workspace; the arm stays (held-out seed 1511). A confirmed one there, at rest, is reached for."""

    def phase(status: str) -> str:
        ctl = CaptureController(G)
        behind = base_to_world(np.array([-0.36, -0.05]), *POSE)
        for k in range(4):
            cmd = ctl.step(k * TICK, POSE, 0.0, 1.33, TargetForecast.from_state(status, (*behind, 0, 0, 0), 0.0))
        return cmd.phase

    assert phase("tentative") == "idle"
    assert phase("tracking") == "reach"


def test_a_tentative_track_does_not_judge_a_hold():
    """TENTATIVE: once closed, a track begun again (tentative) is not read as the object leaving the gripper."""
    ctl = CaptureController(G)
    records = crossing().run(9.0, ctl)
    assert records[-1].cmd.phase == "holding"
    grasp, _ = ctl.kin.fk(ctl._q_est)
    beside = base_to_world(grasp + np.array([0.0, 0.08]), *POSE)  # 8 cm off: past miss_dist
    for k in range(1, 6):  # 0.25 s: within lost_grace
        cmd = ctl.step(9.0 + k * TICK, POSE, 0.0, 0.0, TargetForecast.from_state("tentative", (*beside, 0, 0, 0), 9.0))
        assert cmd.phase == "holding"


def test_no_robot_pose_yet_means_idle_even_with_a_good_estimate():
    run, ctl = crossing(), CaptureController(G)
    assert run.run(4.0, ctl)[-1].cmd.phase == "reach"
    good = run._forecast(4.05, run.object_state(4.05), held=False)
    cmd = ctl.step(4.05, None, 0.0, 0.0, good)
    assert (cmd.phase, cmd.joints) == ("idle", (0.0, 0.0, 0.0))


def test_lost_track_during_reach_then_found_again_retries():
    run = crossing(hide=(3.6, 3.9))
    seq = phases(run.run(9.0))
    assert seq == ["idle", "reach", "idle", "reach", "grasp", "holding"]


def test_reads_estimate_messages_through_the_shared_reader_and_is_deterministic():
    state = (*base_to_world(np.array([0.38, 0.5]), *POSE), POSE[2] - math.pi / 2, 0.16, 0.0)
    path_t = np.arange(0.0, 3.0, 0.1)
    path = np.stack(
        [state[0] + 0.16 * path_t * math.cos(state[2]), state[1] + 0.16 * path_t * math.sin(state[2])], axis=-1
    )
    forecast = TargetForecast.from_state("tracking", state, 0.0, path_t, path)
    message = SimpleNamespace(
        status="tracking",
        state=list(state),
        stamp=0.0,
        path_t=list(path_t),
        path_x=list(path[:, 0]),
        path_y=list(path[:, 1]),
    )
    read = TargetForecast.from_estimate(message, CONFIRMED_STATUSES)
    a, b, c = (CaptureController(G).step(0.0, POSE, 0.0, 0.0, t) for t in (forecast, read, forecast))
    assert a == b == c
    assert a.phase == "reach"
    # without a path the constant-turn model of the state gives the same place and time
    bare = CaptureController(G).step(0.0, POSE, 0.0, 0.0, TargetForecast.from_state("tracking", state, 0.0))
    assert bare.arrival_t == pytest.approx(a.arrival_t, abs=0.011)
    np.testing.assert_allclose(bare.grasp_xy, a.grasp_xy, atol=1e-3)


def _far_estimate(now: float) -> TargetForecast:
    """An object estimated 1 m ahead of POSE, moving away: nothing the arm could reach within its horizon."""
    xy = base_to_world(np.array([1.0, 0.0]), *POSE)
    return TargetForecast.from_state("tracking", (*xy, POSE[2], 0.05, 0.0), now)


def test_beam_break_between_the_open_fingers_closes_them_whatever_the_estimate_says():
    c = CaptureController(G)
    assert c.step(0.0, POSE, 0.1, 0.0, _far_estimate(0.0)).phase == "idle"
    cmd = c.step(TICK, POSE, 0.1, 0.0, _far_estimate(TICK), beam=True)
    assert (cmd.phase, cmd.attempts) == ("grasp", 1)
    assert cmd.gripper < G.object_size  # closing on it
    # while it stays in the fingers, an estimate that puts the object 1 m off is not a miss
    for k in range(2, 40):
        cmd = c.step(k * TICK, POSE, 0.1, 0.0, _far_estimate(k * TICK), gripper=G.object_size, beam=True)
        assert cmd.phase == "grasp"
    # the beam clear again and the estimate far away: missed, the fingers open
    for k in range(40, 60):
        cmd = c.step(k * TICK, POSE, 0.1, 0.0, _far_estimate(k * TICK), gripper=G.object_size)
    assert cmd.phase in ("missed", "idle") and cmd.gripper == G.gripper_open


def test_beam_is_ignored_while_the_fingers_are_closed():
    c = CaptureController(G)
    cmd = c.step(0.0, POSE, 0.0, 0.0, _far_estimate(0.0), gripper=0.03, beam=True)
    assert cmd.phase == "idle"  # fingers not open around anything: the reading cannot be an object entering


@pytest.mark.parametrize(
    ("name", "robot_v", "object_heading", "object_speed", "start"),
    [
        ("head-on, 0.36 m/s relative", 0.2, math.pi, 0.16, (1.6, 0.0)),  # each towards the other
        ("overtaking a slower object", 0.2, 0.0, 0.08, (0.6, 0.0)),  # the tail taken at 0.12 m/s
        ("oblique, 0.31 m/s relative", 0.2, -D(120.0), 0.16, (1.24, 0.42)),
    ],
)
def test_moving_meetings_up_to_0_36_m_s_relative_are_taken(name, robot_v, object_heading, object_speed, start):
    """Issue 14: the arm and gripper timed for a meeting with the robot still moving (the moving planner's)."""
    xy = base_to_world(np.array(start), *POSE)
    run = ScriptedRun(robot_pose=POSE, object_pose=(*xy, POSE[2] + object_heading),
                      legs=[(math.inf, object_speed, 0.0)], robot_v=robot_v)  # fmt: skip
    records = run.run(8.0)
    assert "grasp" in phases(records) and phases(records)[-1] == "holding", phases(records)
    assert_contact_on_target(run)
