"""The run as a 3D scene: bus messages in, ``foxglove.SceneUpdate`` / ``foxglove.FrameTransforms`` dicts out.

Pure (no I/O, no clock): :class:`Scene` turns each decoded message into the scene channels' messages, so the
recording and the live view draw the same scene (deploy/channels.py feeds both). Frames (REP 103): ``world``
(x east, y north, z up) -> ``base`` (the robot's base frame: on the ground under the axle midpoint, x forward,
from ``robot_state``) -> ``camera`` (OpenCV optical axes x right, y down, z forward, as Foxglove's camera frames
and the RawImage's ``frame_id``, from each camera frame's ``cam_pos``/``cam_rot`` at its exposure pose).

Entities: the robot (base box, wheels, mast, arm links, fingers; in ``base``), the object (truth), the estimate
(position, heading and speed, the 95 % ellipse of its position covariance, its predicted path; coloured by
track status), the plan (intercept, capture heading, the line to it, the commanded arc ahead and the planned
robot path when the planner sends one; labelled with planner and mode). Timestamps are the messages' sim stamps,
so transforms and entities line up in time.
"""

from __future__ import annotations

import math

import numpy as np

from messages import CameraFrame, Estimate, Plan, RobotState, Truth
from services.capture.arm_kinematics import ArmKinematics
from services.common.geometry import RobotGeometry
from services.common.planar import advance_arc

WORLD, BASE, CAMERA = "world", "base", "camera"
TF = "/tf"
ROBOT, OBJECT, ESTIMATE, PLAN = "/scene/robot", "/scene/object", "/scene/estimate", "/scene/plan"
SCENE_UPDATE, FRAME_TRANSFORMS = "foxglove.SceneUpdate", "foxglove.FrameTransforms"

#: scene channel -> (its Foxglove schema name, the bus topics it is drawn from): the one list of them
SCENE_CHANNELS: dict[str, tuple[str, tuple[str, ...]]] = {
    TF: (FRAME_TRANSFORMS, ("robot_state", "camera")),
    ROBOT: (SCENE_UPDATE, ("robot_state",)),
    OBJECT: (SCENE_UPDATE, ("truth",)),
    ESTIMATE: (SCENE_UPDATE, ("estimate",)),
    PLAN: (SCENE_UPDATE, ("plan", "robot_state")),
}

CHI2_2D_95 = 5.991  # P(chi^2 with 2 dof <= 5.991) = 0.95: the ellipse holds the object 95 % of the time
ELLIPSE_POINTS = 36
ARC_AHEAD_S = 2.0  # the commanded (v, omega) is drawn as the arc it would drive over this long
STATUS_COLORS = {
    "tentative": (1.0, 0.85, 0.1, 0.9),
    "tracking": (0.1, 0.8, 0.2, 0.9),
    "coasting": (1.0, 0.5, 0.0, 0.9),
    "lost": (0.5, 0.5, 0.5, 0.7),
}
BODY, WHEEL, ARM, OBJECT_RGBA, PLAN_RGBA = (
    (0.3, 0.45, 0.7, 1.0),
    (0.15, 0.15, 0.15, 1.0),
    (0.85, 0.85, 0.9, 1.0),
    (0.9, 0.15, 0.15, 1.0),
    (0.2, 0.6, 1.0, 0.9),
)


# ---------------------------------------------------------------- Foxglove building blocks ---------------------


