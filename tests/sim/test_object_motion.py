"""The object drives along its scenario legs: its motor's undisturbed path checked against an independent numerical
solution of the model, and the motor's law on its own."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.common.config import ObjectDrive, ObjectLeg, load_scenario
from sim.object_motion import ObjectMotor, ScheduledPath
from sim.world import World

from .helpers import scenario


def reference_path(pose, legs, t_end: float, tick_s: float = 0.05, per_tick: int = 20) -> dict[int, tuple]:
    """RK4 of x' = s cos h, y' = s sin h, h' = w with the leg's (s, w) at each time; the pose every tick."""
    dt = tick_s / per_tick
    x, y, h = pose
    bounds = np.cumsum([leg.duration for leg in legs])
    out = {0: (x, y, h)}
    for i in range(round(t_end / dt)):
        t = i * dt
        leg = legs[min(int(np.searchsorted(bounds, t + dt / 2, side="right")), len(legs) - 1)]
        s, w = leg.speed, leg.turn_rate

        def f(state, s=s, w=w):
            return np.array([s * math.cos(state[2]), s * math.sin(state[2]), w])

        q = np.array([x, y, h])
        k1 = f(q)
        k2 = f(q + dt / 2 * k1)
        k3 = f(q + dt / 2 * k2)
        k4 = f(q + dt * k3)
        x, y, h = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (i + 1) % per_tick == 0:
            out[(i + 1) // per_tick] = (x, y, h)
    return out


def follow(sc, seconds: float) -> tuple[float, float, float, float]:
    """Run the world undisturbed (robot parked far enough away); the worst gaps of body and truth to the RK4
    reference: (position m, heading rad, height off the floor m, tilt rad)."""
    ticks = round(seconds / sc.clock.tick_s)
    ref = reference_path(sc.object_pose, sc.object_legs, ticks * sc.clock.tick_s, sc.clock.tick_s)
    worst = [0.0, 0.0, 0.0, 0.0]
    with World(sc) as world:
        for k in range(ticks + 1):
            if k:
                world.step()
            body = world._object_centre()
            _, orn = world._p.getBasePositionAndOrientation(world._object)
            roll, pitch, _ = world._p.getEulerFromQuaternion(orn)
            _, _, truth = world.observe()
            x, y, h = ref[k]
            gaps = (
                max(math.hypot(body[0] - x, body[1] - y), math.hypot(truth.object_x - x, truth.object_y - y)),
                abs(math.remainder(truth.object_heading - h, 2 * math.pi)),
                abs(body[2] - sc.geometry.object_size / 2.0),
                max(abs(roll), abs(pitch)),
            )
            worst = [max(a, b) for a, b in zip(worst, gaps, strict=True)]
    return tuple(worst)


def test_the_body_follows_the_paper_legs_within_a_tenth_of_a_mm_for_30_s_and_after():
    sc = scenario(time_limit_s=40.0)  # the legs last 30 s; the last one carries on
    pos, heading, height, tilt = follow(sc, 32.0)
    assert pos < 1e-4, f"{pos * 1000:.3f} mm off the analytic path"
    assert heading < 1e-4 and height < 1e-4 and tilt < 1e-3  # upright on its feet, on the floor


# 20 s of the hard generator's range: full speed, +-25 deg/s, a stop that turns on the spot, speed changes
HARD_LEGS = [[4.0, 0.16, 25.0], [3.0, 0.04, -25.0], [3.0, 0.0, 20.0], [4.0, 0.16, 0.0], [3.0, 0.16, -25.0],
             [3.0, 0.08, 12.0]]  # fmt: skip


def test_the_body_follows_a_hard_multi_leg_path_within_2_mm_for_20_s():
    sc = scenario(time_limit_s=30.0, **{"object.legs": HARD_LEGS, "object.pose": [1.0, 1.5, -30.0]})
    pos, heading, height, tilt = follow(sc, 20.0)
    # the motor's bounded force is all the gap: 0.4 kg at 3 N takes 21 ms to go from 0 to 0.16 m/s
    assert pos < 2e-3, f"{pos * 1000:.3f} mm off the analytic path"
    assert heading < 1e-3 and height < 1e-4 and tilt < 1e-3


def test_truth_speed_and_turn_rate_are_the_bodys_and_match_the_legs():
    sc = scenario(time_limit_s=30.0, **{"object.legs": HARD_LEGS, "object.pose": [1.0, 1.5, -30.0]})
    path = ScheduledPath(sc.object_pose, sc.object_legs)
    with World(sc) as world:
        for _ in range(round(20.0 / sc.clock.tick_s)):
            world.step()
            _, _, truth = world.observe()
            st = path.state(world.now - 1e-9)  # the leg of the tick just run
            assert truth.object_speed == pytest.approx(st.speed, abs=1e-3)
            assert truth.object_turn_rate == pytest.approx(st.turn_rate, abs=1e-3)


def test_a_weaker_motor_lags_at_leg_changes_and_catches_up_with_the_speed():
    """Bounds bite: 0.5 N on 0.4 kg takes 0.13 s to reach 0.16 m/s, so the body falls behind (it is not
    pulled back onto the path afterwards), then holds the scheduled speed."""
    sc = scenario(time_limit_s=30.0, **{"object.legs": [[2.0, 0.0, 0.0], [10.0, 0.16, 0.0]],
                                        "object.pose": [1.0, 1.5, 0.0], "object.motor_force_n": 0.5})  # fmt: skip
    with World(sc) as world:
        for _ in range(round(6.0 / sc.clock.tick_s)):
            world.step()
        _, _, truth = world.observe()
    lag = 1.0 + 0.16 * 4.0 - truth.object_x
    assert lag == pytest.approx(0.16**2 / (2 * 0.5 / 0.4), rel=0.1)  # v^2 / 2a, about 10 mm
    assert truth.object_speed == pytest.approx(0.16, abs=1e-4)


def test_speed_and_turn_rate_are_the_legs_and_the_last_leg_continues():
    sc = load_scenario()
    path = ScheduledPath(sc.object_pose, sc.object_legs)
    legs = sc.object_legs
    assert path.state(1.0).speed == legs[0].speed and path.state(1.0).turn_rate == legs[0].turn_rate
    assert path.state(9.0).turn_rate == legs[1].turn_rate
    late = path.state(100.0)
    assert late.speed == legs[-1].speed and late.turn_rate == legs[-1].turn_rate


def test_heading_stays_tangent_to_the_path():
    sc = load_scenario()
    path = ScheduledPath(sc.object_pose, sc.object_legs)
    for t in np.linspace(0.1, 35.0, 40):
        a, b = path.state(t - 1e-4), path.state(t + 1e-4)
        direction = math.atan2(b.y - a.y, b.x - a.x)
        assert abs(math.remainder(direction - path.state(t).heading, 2 * math.pi)) < 1e-6


def test_the_motor_drives_the_body_along_its_own_heading_with_bounded_force_and_torque():
    """From wherever the body is and however it is turned, the motor asks for the schedule's speed and turn rate
    in the body's frame (not the scheduled pose), with at most the drive's force and torque."""
    legs = (ObjectLeg(10.0, 0.1, 0.2),)
    drive = ObjectDrive(mass=0.4, force=3.0, torque=0.1)
    motor = ObjectMotor(ScheduledPath((0.0, 0.0, 0.0), legs), drive, inertia_z=2.4e-4)
    dt = 1.0 / 240.0
    heading = 1.0  # turned away from the scheduled heading (0 at t = 0)
    vx, vy, w = 0.1 * math.cos(heading + 0.1 * dt), 0.1 * math.sin(heading + 0.1 * dt), 0.2
    fx, fy, tz = motor.wrench(0.0, dt, heading, vx, vy, w)
    assert math.hypot(fx, fy) < 1e-6 and abs(tz) < 1e-6  # already doing what the schedule does: no effort
    fx, fy, tz = motor.wrench(0.0, dt, heading, 0.0, 0.0, 0.0)  # at rest: it pushes off along its own heading
    assert math.hypot(fx, fy) == pytest.approx(drive.force)  # 9.6 N would reach 0.1 m/s in one step: clipped
    assert math.atan2(fy, fx) == pytest.approx(heading + 0.1 * dt, abs=1e-6)  # along the substep's chord
    assert tz == pytest.approx(2.4e-4 * 0.2 / dt)  # the turn rate in one step: within the bound, not clipped
    fx, fy, tz = motor.wrench(0.0, dt, heading, -1.0, 0.0, -5.0)  # shoved backwards and spun
    assert math.hypot(fx, fy) == pytest.approx(drive.force) and tz == pytest.approx(drive.torque)
    assert fx > 0.0  # against the shove


def test_the_motion_over_a_substep_is_the_paths_own_within_a_leg_and_across_leg_changes():
    sc = load_scenario()
    path = ScheduledPath(sc.object_pose, sc.object_legs)
    dt = 1.0 / 240.0
    for t in [*np.linspace(0.0, 40.0, 97), 8.0 - dt / 3, 16.0 - dt, 24.0 - 1e-6, 30.0 - dt / 2]:
        a, b = path.state(t), path.state(t + dt)
        c, s = math.cos(a.heading), math.sin(a.heading)
        expected = (c * (b.x - a.x) + s * (b.y - a.y), -s * (b.x - a.x) + c * (b.y - a.y), b.heading - a.heading)
        assert path.body_motion(t, dt) == pytest.approx(expected, abs=1e-12)
