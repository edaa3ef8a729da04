"""URDF of the mobile manipulator, generated from :class:`RobotGeometry`, plus the scene's textures.

The robot is built exactly as ``robot_geometry.py`` describes it. The URDF's root link frame is the base frame
(on the ground under the axle midpoint, x forward, y left, z up). Two choices keep the drive true to the unicycle
model (eq. 3): the whole robot's centre of mass sits right above the axle midpoint and the casters are sprung, so
the driven wheels carry the weight (see :func:`base_com_x`); and the wheels' collision treads are thin, so the
contact points sit on the wheel planes, L apart (see :func:`_wheels`). Links, in tree order:

    base_link ── wheel_left, wheel_right         continuous, axis +y, at (0, ±L/2, R): paper eq. 5's u_l, u_r
              ├─ caster_front, caster_rear       frictionless spheres on short vertical springs (prismatic)
              ├─ mast ── pan_link ── tilt_link ── camera_link
              │          pan: about +z (positive = left), tilt: about -y (positive = up), camera x = optical axis
              └─ arm_bracket ── arm_link1 ── arm_link2 ── hand ── finger_left, finger_right
                 three revolute joints about +z at arm_z; the fingers are prismatic across the hand's axis and sit
                 at ±q, so the opening between their inner faces is 2q. The hand's frame is the wrist joint; the
                 grasp point lies l3 along its x axis, the palm's face object_size / 2 short of it.

Colours are greys and near-black only: orange is reserved for the object so a colour detector cannot confuse it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from services.common.geometry import (
    CROSS_LENGTH,
    FINGER_BOTTOM,
    FINGER_THICKNESS,
    FINGER_TOP,
    LINK_THICKNESS,
    LINK_WIDTH,
    PALM_THICKNESS,
    RobotGeometry,
)

MODELS_DIR = Path(__file__).parent / "models"

# the object's colours (RGB): saturated orange with a dark pattern, so both a colour and a block matcher find it
OBJECT_ORANGE = (235, 90, 20)
OBJECT_DARK = (40, 25, 20)

_GREY = "0.55 0.56 0.58 1"
_DARK = "0.18 0.18 0.20 1"
_BLACK = "0.06 0.06 0.07 1"

WHEEL_TREAD = 0.002  # m: width of the wheels' collision cylinders (see _wheels)
CASTER_RADIUS_FRACTION = 0.5  # of the base clearance
CASTER_TRAVEL = 0.004  # m: the casters' spring travel either way
CASTER_PRELOAD = 3.0  # N: the most a caster's spring pushes with (the world holds it at 0 with this force)
OBJECT_FOOT_RADIUS = 0.004  # m: the spheres the object stands on, in its bottom corners (see object_urdf)
OBJECT_FOOT_LIFT = 0.0005  # m: the object's collision box clears the floor by this above its feet
CAMERA_MASS = 0.01
BRACKET_MASS = 0.01

# the floor: a grey/green checker of FLOOR_SQUARE squares, FLOOR_HALF_SIZE from the origin each way
FLOOR_SQUARE = 0.5
FLOOR_HALF_SIZE = 15.0
FLOOR_LIGHT = (150, 162, 150)
FLOOR_DARK = (96, 118, 100)


@dataclass(frozen=True)
class Masses:
    """Masses (kg) of the robot's parts: a light indoor robot; the base dominates so the wheels grip."""

    base: float = 4.0
    wheel: float = 0.3
    caster: float = 0.02
    mast: float = 0.2
    head: float = 0.05
    arm_link: float = 0.06
    finger: float = 0.02


def base_com_height(g: RobotGeometry) -> float:
    """Height of the base link's centre of mass: the middle of the base box, right above the axle midpoint."""
    return g.base_clearance + g.base_height / 2.0


def pan_height(g: RobotGeometry) -> float:
    """The pan joint sits a little below the tilt axis, at the top of the mast."""
    return g.camera_height - 0.04


def joint_names() -> dict[str, str]:
    """Names the world looks joints up by."""
    return {
        "wheel_left": "wheel_left_joint",
        "wheel_right": "wheel_right_joint",
        "pan": "pan_joint",
        "tilt": "tilt_joint",
        "arm1": "arm_joint1",
        "arm2": "arm_joint2",
        "arm3": "arm_joint3",
        "finger_left": "finger_left_joint",
        "finger_right": "finger_right_joint",
        "camera": "camera_joint",
        "caster_front": "caster_front_joint",
        "caster_rear": "caster_rear_joint",
    }


# ---------------------------------------------------------------- URDF snippets -----------------------------------


