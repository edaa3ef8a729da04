"""The gripper's way to a new pose keeps the palm and fingers off the object (services/capture/sweep.py)."""

import numpy as np
import pytest

from services.capture import CaptureController
from services.capture import grasp as grasp_module
from services.capture.arm_kinematics import READY, ArmKinematics
from services.capture.grasp import relative_path, select_grasp
from services.capture.sweep import gripper_gap, move_clear
from services.common.geometry import RobotGeometry
from services.common.planar import base_to_world

from .test_planned_path import POSE, accelerating, crossing_state, forecast

G = RobotGeometry()
KIN = ArmKinematics(G)
TAU = np.array([0.0, 10.0])


def off(along: float, left: float) -> np.ndarray:
    """A base-frame point ``along`` ahead of and ``left`` of the grasp point at the ready pose."""
    return KIN.fk(READY)[0] + np.array([along, left])


def still(xy) -> np.ndarray:
    """An object standing at base-frame ``xy`` for the whole move."""
    return np.array([xy, xy], dtype=float)


def test_an_object_centred_between_the_open_fingers_has_their_clearance_each_side():
    gap = gripper_gap(KIN, READY, G.gripper_open, off(0.04, 0.0))  # eq. S2 at the fingers' inner faces
    assert gap == pytest.approx((G.gripper_open - G.object_size) / 2.0)
    assert gripper_gap(KIN, READY, G.gripper_open, off(0.04, 0.01)) == pytest.approx(gap - 0.01)


def test_a_swing_across_an_object_beside_the_fingers_is_not_clear():
    """The wrist turned 1 rad to the left: the left finger sweeps through an object 10.5 cm left of the axis."""
    beside = off(0.03, 0.105)  # clear of the fingers at the ready pose (1.2 cm), in the swing's way
    assert gripper_gap(KIN, READY, G.gripper_open, beside) > 0.01
    target = np.array([[0.0, 0.0, 1.0]])
    assert not move_clear(KIN, READY, target, G.gripper_open, TAU, still(beside))[0]
    assert move_clear(KIN, READY, target, G.gripper_open, TAU, still(off(0.5, 0.5)))[0]
    assert move_clear(KIN, READY, -target, G.gripper_open, TAU, still(beside))[0]  # turning away from it


def test_touching_already_a_move_may_back_off_but_not_press_in():
    touching = off(0.03, 0.065)  # its inscribed disc 2.8 cm into the left finger
    assert gripper_gap(KIN, READY, G.gripper_open, touching) < 0.0
    away, into = np.array([[0.0, 0.0, -0.4]]), np.array([[0.0, 0.0, 0.4]])
    assert move_clear(KIN, READY, away, G.gripper_open, TAU, still(touching))[0]
    assert not move_clear(KIN, READY, into, G.gripper_open, TAU, still(touching))[0]


def test_the_grasp_chosen_is_one_the_gripper_reaches_without_sweeping_the_object(monkeypatch):
    """Robot accelerating towards an object crossing 0.25 m to its left: the earliest grasp (0.56 s) swings the
    left finger through the object on the way; the one taken is later and its way is clear."""
    ctl = CaptureController(G)
    rel = relative_path(0.0, POSE, 0.0, 0.0, forecast(crossing_state(0.42, 0.25)), 2.0, 0.02, accelerating())
    plan = select_grasp(rel, ctl.kin, READY, ctl.select)
    assert move_clear(ctl.kin, READY, plan.joints[None, :], G.gripper_open, rel.tau, rel.xy)[0]
    monkeypatch.setattr(grasp_module, "move_clear", lambda kin, q, targets, *a: np.ones(len(targets), bool))
    unchecked = select_grasp(rel, ctl.kin, READY, ctl.select)
    assert unchecked.arrival_t < plan.arrival_t - 0.3
    assert not move_clear(ctl.kin, READY, unchecked.joints[None, :], G.gripper_open, rel.tau, rel.xy)[0]


@pytest.mark.parametrize("near", [True, False])
def test_idle_the_arm_returns_to_ready_only_where_the_way_back_is_clear(near):
    """The arm out at a reach pose, the object standing (no grasp: it does not move into the fingers) beside the
    way back: the arm stays; with the object far away it goes back to the ready pose."""
    ctl = CaptureController(G)
    q_out = np.array([0.0, 0.0, 1.0])
    xy = off(0.03, 0.105) if near else off(1.0, 1.0)
    target = forecast(np.array([*base_to_world(xy, *POSE), 0.0, 0.0, 0.0]))
    cmd = ctl.step(0.0, POSE, 0.0, 0.0, target, arm_joints=q_out)
    assert cmd.phase == "idle"
    np.testing.assert_allclose(cmd.joints, q_out if near else READY)
