"""The simulated world: PyBullet physics of the mobile manipulator, the moving object and the camera.

A plain class (no bus, no wall clock): the world node calls ``command_*`` with what arrived, ``step()`` once per
control tick and publishes what ``observe()`` and ``events()`` return. Time is ``tick * tick_s``; physics runs
``physics_hz / tick rate`` substeps per tick.

Driving (paper eq. 1-5, 23-25): the planner sends wheel rim speeds u_l, u_r (m/s). The world clips them to the
robot's limits (:class:`WheelLimiter`), holds the result for the whole tick (the zero-order hold of eq. 23-25;
in realtime a command takes over at the first physics substep after it arrives, ``step(before_substep)``)
and velocity-controls the wheel joints at u / R. What the robot then does comes from the contact physics, so
the unicycle model (eq. 3) is a test of the model, not its implementation.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from messages.types import CameraFrame, Event, RobotState, Truth
from services.common.config import GRAVITY, Scenario
from services.common.wheels import limit_wheels

from . import camera as cam
from . import robot_model as model
from .object_motion import ObjectMotor, ScheduledPath

HOME_TILT = math.radians(-20.0)  # the camera starts looking at the floor about 1.2 m ahead
WHEEL_TORQUE = 4.0  # N m: ample for the accelerations a_max allows, far below what would spin the wheels
ARM_TORQUE = 10.0  # N m
HEAD_TORQUE = 5.0  # N m
FINGER_FORCE = 15.0  # N: squeeze on the object
FRICTION = 1.0  # wheels and floor (Bullet multiplies the two)


def _require_display() -> None:
    """PyBullet's GUI ends the whole process when it finds no X server: fail with an exception instead."""
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise RuntimeError("the PyBullet GUI needs a display, and DISPLAY is not set")


class WheelLimiter:
    """The robot's motor drivers: every wheel command goes through the shared limiter
    (:func:`services.common.wheels.limit_wheels`) from the speeds applied the tick before; commands that needed
    clipping are counted."""

    def __init__(self, v_max: float, a_max: float, tick_s: float):
        self.v_max, self.dv_max = v_max, a_max * tick_s
        self.applied = (0.0, 0.0)
        self.clipped = 0

    def apply(self, left: float, right: float, share: float = 1.0) -> tuple[float, float]:
        """Limit a command applied ``share`` of a tick after the previous one (1: a tick, the lockstep case;
        less: a command applied on arrival within a tick, so the speed change stays within a_max times the time
        since)."""
        dv_max = self.dv_max if share >= 1.0 else self.dv_max * share
        out = limit_wheels(left, right, *self.applied, self.v_max, dv_max)
        finite = math.isfinite(left) and math.isfinite(right)
        if not finite or max(abs(out[0] - left), abs(out[1] - right)) > 1e-12:
            self.clipped += 1
        self.applied = out
        return out


class Actuators:
    """The position-controlled joints: pan, tilt, the three arm joints and the two fingers, in that order.

    Commands set targets; every physics substep each joint's set-point moves toward its target by at most its
    speed limit times dt (bounded joint speed), and the joint motors track the set-points.
    """

    KEYS = ("pan", "tilt", "arm1", "arm2", "arm3", "finger_left", "finger_right")

    def __init__(self, g, initial: list[float]):
        half_open = g.gripper_open / 2.0
        self.lower = np.array([-g.pan_limit, g.tilt_min, *[-g.joint_limit] * 3, 0.0, 0.0])
        self.upper = np.array([g.pan_limit, g.tilt_max, *[g.joint_limit] * 3, half_open, half_open])
        # each finger moves at half the opening speed: both together close the gap at gripper_speed
        self.speed = np.array([g.pan_tilt_speed] * 2 + [g.arm_joint_speed] * 3 + [g.gripper_speed / 2.0] * 2)
        self.force = np.array([HEAD_TORQUE] * 2 + [ARM_TORQUE] * 3 + [FINGER_FORCE] * 2)
        self.target = np.clip(np.asarray(initial, float), self.lower, self.upper)
        self.setpoint = self.target.copy()

    def set(self, first: int, values: list[float]) -> None:
        """Set targets ``first..``; limits clamp them, a non-finite value leaves that target as it was."""
        for i, x in enumerate(values, start=first):
            if math.isfinite(x):
                self.target[i] = min(self.upper[i], max(self.lower[i], x))

    def advance(self, dt: float) -> np.ndarray:
        self.setpoint += np.clip(self.target - self.setpoint, -self.speed * dt, self.speed * dt)
        return self.setpoint