def _v(*xs: float) -> str:
    return " ".join(f"{x:.6g}" for x in xs)


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy**2 + sz**2) / 12.0, m * (sx**2 + sz**2) / 12.0, m * (sx**2 + sy**2) / 12.0)


def _inertial(m: float, xyz=(0.0, 0.0, 0.0), diag=None) -> str:
    ixx, iyy, izz = diag if diag is not None else (1e-5, 1e-5, 1e-5)
    return (
        f'<inertial><origin xyz="{_v(*xyz)}"/><mass value="{m:.6g}"/>'
        f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def _shape(kind: str, geometry: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), rgba: str | None = None) -> str:
    # materials are named by their colour so the URDF text is the same in every process
    material = f'<material name="rgba_{rgba.replace(" ", "_")}"><color rgba="{rgba}"/></material>' if rgba else ""
    return f'<{kind}><origin xyz="{_v(*xyz)}" rpy="{_v(*rpy)}"/><geometry>{geometry}</geometry>{material}</{kind}>'


def _box(size, xyz, rgba: str, collide: bool = True) -> str:
    geom = f'<box size="{_v(*size)}"/>'
    col = _shape("collision", geom, xyz) if collide else ""
    return _shape("visual", geom, xyz, rgba=rgba) + col


def _link(name: str, body: str, inertial: str) -> str:
    return f'<link name="{name}">{body}{inertial}</link>'


def _joint(name, kind, parent, child, xyz, axis=(0.0, 0.0, 1.0), limit: str = "") -> str:
    axis_xml = f'<axis xyz="{_v(*axis)}"/>' if kind != "fixed" else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{_v(*xyz)}"/>{axis_xml}{limit}</joint>'
    )


def _limit(lower: float, upper: float, effort: float, velocity: float) -> str:
    return f'<limit lower="{lower:.6g}" upper="{upper:.6g}" effort="{effort:.6g}" velocity="{velocity:.6g}"/>'


# ---------------------------------------------------------------- parts ------------------------------------------


def _base(g: RobotGeometry, m: Masses) -> list[str]:
    size = (g.base_length, g.base_width, g.base_height)
    centre = (0.0, 0.0, base_com_height(g))
    com = (base_com_x(g, m), 0.0, base_com_height(g))
    base = _link("base_link", _box(size, centre, _GREY), _inertial(m.base, com, _box_inertia(m.base, *size)))
    parts = [base]
    r = g.base_clearance * CASTER_RADIUS_FRACTION
    reach = g.base_length / 2.0 - r - 0.01
    sprung = _limit(-CASTER_TRAVEL, CASTER_TRAVEL, CASTER_PRELOAD, 1.0)
    for name, x in (("caster_front", reach), ("caster_rear", -reach)):
        sphere = f'<sphere radius="{r:.6g}"/>'
        # the sphere touches the ground exactly when the wheels do: its centre is at height r
        body = _shape("visual", sphere, (0, 0, 0), rgba=_BLACK) + _shape("collision", sphere)
        parts.append(_link(name, body, _inertial(m.caster)))
        parts.append(_joint(f"{name}_joint", "prismatic", "base_link", name, (x, 0.0, r), (0, 0, 1), sprung))
    return parts


def _part_moments(g: RobotGeometry, m: Masses) -> list[tuple[float, float]]:
    """(mass, x in the base frame) of every part but the base and the (symmetric) casters, arm in the ready pose."""
    wrist = g.mount_x + g.l1 + g.l2
    return [
        (2 * m.wheel, 0.0),
        (m.mast + 2 * m.head + CAMERA_MASS, g.mast_x),
        (BRACKET_MASS, g.mount_x),
        (m.arm_link, g.mount_x + g.l1 / 2.0),
        (m.arm_link, g.mount_x + g.l1 + g.l2 / 2.0),
        (m.arm_link, wrist + g.l3 / 2.0),
        (2 * m.finger, wrist + g.palm_x + g.finger_length / 2.0),
    ]


def base_com_x(g: RobotGeometry, m: Masses) -> float:
    """Where the base's mass sits so that the whole robot's centre of mass is right above the axle midpoint.

    Then the driven wheels carry the weight and the sprung casters only steady the pitch: with a rigid four-point
    stance the solver may hand the weight to the frictionless casters and the wheels slip.
    """
    return -sum(mass * x for mass, x in _part_moments(g, m)) / m.base


