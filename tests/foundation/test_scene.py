"""The 3D scene and the channel list (deploy/scene.py, deploy/channels.py): messages in, Foxglove dicts out."""

from __future__ import annotations

import json
import math

import jsonschema
import msgspec
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from deploy import scene
from deploy.channels import Channels
from deploy.foxglove_schemas import SCHEMAS
from deploy.scene import CHI2_2D_95, ESTIMATE, OBJECT, PLAN, ROBOT, SCENE_CHANNELS, TF, Scene, ellipse, entity
from messages import TOPICS, CameraFrame, Estimate, Plan, RobotState, decode
from services.common.geometry import RobotGeometry

from .wire_samples import PUBLISHER, valid

RUN = "r1"


def _msg(topic: str, **changes):
    body = valid(topic) | changes
    payload = msgspec.msgpack.encode(body)
    return f"capture/{RUN}/{body['source']}/{topic}", payload, decode(body["source"], topic, payload)


def _outputs(channels: Channels, topic: str, **changes) -> dict[str, dict]:
    key, payload, msg = _msg(topic, **changes)
    return {spec.topic: json.loads(data) for spec, _, data in channels.messages(key, payload, msg, 0)
            if spec.encoding == "json"}  # fmt: skip


def test_every_json_channel_message_validates_against_its_schema_and_the_scene_channels_appear():
    channels = Channels(RobotGeometry(), PUBLISHER)
    seen = {}
    for topic in TOPICS:
        key, payload, msg = _msg(topic)
        out = channels.messages(key, payload, msg, log_ns=0)
        assert out[0][0].topic == f"/{PUBLISHER[topic]}/{topic}/msgpack" and out[0][2] == payload  # raw, exact
        for spec, pub_ns, data in out[1:]:
            assert spec.encoding == "json" and pub_ns == round(msg.stamp * 1e9)
            jsonschema.validate(json.loads(data), json.loads(spec.schema))
            seen[spec.topic] = spec.schema_name
    assert {t: seen[t] for t in SCENE_CHANNELS} == {t: name for t, (name, _) in SCENE_CHANNELS.items()}
    assert seen["/world/camera/image"] == "foxglove.RawImage"


def test_the_schemas_reject_what_foxglove_would_not_read():
    bad_color = {"deletions": [], "entities": [entity("e", "world", 0.0, cubes=[{"pose": {}, "size": {}}])]}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad_color, SCHEMAS["foxglove.SceneUpdate"])
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"transforms": [{"parent_frame_id": "world"}]}, SCHEMAS["foxglove.FrameTransforms"])
    with pytest.raises(ValueError, match="unknown primitive kinds"):
        entity("e", "world", 0.0, boxes=[])


def test_a_strangers_message_moves_no_scene():
    channels = Channels(RobotGeometry(), PUBLISHER)
    key, payload, msg = _msg("truth", source="planner")
    topics = [spec.topic for spec, _, _ in channels.messages(key.replace("/world/", "/planner/"), payload, msg, 0)]
    assert topics == ["/planner/truth/msgpack", "/planner/truth"]


def test_the_frames_chain_world_base_camera_back_to_the_cameras_world_pose():
    """world -> base (robot_state) composed with base -> camera (the frame) is the frame's cam_pos / cam_rot."""
    world = Scene(RobotGeometry())
    x, y, h = 1.2, -0.4, 2.5
    cam_rot = Rotation.from_euler("zyx", [0.7, -0.3, 0.2]).as_matrix()
    frame = CameraFrame(**(valid("camera") | {"robot_pose": [x, y, h], "cam_pos": [1.1, -0.3, 0.45],
                                              "cam_rot": cam_rot.ravel().tolist()}))  # fmt: skip
    state = RobotState(**(valid("robot_state") | {"x": x, "y": y, "heading": h}))
    (_, tf_base), _ = world.update("robot_state", state)
    ((_, tf_cam),) = world.update("camera", frame)
    wb, bc = tf_base["transforms"][0], tf_cam["transforms"][0]
    assert (wb["parent_frame_id"], wb["child_frame_id"], bc["parent_frame_id"], bc["child_frame_id"]) == (
        "world", "base", "base", "camera")  # fmt: skip

    def rot(q):
        return Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()

    def vec(v):
        return np.array([v["x"], v["y"], v["z"]])

    r_wb, r_bc = rot(wb["rotation"]), rot(bc["rotation"])
    np.testing.assert_allclose(r_wb @ r_bc, cam_rot, atol=1e-5)
    np.testing.assert_allclose(vec(wb["translation"]) + r_wb @ vec(bc["translation"]), frame.cam_pos, atol=1e-5)


@pytest.mark.parametrize("seed", range(20))
def test_matrix_quat_is_the_rotation(seed):
    r = Rotation.random(random_state=seed)
    if seed == 0:
        r = Rotation.from_euler("x", math.pi)  # trace -1: the branch away from w
    q = scene.matrix_quat(r.as_matrix())
    np.testing.assert_allclose(Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix(), r.as_matrix(),
                               atol=1e-5)  # fmt: skip


def test_the_ellipse_is_the_95_percent_contour_of_the_position_covariance():
    cov = np.array([[0.04, 0.015], [0.015, 0.01]])
    points = ellipse((1.0, 2.0), cov)
    d = points - [1.0, 2.0]
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d), CHI2_2D_95, rtol=1e-9)
    assert np.allclose(ellipse((0.0, 0.0), np.zeros((2, 2))), 0.0)  # a collapsed covariance: a point