def time_of(stamp: float) -> dict:
    """Sim seconds as a Foxglove ``time`` (negative stamps clamp to 0: the type is unsigned)."""
    ns = max(0, round(stamp * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


DIGITS = 6  # decimals kept: micrometres and micro-radians, far below what a viewer shows; the rest of a float's
# 17 digits is noise that only makes the recording bigger (it does not compress)


def vec(x: float, y: float, z: float) -> dict:
    return {"x": round(float(x), DIGITS), "y": round(float(y), DIGITS), "z": round(float(z), DIGITS)}


def yaw_quat(yaw: float) -> dict:
    """Rotation by ``yaw`` about +z: q = (0, 0, sin(yaw/2), cos(yaw/2)) (to ``DIGITS``)."""
    return {"x": 0.0, "y": 0.0, "z": round(math.sin(yaw / 2.0), DIGITS), "w": round(math.cos(yaw / 2.0), DIGITS)}


def matrix_quat(r: np.ndarray) -> dict:
    """Unit quaternion of a rotation matrix (Shepperd: from the largest of w, x, y, z, so never dividing by ~0)."""
    m = np.asarray(r, dtype=float)
    t = np.trace(m)
    if t > max(m[0, 0], m[1, 1], m[2, 2]):
        s = 2.0 * math.sqrt(1.0 + t)
        q = (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4.0
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1e-12, 1.0 + m[i, i] - m[j, j] - m[k, k]))
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i], q[j], q[k] = s / 4.0, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
    n = math.sqrt(sum(c * c for c in q))
    return dict(zip("xyzw", (round(float(c) / n, DIGITS) for c in q)))


def pose(x: float, y: float, z: float, yaw: float = 0.0) -> dict:
    return {"position": vec(x, y, z), "orientation": yaw_quat(yaw)}


def color(rgba: tuple[float, float, float, float]) -> dict:
    return dict(zip("rgba", map(float, rgba)))


def cube(p: dict, size: tuple[float, float, float], rgba) -> dict:
    return {"pose": p, "size": vec(*size), "color": color(rgba)}


def cylinder(p: dict, size: tuple[float, float, float], rgba) -> dict:
    return {"pose": p, "size": vec(*size), "bottom_scale": 1.0, "top_scale": 1.0, "color": color(rgba)}


def line(points, rgba, thickness: float = 0.01, loop: bool = False) -> dict:
    """A line strip (or loop) through ``points`` ``(n, 3)``, in metres."""
    return {
        "type": 1 if loop else 0,
        "pose": pose(0.0, 0.0, 0.0),
        "thickness": thickness,
        "scale_invariant": False,
        "points": [{"x": x, "y": y, "z": z} for x, y, z in np.round(np.asarray(points, float), DIGITS).tolist()],
        "color": color(rgba),
        "colors": [],
        "indices": [],
    }


def arrow(p: dict, length: float, rgba, diameter: float = 0.02) -> dict:
    head = min(0.06, 0.4 * length)
    return {
        "pose": p,
        "shaft_length": max(0.0, length - head),
        "shaft_diameter": diameter,
        "head_length": head,
        "head_diameter": 2.0 * diameter,
        "color": color(rgba),
    }


def text(p: dict, label: str, rgba=(1.0, 1.0, 1.0, 1.0)) -> dict:
    return {
        "pose": p,
        "billboard": True,
        "font_size": 14.0,
        "scale_invariant": True,
        "color": color(rgba),
        "text": label,
    }


def entity(entity_id: str, frame: str, stamp: float, frame_locked: bool = False, **primitives: list) -> dict:
    """A SceneEntity, replacing the previous one of the same id on its channel (lifetime 0: until replaced)."""
    kinds = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
    unknown = set(primitives) - set(kinds)
    if unknown:
        raise ValueError(f"entity {entity_id!r}: unknown primitive kinds {sorted(unknown)}")
    return {
        "timestamp": time_of(stamp),
        "frame_id": frame,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame_locked,
        "metadata": [],
        **{k: primitives.get(k, []) for k in kinds},
    }


def scene_update(entities: list[dict], stamp: float | None = None) -> dict:
    """Entities to draw; with ``stamp`` and no entities, everything earlier on the channel is deleted."""
    deletions = [] if entities or stamp is None else [{"timestamp": time_of(stamp), "type": 1, "id": ""}]
    return {"deletions": deletions, "entities": entities}