def _wheels(g: RobotGeometry, m: Masses) -> list[str]:
    """Driven wheels: true cylinders (loaded with URDF_USE_IMPLICIT_CYLINDER) whose contact is a thin tread.

    Bullet puts an implicit cylinder's ground contact on one edge of its tread, the same edge for both wheels, so
    a full-width collision cylinder shifts the effective track sideways by half the width (about 12 mm here: the
    robot then turns about a point beside the axle midpoint). The collision tread is therefore
    WHEEL_TREAD wide, centred in the wheel; the visual keeps the wheel's full width.
    """
    parts = []
    cyl = f'<cylinder radius="{g.wheel_radius:.6g}" length="{g.wheel_width:.6g}"/>'
    tread = f'<cylinder radius="{g.wheel_radius:.6g}" length="{WHEEL_TREAD:.6g}"/>'
    rpy = (math.pi / 2.0, 0.0, 0.0)  # URDF cylinders run along z; the wheel's axle is y
    i_axle = m.wheel * g.wheel_radius**2 / 2.0
    i_across = m.wheel * (3 * g.wheel_radius**2 + g.wheel_width**2) / 12.0
    for name, side in (("wheel_left", 1.0), ("wheel_right", -1.0)):
        body = _shape("visual", cyl, rpy=rpy, rgba=_BLACK) + _shape("collision", tread, rpy=rpy)
        parts.append(_link(name, body, _inertial(m.wheel, diag=(i_across, i_axle, i_across))))
        xyz = (0.0, side * g.half_track, g.wheel_radius)
        parts.append(_joint(f"{name}_joint", "continuous", "base_link", name, xyz, axis=(0.0, 1.0, 0.0)))
    return parts


def _head(g: RobotGeometry, m: Masses) -> list[str]:
    top = g.base_clearance + g.base_height
    z_pan = pan_height(g)
    mast_len = z_pan - top
    mast = _box((0.03, 0.03, mast_len), (0.0, 0.0, mast_len / 2.0), _DARK, collide=False)
    pan = _box((0.05, 0.05, 0.02), (0.0, 0.0, 0.01), _DARK, collide=False)
    head = _box((0.04, 0.08, 0.04), (0.0, 0.0, 0.0), _DARK, collide=False)
    lens = _shape("visual", '<cylinder radius="0.012" length="0.01"/>', rpy=(0, math.pi / 2, 0), rgba=_BLACK)
    speed = g.pan_tilt_speed
    return [
        _link("mast", mast, _inertial(m.mast, (0, 0, mast_len / 2.0))),
        _joint("mast_joint", "fixed", "base_link", "mast", (g.mast_x, 0.0, top)),
        _link("pan_link", pan, _inertial(m.head)),
        _joint("pan_joint", "revolute", "mast", "pan_link", (0, 0, mast_len), (0, 0, 1),
               _limit(-g.pan_limit, g.pan_limit, 5.0, speed)),
        _link("tilt_link", head, _inertial(m.head)),
        # about -y so that a positive tilt raises the optical axis
        _joint("tilt_joint", "revolute", "pan_link", "tilt_link", (0, 0, g.camera_height - z_pan), (0, -1, 0),
               _limit(g.tilt_min, g.tilt_max, 5.0, speed)),
        _link("camera_link", lens, _inertial(CAMERA_MASS)),
        _joint("camera_joint", "fixed", "tilt_link", "camera_link", (g.camera_forward, 0, 0)),
    ]  # fmt: skip


def _arm(g: RobotGeometry, m: Masses) -> list[str]:
    parts = []
    lim = _limit(-g.joint_limit, g.joint_limit, 10.0, g.arm_joint_speed)
    front = g.base_length / 2.0
    # bracket from the base's front face to the first joint: visual only, the joint carries the arm
    bracket_len = max(g.mount_x - front, 0.0) + 0.02
    bracket = _box((bracket_len, 0.04, 0.01), (front + bracket_len / 2.0 - 0.02, 0, g.arm_z), _DARK, False)
    parts.append(_link("arm_bracket", bracket, _inertial(BRACKET_MASS)))
    parts.append(_joint("arm_bracket_joint", "fixed", "base_link", "arm_bracket", (0, 0, 0)))
    parent, origin = "arm_bracket", (g.mount_x, 0.0, g.arm_z)
    for i, length in ((1, g.l1), (2, g.l2)):
        size = (length, LINK_WIDTH, LINK_THICKNESS)
        body = _box(size, (length / 2.0, 0, 0), _DARK)
        parts.append(_link(f"arm_link{i}", body, _inertial(m.arm_link, (length / 2.0, 0, 0))))
        parts.append(_joint(f"arm_joint{i}", "revolute", parent, f"arm_link{i}", origin, limit=lim))
        parent, origin = f"arm_link{i}", (length, 0.0, 0.0)
    parts.append(_link("hand", _hand_body(g), _inertial(m.arm_link, (g.l3 / 2.0, 0, 0))))
    parts.append(_joint("arm_joint3", "revolute", parent, "hand", origin, limit=lim))
    parts += _fingers(g, m)
    return parts