def test_the_estimate_is_drawn_with_its_ellipse_path_and_heading_and_deleted_without_a_track():
    channels = Channels(RobotGeometry(), PUBLISHER)
    cov = np.diag([0.04, 0.01, 0.1, 0.01, 0.01]).ravel().tolist()
    (drawn,) = _outputs(channels, "estimate", cov=cov)[ESTIMATE]["entities"]
    ring, path = drawn["lines"]
    assert ring["type"] == 1 and path["type"] == 0 and len(path["points"]) == 2
    semi = max(math.hypot(p["x"] - 1.0, p["y"] - 2.0) for p in ring["points"])
    assert semi == pytest.approx(math.sqrt(0.04 * CHI2_2D_95), abs=1e-5)
    assert drawn["arrows"][0]["pose"]["orientation"]["z"] == pytest.approx(math.sin(0.25), abs=1e-6)  # heading 0.5
    gone = _outputs(channels, "estimate", status="none", state=[], cov=[], path_t=[], path_x=[], path_y=[])
    assert gone[ESTIMATE] == {"deletions": [{"timestamp": scene.time_of(0.2), "type": 1, "id": ""}], "entities": []}


def test_the_plan_arc_starts_at_the_robot_and_the_intercept_is_marked():
    channels = Channels(RobotGeometry(), PUBLISHER)
    alone = _outputs(channels, "plan")[PLAN]["entities"][0]
    assert alone["lines"] == [] and alone["cylinders"] == []  # no robot seen yet, no intercept: nothing to draw
    _outputs(channels, "robot_state")  # x 0.1, y 0.2, heading 1.0
    (plan,) = _outputs(channels, "plan", intercept_x=1.5, intercept_y=0.5, heading_target=0.3)[PLAN]["entities"]
    arc, to_intercept = plan["lines"]
    start, end = arc["points"][0], arc["points"][-1]
    assert (start["x"], start["y"]) == pytest.approx((0.1, 0.2))
    chord = 0.1 * 2.0 * math.sin(0.2) / 0.2  # v t sinc(omega t / 2) with v 0.1, omega 0.2, over 2 s
    assert math.hypot(end["x"] - 0.1, end["y"] - 0.2) == pytest.approx(chord, abs=1e-5)
    assert (to_intercept["points"][1]["x"], to_intercept["points"][1]["y"]) == (1.5, 0.5)
    assert plan["cylinders"][0]["pose"]["position"]["x"] == 1.5 and plan["texts"][0]["text"] == "intercept: curve"


def test_the_planned_robot_path_is_drawn_when_the_plan_carries_one():
    channels = Channels(RobotGeometry(), PUBLISHER)
    _outputs(channels, "robot_state")
    path = {"path_t": [0.2, 0.3], "path_x": [0.1, 0.12], "path_y": [0.2, 0.21], "path_heading": [1.0, 1.0],
            "path_v": [0.1, 0.1], "path_omega": [0.0, 0.0]}  # fmt: skip
    (plan,) = _outputs(channels, "plan", **path)[PLAN]["entities"]
    drawn = plan["lines"][-1]["points"]
    assert [(p["x"], p["y"]) for p in drawn] == [(0.1, 0.2), (0.12, 0.21)]
    key, payload, msg = _msg("plan", **path)  # the recorded JSON with the path validates against its schema
    for spec, _, data in channels.messages(key, payload, msg, log_ns=0)[1:]:
        jsonschema.validate(json.loads(data), json.loads(spec.schema))


def test_the_robot_is_drawn_in_its_base_frame_with_its_arm_where_the_joints_put_it():
    g = RobotGeometry()
    out = _outputs(Channels(g, PUBLISHER), "robot_state", arm=[0.0, 0.0, 0.0], gripper=0.1)
    (robot,) = out[ROBOT]["entities"]
    assert robot["frame_id"] == "base" and robot["frame_locked"]
    (arm,) = robot["lines"]
    assert arm["points"][-1]["x"] == pytest.approx(g.grasp_offset) and arm["points"][-1]["z"] == g.arm_z
    fingers = robot["cubes"][1:]
    assert sorted(f["pose"]["position"]["y"] for f in fingers) == pytest.approx([-0.05, 0.05])
    truth = _outputs(Channels(g, PUBLISHER), "truth")[OBJECT]["entities"][0]["cubes"][0]
    assert truth["size"]["x"] == g.object_size and truth["pose"]["position"]["z"] == g.object_size / 2
    assert TF in out


def test_scene_ignores_topics_it_does_not_draw():
    world = Scene(RobotGeometry())
    assert world.update("clock", None) == []
    est = Estimate(**valid("estimate"))
    assert [c for c, _ in world.update("estimate", est)] == [ESTIMATE]
    assert world.update("plan", Plan(**valid("plan")))[0][0] == PLAN


def test_a_message_the_scene_cannot_draw_is_still_recorded(monkeypatch):
    channels = Channels(RobotGeometry(), PUBLISHER)

    def broken(topic, msg):
        raise ZeroDivisionError("a bug in the view")

    monkeypatch.setattr(channels.scene, "update", broken)
    key, payload, msg = _msg("estimate")
    assert [s.topic for s, _, _ in channels.messages(key, payload, msg, 0)] == [
        "/estimator/estimate/msgpack", "/estimator/estimate"]  # fmt: skip
    assert channels.undrawn == 1