def transform(stamp: float, parent: str, child: str, translation, rotation: dict) -> dict:
    return {
        "timestamp": time_of(stamp),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": vec(*translation),
        "rotation": rotation,
    }


def ellipse(mean, cov2, k2: float = CHI2_2D_95, n: int = ELLIPSE_POINTS) -> np.ndarray:
    """Points ``(n, 2)`` of {p : (p - mean)^T cov2^-1 (p - mean) = k2}: mean + sqrt(k2) V sqrt(L) [cos t, sin t]
    with cov2 = V L V^T (a negative eigenvalue, numerical noise, counts as 0)."""
    lam, v = np.linalg.eigh(np.asarray(cov2, dtype=float).reshape(2, 2))
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    circle = np.stack([np.cos(t), np.sin(t)], axis=-1) * np.sqrt(np.clip(lam, 0.0, None) * k2)
    return np.asarray(mean, dtype=float) + circle @ v.T


# ---------------------------------------------------------------- the scene ------------------------------------


class Scene:
    """Messages of the run in, scene channel messages ``(channel, dict)`` out. Remembers the latest robot
    state only, to draw the plan from where the robot stands."""

    def __init__(self, geometry: RobotGeometry):
        self.g = geometry
        self.arm = ArmKinematics(geometry)
        self.robot: RobotState | None = None
        self._draw = {
            "robot_state": self._robot_state,
            "camera": self._camera,
            "truth": self._truth,
            "estimate": self._estimate,
            "plan": self._plan,
        }

    def update(self, topic: str, msg) -> list[tuple[str, dict]]:
        """The scene channels' messages for one decoded bus message (none for topics the scene does not show)."""
        draw = self._draw.get(topic)
        return draw(msg) if draw is not None else []

    def _robot_state(self, s: RobotState) -> list[tuple[str, dict]]:
        self.robot = s
        tf = transform(s.stamp, WORLD, BASE, (s.x, s.y, 0.0), yaw_quat(s.heading))
        return [(TF, {"transforms": [tf]}), (ROBOT, scene_update([self.robot_entity(s)]))]

    def robot_entity(self, s: RobotState) -> dict:
        """The robot in its base frame: box, wheels (cylinders turned onto the axle), mast, arm, fingers."""
        g = self.g
        on_axle = {"x": math.sin(math.pi / 4), "y": 0.0, "z": 0.0, "w": math.cos(math.pi / 4)}  # +90 deg about x
        wheels = [
            cylinder(
                {"position": vec(0.0, side * g.half_track, g.wheel_radius), "orientation": on_axle},
                (2 * g.wheel_radius, 2 * g.wheel_radius, g.wheel_width),
                WHEEL,
            )
            for side in (1, -1)
        ]
        mast = cylinder(pose(g.mast_x, 0.0, g.camera_height / 2), (0.03, 0.03, g.camera_height), WHEEL)
        body = cube(
            pose(0.0, 0.0, g.base_clearance + g.base_height / 2), (g.base_length, g.base_width, g.base_height), BODY
        )
        lines, fingers = [], []
        if len(s.arm) == 3:
            points = self.arm.joint_points(s.arm)  # mount, elbow, wrist, grasp point (base frame)
            lines = [line(np.column_stack([points, np.full(4, g.arm_z)]), ARM, thickness=0.02)]
            phi = float(np.sum(s.arm))
            across = np.array([-math.sin(phi), math.cos(phi)]) * s.gripper / 2.0
            fingers = [
                cube(pose(*(points[-1] + side * across), 0.0325, phi), (g.finger_length, 0.01, 0.055), ARM)
                for side in (1, -1)
            ]
        return entity(
            "robot", BASE, s.stamp, frame_locked=True, cubes=[body, *fingers], cylinders=[*wheels, mast], lines=lines
        )

    def _camera(self, f: CameraFrame) -> list[tuple[str, dict]]:
        """base -> camera at the exposure: R_b^T (p_cam - p_base) and R_b^T R_cam, with R_b the yaw of the
        exposure's robot pose."""
        x, y, h = f.robot_pose
        c, s = math.cos(h), math.sin(h)
        r_base_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        p = r_base_t @ (np.asarray(f.cam_pos) - np.array([x, y, 0.0]))
        r = r_base_t @ np.asarray(f.cam_rot).reshape(3, 3)
        return [(TF, {"transforms": [transform(f.stamp, BASE, CAMERA, p, matrix_quat(r))]})]

    def _truth(self, t: Truth) -> list[tuple[str, dict]]:
        size = self.g.object_size
        box = cube(pose(t.object_x, t.object_y, size / 2, t.object_heading), (size, size, size), OBJECT_RGBA)
        return [(OBJECT, scene_update([entity("object", WORLD, t.stamp, cubes=[box])]))]

    def _estimate(self, e: Estimate) -> list[tuple[str, dict]]:
        if len(e.state) != 5 or len(e.cov) != 25:  # no track (or a lost one without its state): nothing shown
            return [(ESTIMATE, scene_update([], e.stamp))]
        x, y, heading, speed, _ = e.state
        rgba = STATUS_COLORS.get(e.status, STATUS_COLORS["lost"])
        z = self.g.object_size / 2
        cov = np.asarray(e.cov).reshape(5, 5)[:2, :2]
        lines = [line(np.column_stack([ellipse((x, y), cov), np.full(ELLIPSE_POINTS, 0.005)]), rgba, loop=True)]
        if e.path_x:
            lines.append(line(np.column_stack([e.path_x, e.path_y, np.full(len(e.path_x), z)]), rgba, 0.006))
        dot = {"pose": pose(x, y, z), "size": vec(0.04, 0.04, 0.04), "color": color(rgba)}
        shapes = {"spheres": [dot], "lines": lines, "texts": [text(pose(x, y, 0.25), e.status, rgba)]}
        if speed > 1e-3:  # the heading is meaningless for a standing object
            shapes["arrows"] = [arrow(pose(x, y, z, heading), max(0.05, speed), rgba)]
        return [(ESTIMATE, scene_update([entity("estimate", WORLD, e.stamp, **shapes)]))]

    def _plan(self, p: Plan) -> list[tuple[str, dict]]:
        shapes: dict[str, list] = {"lines": []}
        robot = self.robot
        if robot is not None:
            t = np.linspace(0.0, ARC_AHEAD_S, 21)
            ax, ay, _ = advance_arc(robot.x, robot.y, robot.heading, p.v, p.omega, t)
            shapes["lines"].append(line(np.column_stack([ax, ay, np.full(t.size, 0.01)]), PLAN_RGBA, 0.015))
            label = f"{p.planner}: {p.mode}"
            shapes["texts"] = [text(pose(robot.x, robot.y, self.g.camera_height + 0.15), label, PLAN_RGBA)]
        if p.path_x:  # the robot path the planner plans (the moving planner's), in the world
            path = np.column_stack([p.path_x, p.path_y, np.full(len(p.path_x), 0.012)])
            shapes["lines"].append(line(path, PLAN_RGBA, 0.008))
        if p.intercept_x is not None and p.intercept_y is not None:
            ix, iy = p.intercept_x, p.intercept_y
            shapes["cylinders"] = [cylinder(pose(ix, iy, 0.0025), (0.1, 0.1, 0.005), PLAN_RGBA)]
            if robot is not None:
                shapes["lines"].append(line([(robot.x, robot.y, 0.01), (ix, iy, 0.01)], PLAN_RGBA, 0.005))
            if p.heading_target is not None:
                shapes["arrows"] = [arrow(pose(ix, iy, 0.01, p.heading_target), 0.2, PLAN_RGBA, 0.01)]
        return [(PLAN, scene_update([entity("plan", WORLD, p.stamp, **shapes)]))]