def _hand_body(g: RobotGeometry) -> str:
    """The wrist link at arm_z: a bar out to the palm plate that hangs down to the fingers' height."""
    px = g.palm_x
    bar = _box((px, LINK_WIDTH, LINK_THICKNESS), (px / 2.0, 0, 0), _DARK)
    z_lo, z_hi = FINGER_BOTTOM - g.arm_z, FINGER_TOP - g.arm_z
    width = g.gripper_open + 2 * FINGER_THICKNESS
    palm = _box((PALM_THICKNESS, width, z_hi - z_lo), (px - PALM_THICKNESS / 2, 0, (z_lo + z_hi) / 2), _BLACK)
    cross = _box((CROSS_LENGTH, width, LINK_THICKNESS), (px - CROSS_LENGTH / 2, 0, 0), _DARK, collide=False)
    return bar + palm + cross


def _fingers(g: RobotGeometry, m: Masses) -> list[str]:
    """Two plates along the hand's x from the palm; joint position q puts the inner face at y = ±q."""
    parts = []
    x0 = g.palm_x
    z_lo, z_hi = FINGER_BOTTOM - g.arm_z, FINGER_TOP - g.arm_z
    half_open = g.gripper_open / 2.0
    lim = _limit(0.0, half_open, 20.0, g.gripper_speed / 2.0)
    for name, side in (("finger_left", 1.0), ("finger_right", -1.0)):
        y = side * FINGER_THICKNESS / 2.0
        plate = _box((g.finger_length, FINGER_THICKNESS, z_hi - z_lo),
                     (x0 + g.finger_length / 2, y, (z_lo + z_hi) / 2), _GREY)  # fmt: skip
        # visual tab up to the link height so the finger visibly hangs from the hand
        tab = _box((0.015, FINGER_THICKNESS, -z_hi + LINK_THICKNESS / 2), (x0 + 0.0075, y, z_hi / 2), _GREY, False)
        parts.append(_link(name, plate + tab, _inertial(m.finger, (x0 + g.finger_length / 2, y, 0))))
        parts.append(_joint(f"{name}_joint", "prismatic", "hand", name, (0, 0, 0), (0, side, 0), lim))
    return parts


def robot_urdf(g: RobotGeometry, masses: Masses | None = None) -> str:
    """The robot's URDF text."""
    m = masses or Masses()
    parts = _base(g, m) + _wheels(g, m) + _head(g, m) + _arm(g, m)
    return '<?xml version="1.0"?>\n<robot name="capture_robot">\n  ' + "\n  ".join(parts) + "\n</robot>\n"


def object_urdf(size: float, mesh: str, mass: float) -> str:
    """The object: a solid cube of edge ``size`` and ``mass`` (the world drives it with its motor).

    Its visual is the unit-cube ``mesh`` scaled to ``size``, whose faces each carry the whole texture (PyBullet's
    box primitive maps only slivers of a texture onto some faces). It stands on four small spheres inside its
    bottom corners (OBJECT_FOOT_RADIUS), its collision box OBJECT_FOOT_LIFT clear of the floor above them:
    Bullet's box-on-plane contact keeps only two of the four corners of a box sliding and turning on a frictionless
    floor, and the box then sinks 3 mm, rocks and drifts off its heading; four sphere-on-plane contacts are exact.
    Everything else the object meets (base, fingers, palm) meets the box.
    """
    r, lift = OBJECT_FOOT_RADIUS, OBJECT_FOOT_LIFT
    visual = f'<mesh filename="{mesh}" scale="{_v(size, size, size)}"/>'
    body = _shape("visual", visual, rgba="1 1 1 1")
    body += _shape("collision", f'<box size="{_v(size, size, size - lift)}"/>', (0.0, 0.0, lift / 2.0))
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            foot = (sx * (size / 2.0 - r), sy * (size / 2.0 - r), -size / 2.0 + r)
            body += _shape("collision", f'<sphere radius="{r:.6g}"/>', foot)
    inertial = _inertial(mass, diag=_box_inertia(mass, size, size, size))
    return f'<?xml version="1.0"?>\n<robot name="object">{_link("object", body, inertial)}</robot>\n'


# ---------------------------------------------------------------- textures and floor --------------------------