@dataclass
class _Command:
    left: float = 0.0
    right: float = 0.0
    exposure_stamp: float | None = None
    received_stamp: float | None = None
    stamp: float | None = None  # the command's own stamp (when it was sent)


class World:
    """The mobile manipulator, the moving object and the camera in PyBullet (see the module docstring)."""

    def __init__(self, scenario: Scenario, gui: bool = False, source: str = "world"):
        self.scenario, self.source = scenario, source
        self.geometry = g = scenario.geometry
        self.tick, self.now = 0, 0.0
        self.done, self.captured, self.end_reason = False, False, ""
        self._tick_s = scenario.clock.tick_s
        self._substeps = max(1, round(scenario.clock.physics_hz * self._tick_s))
        self._dt = self._tick_s / self._substeps
        if gui:
            _require_display()
        self._p = bullet_client.BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        self._gui = gui
        self._setup_physics()
        self._path = ScheduledPath(scenario.object_pose, scenario.object_legs)
        self._object_time = 0.0  # the object's own clock: it stops when the object is caught
        # the scene's files are read only while the bodies load: gone before the episode, so a world killed
        # mid-run (kill -9 in the failure tests, a crash) leaves none of them behind
        scene_dir = Path(tempfile.mkdtemp(prefix="capture-world-"))
        try:
            files = model.write_scene(scene_dir, g, scenario.object_drive.mass)
            self._floor = self._load_floor(files)
            self._robot = self._load_robot(files)
            self._object = self._load_object(files)
        finally:
            shutil.rmtree(scene_dir, ignore_errors=True)
        inertia_z = self._p.getDynamicsInfo(self._object, -1)[2][2]
        self._motor = ObjectMotor(self._path, scenario.object_drive, inertia_z)
        self._hold: int | None = None  # the fixed constraint holding a caught object
        self._limiter = WheelLimiter(scenario.v_max, scenario.a_max, self._tick_s)
        self._cmd = _Command()
        self._applied_cmd = _Command()
        self._limited_cmd: _Command | None = None  # the wheel command the limiter last applied
        self._since_limited = self._substeps  # physics substeps since then
        self._arm_stamps: tuple[float | None, float | None] = (None, None)
        self._act = Actuators(g, [0.0, HOME_TILT, 0.0, 0.0, 0.0, g.gripper_open / 2.0, g.gripper_open / 2.0])
        self._act_ids = [self._j[k] for k in Actuators.KEYS]
        for j, q in zip(self._act_ids, self._act.setpoint):
            self._p.resetJointState(self._robot, j, q)
        self._k = cam.Intrinsics.from_fov(scenario.camera.width, scenario.camera.height, scenario.camera_fov)
        self._noise = cam.PixelNoise(scenario.seed, scenario.camera.pixel_noise_px)
        self._floor_look = cam.Floor(model.FLOOR_SQUARE, model.FLOOR_DARK, model.FLOOR_LIGHT)
        self._events: list[Event] = [self._event("start")]
        self._observed: tuple[int, tuple[RobotState, CameraFrame, Truth]] | None = None
        self._trail_robot: list[tuple[float, float]] = []
        self._trail_object: list[tuple[float, float]] = []
        self._capture_xy: tuple[float, float] | None = None
        self._record_trails()

    # ------------------------------------------------------------ set-up -------------------------------------

    def _setup_physics(self) -> None:
        p = self._p
        p.resetSimulation()
        p.setGravity(0, 0, -GRAVITY)
        p.setTimeStep(self._dt)
        p.setPhysicsEngineParameter(numSolverIterations=50, deterministicOverlappingPairs=1)
        if self._gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)
            p.configureDebugVisualizer(p.COV_ENABLE_SHADOWS, 0)
            x, y, _ = self.scenario.robot_pose
            p.resetDebugVisualizerCamera(3.0, -90.0, -50.0, (x, y + 1.0, 0.0))

    def _load_floor(self, files: model.SceneFiles) -> int:
        """The ground plane; it gets a visual only for the GUI, the camera paints it (see camera.Floor)."""
        p = self._p
        col = p.createCollisionShape(p.GEOM_PLANE)
        vis = p.createVisualShape(p.GEOM_MESH, fileName=str(files.floor_obj)) if self._gui else -1
        body = p.createMultiBody(0, col, vis)
        if self._gui:
            p.changeVisualShape(body, -1, textureUniqueId=p.loadTexture(str(files.floor_texture)))
        else:
            # PyBullet gives a plane without a visual a default one: hide it from the renderer
            p.changeVisualShape(body, -1, rgbaColor=(0, 0, 0, 0))
        p.changeDynamics(body, -1, lateralFriction=FRICTION)
        return body

    def _load_robot(self, files: model.SceneFiles) -> int:
        p = self._p
        x, y, h = self.scenario.robot_pose
        body = p.loadURDF(
            str(files.robot_urdf),
            basePosition=(x, y, 0.0),
            baseOrientation=p.getQuaternionFromEuler((0, 0, h)),
            flags=p.URDF_USE_IMPLICIT_CYLINDER,
        )
        names = {p.getJointInfo(body, j)[1].decode(): j for j in range(p.getNumJoints(body))}
        self._j = {key: names[name] for key, name in model.joint_names().items()}
        # offset of the base's centre of mass from the base frame, to report poses of the axle midpoint
        pos, orn = p.getBasePositionAndOrientation(body)
        self._com_offset = cam.quat_to_matrix(orn).T @ (np.asarray(pos) - (x, y, 0.0))
        for wheel in ("wheel_left", "wheel_right"):
            p.changeDynamics(body, self._j[wheel], lateralFriction=FRICTION, rollingFriction=0, spinningFriction=0)
        casters = [self._j["caster_front"], self._j["caster_rear"]]
        for caster in casters:
            p.changeDynamics(body, caster, lateralFriction=0, rollingFriction=0, spinningFriction=0)
        # each caster's spring: held at its rest height with at most the preload, so the wheels keep the weight
        p.setJointMotorControlArray(
            body, casters, p.POSITION_CONTROL, targetPositions=[0.0, 0.0], forces=[model.CASTER_PRELOAD] * 2
        )
        return body

    def _load_object(self, files: model.SceneFiles) -> int:
        """The object: a dynamic cube on the floor at its scheduled start, already moving as scheduled.

        Its contacts have no friction: the floor carries its weight, and all that drives it or holds it back
        along the floor is its motor (:class:`ObjectMotor`, bounded by the scenario), so the undisturbed body
        follows the schedule and a push meets exactly the motor's bounds. No damping, and it never sleeps.
        """
        p = self._p
        st = self._path.state(0.0)
        pose = ((st.x, st.y, self.geometry.object_size / 2.0), p.getQuaternionFromEuler((0, 0, st.heading)))
        body = p.loadURDF(str(files.object_urdf), *pose)
        p.changeDynamics(
            body, -1, lateralFriction=0.0, rollingFriction=0.0, spinningFriction=0.0, linearDamping=0.0,
            angularDamping=0.0, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
        )  # fmt: skip
        forward, left, turn = self._path.body_motion(0.0, self._dt)
        c, s = math.cos(st.heading), math.sin(st.heading)
        lin = ((c * forward - s * left) / self._dt, (s * forward + c * left) / self._dt, 0.0)
        p.resetBaseVelocity(body, lin, (0.0, 0.0, turn / self._dt))
        p.changeVisualShape(body, -1, textureUniqueId=p.loadTexture(str(files.object_texture)))
        return body

    # ------------------------------------------------------------ commands -----------------------------------

    def command_wheels(
        self,
        left: float,
        right: float,
        exposure_stamp: float | None = None,
        received_stamp: float | None = None,
        stamp: float | None = None,
    ) -> None:
        """Wheel rim speeds (m/s, paper's u_l, u_r) for the next tick; clipped to the limits when applied."""
        self._cmd = _Command(float(left), float(right), exposure_stamp, received_stamp, stamp)

    def command_pan_tilt(self, pan: float, tilt: float) -> None:
        """Pan/tilt joint targets (rad), clamped to the joint limits and followed at ``pan_tilt_speed``."""
        self._act.set(0, [float(pan), float(tilt)])

    def command_arm(self, joints: list[float], gripper: float, stamp: float | None = None,
                    received_stamp: float | None = None) -> None:  # fmt: skip
        """Arm joint targets (rad, the first 3 used) and the finger opening (m), clamped to the limits and
        followed at the arm's bounded joint and finger speeds. ``stamp``/``received_stamp``: when the command was
        sent and when it reached the world (reported in RobotState)."""
        self._act.set(2, [float(q) for q in list(joints)[:3]])
        self._act.set(5, [float(gripper) / 2.0] * 2)
        self._arm_stamps = (stamp, received_stamp)

    # ------------------------------------------------------------ stepping -----------------------------------

    def step(self, before_substep: Callable[[int, float], None] | None = None) -> None:
        """Advance one control tick: clip and hold the wheel command, run the physics substeps, check capture.

        ``before_substep(i, stamp)`` (realtime: the commands that arrived since, applied on arrival) is called
        before substep i, at sim time ``stamp``, and may call the ``command_*`` methods: a new wheel command goes
        through the limiter and drives the wheels from that substep on. Without it (lockstep) every command
        given before the step holds for the whole tick.
        """
        if before_substep is not None:
            before_substep(0, self.now)
        self._limit_and_drive()
        t0 = self._object_time
        for i in range(self._substeps):
            if before_substep is not None and i > 0:
                before_substep(i, self.now + i * self._dt)
                if self._cmd is not self._limited_cmd:
                    self._limit_and_drive()
            self._follow_joint_targets()
            if not self.captured:
                self._drive_object(t0 + i * self._dt)  # a held object has no drive: the hand carries it
            self._p.stepSimulation()
            self._since_limited += 1
        self.tick += 1
        self.now = self.tick * self._tick_s
        if not self.captured:
            self._object_time = t0 + self._tick_s
            if not self.done:
                self._check_capture()
        self._record_trails()
        if not self.done and self.now >= self.scenario.time_limit_s - 1e-9:
            self._end("time limit")

    @property
    def substeps(self) -> int:
        """Physics substeps per control tick."""
        return self._substeps

    def _limit_and_drive(self) -> None:
        """The wheel command through the limiter (from the speeds applied last, that many substeps ago)."""
        cmd = self._cmd
        left, right = self._limiter.apply(cmd.left, cmd.right, self._since_limited / self._substeps)
        self._applied_cmd = _Command(left, right, cmd.exposure_stamp, cmd.received_stamp, cmd.stamp)
        self._limited_cmd, self._since_limited = cmd, 0
        self._drive_wheels(left, right)

    def _drive_wheels(self, left: float, right: float) -> None:
        """Velocity-control the wheel joints at u / R (eq. 5's wheel rim speeds as joint rates)."""
        r = self.geometry.wheel_radius
        self._p.setJointMotorControlArray(
            self._robot, [self._j["wheel_left"], self._j["wheel_right"]], self._p.VELOCITY_CONTROL,
            targetVelocities=[left / r, right / r], forces=[WHEEL_TORQUE] * 2,
        )  # fmt: skip

    def _follow_joint_targets(self) -> None:
        n = len(self._act_ids)
        self._p.setJointMotorControlArray(
            self._robot, self._act_ids, self._p.POSITION_CONTROL, targetPositions=self._act.advance(self._dt).tolist(),
            forces=self._act.force.tolist(), positionGains=[0.5] * n, velocityGains=[1.0] * n,
        )  # fmt: skip

    def _drive_object(self, t: float) -> None:
        """The object's motor for the substep from object time t: a bounded force at its centre of mass and a
        bounded yaw torque, towards the schedule's speed and turn rate (sim/object_motion.py)."""
        p, body = self._p, self._object
        pos, (qx, qy, qz, qw) = p.getBasePositionAndOrientation(body)
        (vx, vy, _), (_, _, wz) = p.getBaseVelocity(body)
        heading = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        fx, fy, tz = self._motor.wrench(t, self._dt, heading, vx, vy, wz)
        p.applyExternalForce(body, -1, (fx, fy, 0.0), pos, p.WORLD_FRAME)
        p.applyExternalTorque(body, -1, (0.0, 0.0, tz), p.WORLD_FRAME)

    # ------------------------------------------------------------ capture ------------------------------------

    def _check_capture(self) -> None:
        """Caught = the gripper is closing, the object's centre is between the fingers, and it touches both."""
        if 2.0 * self._act.target[5] >= self.geometry.object_size:
            return  # the gripper is not closing
        touching = [
            bool(self._p.getContactPoints(self._object, self._robot, -1, self._j[f]))
            for f in ("finger_left", "finger_right")
        ]
        if all(touching) and self._between_fingers():
            self._grab()

    def _between_fingers(self) -> bool:
        """The object's centre inside the fingers' box (also the gripper's beam-break reading)."""
        g = self.geometry
        hand_pos, hand_orn = self._link_frame("arm3")
        obj_pos, _ = self._p.getBasePositionAndOrientation(self._object)
        local = cam.quat_to_matrix(hand_orn).T @ (np.asarray(obj_pos) - hand_pos)
        palm_x = g.palm_x
        along = palm_x <= local[0] <= palm_x + g.finger_length
        across = abs(local[1]) < self._joint_readings()["gripper"] / 2.0
        height = model.FINGER_BOTTOM <= obj_pos[2] <= model.FINGER_TOP
        return bool(along and across and height)

    def _grab(self) -> None:
        """Hold the object to the hand by a fixed constraint; its motor stops (it slides along the frictionless
        floor with the robot)."""
        p = self._p
        pos, orn = p.getBasePositionAndOrientation(self._object)
        # the fingers keep squeezing it; nothing else of the robot may shove the held object against the hold
        fingers = {self._j["finger_left"], self._j["finger_right"]}
        for link in range(-1, p.getNumJoints(self._robot)):
            if link not in fingers:
                p.setCollisionFilterPair(self._object, self._robot, -1, link, 0)
        # constraint frames are relative to the links' centres of mass, not their URDF frames
        hand_com = p.getLinkState(self._robot, self._j["arm3"], computeForwardKinematics=True)[:2]
        inv_pos, inv_orn = p.invertTransform(*hand_com)
        rel_pos, rel_orn = p.multiplyTransforms(inv_pos, inv_orn, pos, orn)
        self._hold = p.createConstraint(
            self._robot, self._j["arm3"], self._object, -1, p.JOINT_FIXED, (0, 0, 0), rel_pos, (0, 0, 0), rel_orn
        )
        p.changeConstraint(self._hold, maxForce=100.0)
        self.captured = True
        self._capture_xy = (pos[0], pos[1])
        self._events.append(self._event("capture", captured=True, x=pos[0], y=pos[1]))
        self._end("captured")

    def _end(self, reason: str) -> None:
        self.done, self.end_reason = True, reason
        self._events.append(self._event("end", reason=reason, captured=self.captured))

    # ------------------------------------------------------------ observation --------------------------------

    def events(self) -> list[Event]:
        """Events raised since the last call."""
        out, self._events = self._events, []
        return out

    def observe(self) -> tuple[RobotState, CameraFrame, Truth]:
        """Robot state, camera frame and ground truth at the current tick (computed once per tick)."""
        if self._observed is None or self._observed[0] != self.tick:
            self._observed = (self.tick, self._make_observation())
        return self._observed[1]

    def _make_observation(self) -> tuple[RobotState, CameraFrame, Truth]:
        robot = self._robot_pose_and_speed()
        joints = self._joint_readings()
        pose = self._camera_pose()
        if self.scenario.camera.mode == "render":
            shot = cam.render(self._p, self._k, pose, self._floor_look)
            pixel = cam.mask_centroid(shot.seg, self._object)
            image, projected = shot.rgb.tobytes(), None
        else:
            pixel = cam.project(self._k, pose, self._object_centre())
            image, projected = b"", self._noise.apply(self._k, pixel)
        common = {"tick": self.tick, "stamp": self.now, "source": self.source}
        return (
            self._robot_state(common, robot, joints),
            self._camera_frame(common, pose, robot[:3], joints, image, projected),
            self._truth(common, robot, pixel),
        )

    def _robot_state(self, common, robot, joints: dict[str, float]) -> RobotState:
        x, y, h, v, w = robot
        cmd = self._applied_cmd
        return RobotState(
            **common, x=x, y=y, heading=h, v=v, omega=w,
            wheel_left=joints["wheel_left"], wheel_right=joints["wheel_right"], pan=joints["pan"],
            tilt=joints["tilt"], arm=[joints["arm1"], joints["arm2"], joints["arm3"]], gripper=joints["gripper"],
            cmd_exposure_stamp=cmd.exposure_stamp, cmd_received_stamp=cmd.received_stamp, cmd_stamp=cmd.stamp,
            arm_cmd_stamp=self._arm_stamps[0], arm_cmd_received_stamp=self._arm_stamps[1],
            clipped=self._limiter.clipped, beam=self._between_fingers(),
        )  # fmt: skip

    def _camera_frame(self, common, pose: cam.CameraPose, robot_pose, joints, image, projected) -> CameraFrame:
        k, mode = self._k, self.scenario.camera.mode
        return CameraFrame(
            **common, mode=mode, width=k.width, height=k.height, encoding="rgb8" if mode == "render" else "none",
            image=image, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy, pixel_convention="opencv",
            pan=joints["pan"], tilt=joints["tilt"], cam_pos=pose.pos.tolist(), cam_rot=pose.rot.flatten().tolist(),
            robot_pose=list(robot_pose), projected=list(projected) if projected is not None else None,
            arm=[joints["arm1"], joints["arm2"], joints["arm3"]], gripper=joints["gripper"],
        )  # fmt: skip

    def _truth(self, common, robot, pixel) -> Truth:
        ox, oy, oh, speed, turn = self._object_truth()
        x, y, h, v, w = robot
        left, right = self._applied_cmd.left, self._applied_cmd.right
        return Truth(
            **common, object_x=ox, object_y=oy, object_heading=oh, object_speed=speed, object_turn_rate=turn,
            robot_x=x, robot_y=y, robot_heading=h, robot_v=v, robot_omega=w, wheel_left=left, wheel_right=right,
            captured=self.captured, object_pixel=list(pixel) if pixel is not None else None,
            object_contact=bool(self._p.getContactPoints(self._object, self._robot)),
        )  # fmt: skip

    def _object_truth(self) -> tuple[float, float, float, float, float]:
        """Where the body really is and how it really moves: pose, planar speed and yaw rate (driving, pushed or
        held alike; the schedule it was meant to follow is the scenario's, see ScheduledPath)."""
        pos, orn = self._p.getBasePositionAndOrientation(self._object)
        lin, ang = self._p.getBaseVelocity(self._object)
        yaw = self._p.getEulerFromQuaternion(orn)[2]
        return pos[0], pos[1], yaw, math.hypot(lin[0], lin[1]), ang[2]

    def _object_centre(self) -> np.ndarray:
        return np.asarray(self._p.getBasePositionAndOrientation(self._object)[0])

    def _robot_pose_and_speed(self) -> tuple[float, float, float, float, float]:
        """Pose (x, y, heading) of the axle midpoint on the ground, forward speed v and turn rate omega."""
        pos, orn = self._p.getBasePositionAndOrientation(self._robot)
        rot = cam.quat_to_matrix(orn)
        origin = np.asarray(pos) - rot @ self._com_offset
        heading = math.atan2(rot[1, 0], rot[0, 0])
        lin, ang = self._p.getBaseVelocity(self._robot)
        v = lin[0] * math.cos(heading) + lin[1] * math.sin(heading)
        return float(origin[0]), float(origin[1]), heading, v, ang[2]

    def _joint_readings(self) -> dict[str, float]:
        """What the robot's joint encoders read: positions, the opening, and the wheels' rim speeds."""
        ids = [*self._act_ids, self._j["wheel_left"], self._j["wheel_right"]]
        states = self._p.getJointStates(self._robot, ids)
        out = {k: st[0] for k, st in zip(Actuators.KEYS, states)}
        out["gripper"] = out["finger_left"] + out["finger_right"]
        r = self.geometry.wheel_radius
        out["wheel_left"], out["wheel_right"] = states[-2][1] * r, states[-1][1] * r
        return out

    def _link_frame(self, key: str) -> tuple[np.ndarray, tuple]:
        st = self._p.getLinkState(self._robot, self._j[key], computeForwardKinematics=True)
        return np.asarray(st[4]), st[5]

    def _camera_pose(self) -> cam.CameraPose:
        return cam.CameraPose.from_link(*self._link_frame("camera"))

    def _event(self, kind: str, **fields) -> Event:
        return Event(tick=self.tick, stamp=self.now, source=self.source, kind=kind, **fields)

    # ------------------------------------------------------------ overview and shutdown ----------------------

    def _record_trails(self) -> None:
        x, y, *_ = self._robot_pose_and_speed()
        c = self._object_centre()
        for trail, point, colour in (
            (self._trail_robot, (x, y), (0.15, 0.35, 0.9)),
            (self._trail_object, (float(c[0]), float(c[1])), (0.92, 0.35, 0.08)),
        ):
            if self._gui and trail:
                self._p.addUserDebugLine((*trail[-1], 0.002), (*point, 0.002), colour, lineWidth=2)
            trail.append(point)

    def save_overview(self, path) -> None:
        """Render the scene from above at an angle, with the robot's and the object's paths so far drawn in."""
        cam.save_overview(self._p, path, self._floor_look, self._trail_robot, self._trail_object, self._capture_xy)

    def close(self) -> None:
        with contextlib.suppress(pybullet.error):
            self._p.disconnect()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