def object_texture(px: int = 64) -> np.ndarray:
    """RGB texture of each face: orange with a dark cross and dark corner squares (a pattern for block matching)."""
    img = np.empty((px, px, 3), np.uint8)
    img[:] = OBJECT_ORANGE
    bar = px // 8
    c = px // 2
    img[c - bar // 2 : c + bar // 2, px // 6 : px - px // 6] = OBJECT_DARK
    img[px // 6 : px - px // 6, c - bar // 2 : c + bar // 2] = OBJECT_DARK
    k = px // 6
    for r0, c0 in ((0, 0), (0, px - k), (px - k, 0), (px - k, px - k)):
        img[r0 : r0 + k, c0 : c0 + k] = OBJECT_DARK
    return img


def floor_texture(px: int = 64) -> np.ndarray:
    """A 2x2-square grey/green checker tile (repeated over the floor): dark where the square indices' sum is even."""
    img = np.empty((px, px, 3), np.uint8)
    h = px // 2
    img[:] = FLOOR_LIGHT
    img[:h, :h] = FLOOR_DARK
    img[h:, h:] = FLOOR_DARK
    return img


def floor_obj(half_size: float = FLOOR_HALF_SIZE, square: float = FLOOR_SQUARE) -> str:
    """A textured square floor mesh; UVs repeat the checker tile so one checker square is ``square`` metres."""
    reps = half_size / square  # the floor is 2 * half_size across, each tile 2 squares
    s = half_size
    # texture rows run against OBJ's v, which mirrors the 2x2 tile; starting u one square in undoes that, so the
    # mesh shows the same squares as camera.Floor paints (dark where floor(x / sq) + floor(y / sq) is even)
    u0, u1 = 0.5, reps + 0.5
    return (
        f"v {-s} {-s} 0\nv {s} {-s} 0\nv {s} {s} 0\nv {-s} {s} 0\n"
        f"vt {u0} 0\nvt {u1} 0\nvt {u1} {reps}\nvt {u0} {reps}\n"
        "vn 0 0 1\nf 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
    )


def cube_obj() -> str:
    """A unit cube (edges from -0.5 to 0.5) with outward normals and the full texture on each of its six faces."""
    lines, faces = [], []
    for n, (axis, sign) in enumerate((a, s) for a in range(3) for s in (1.0, -1.0)):
        u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3  # cyclic, so (u, v, normal) is right-handed
        normal = [0.0, 0.0, 0.0]
        normal[axis] = sign
        lines.append("vn " + _v(*normal))
        for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = [0.0, 0.0, 0.0]
            p[axis], p[u_axis], p[v_axis] = 0.5 * sign, 0.5 * du * sign, 0.5 * dv
            lines.append("v " + _v(*p))
            lines.append("vt " + _v((du + 1) / 2, (dv + 1) / 2))
        a, b, c, d = (4 * n + i for i in range(1, 5))
        faces += [f"f {i}/{i}/{n + 1} {j}/{j}/{n + 1} {k}/{k}/{n + 1}" for i, j, k in ((a, b, c), (a, c, d))]
    return "\n".join(lines + faces) + "\n"


def write_png(path: Path, rgb: np.ndarray) -> Path:
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return path


@dataclass(frozen=True)
class SceneFiles:
    robot_urdf: Path
    object_urdf: Path
    floor_obj: Path
    object_obj: Path
    object_texture: Path
    floor_texture: Path


def write_scene(folder: Path, g: RobotGeometry, object_mass: float) -> SceneFiles:
    """Write every file the world loads into ``folder`` (a per-world temporary folder)."""
    folder.mkdir(parents=True, exist_ok=True)
    files = SceneFiles(
        folder / "robot.urdf",
        folder / "object.urdf",
        folder / "floor.obj",
        folder / "object.obj",
        folder / "object.png",
        folder / "floor.png",
    )
    files.robot_urdf.write_text(robot_urdf(g))
    files.object_urdf.write_text(object_urdf(g.object_size, files.object_obj.name, object_mass))
    files.object_obj.write_text(cube_obj())
    files.floor_obj.write_text(floor_obj())
    write_png(files.object_texture, object_texture())
    write_png(files.floor_texture, floor_texture())
    return files


def write_reference_model(g: RobotGeometry | None = None) -> Path:
    """Keep the default robot's URDF under sim/models/ for inspection (``python -m sim.robot_model``)."""
    MODELS_DIR.mkdir(exist_ok=True)
    path = MODELS_DIR / "robot.urdf"
    path.write_text(robot_urdf(g or RobotGeometry()))
    return path


if __name__ == "__main__":
    print(write_reference_model())
