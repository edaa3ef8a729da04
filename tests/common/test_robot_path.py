"""The planned robot path: interpolation, the constant-twist continuation, carrying a measured pose, freshness."""

import math

import numpy as np
import pytest

from services.common.planar import advance_arc
from services.common.robot_path import PATH_MAX_AGE, RobotPath, predict_robot


def _arc_path(t0=10.0, pose=(1.0, 2.0, 0.5), v=0.2, omega=0.3, n=11, dt=0.1) -> RobotPath:
    t = t0 + dt * np.arange(n)
    x, y, h = advance_arc(*pose, v, omega, t - t0)
    return RobotPath.of(t, x, y, h, np.full(n, v), np.full(n, omega))


def test_between_samples_and_past_the_end_the_path_is_the_arc_it_samples():
    path = _arc_path()  # 1 s of samples; asked over 2.5 s: the rest continues at the last twist
    times = 10.0 + np.linspace(0.0, 2.5, 26) + 0.03
    want = advance_arc(1.0, 2.0, 0.5, 0.2, 0.3, times - 10.0)
    for got, ref in zip(path.poses(times), want, strict=True):
        np.testing.assert_allclose(got, ref, atol=1e-4)  # the chord between 0.1 s samples: < 0.1 mm off the arc


def test_a_measured_pose_is_carried_along_the_planned_displacement_composably():
    path = _arc_path()
    measured = (1.05, 1.98, 0.52)  # off the plan by its tracking error
    x, y, h = path.carry(measured, 10.2, np.array([10.2, 10.9]))
    assert (x[0], y[0], h[0]) == pytest.approx(measured)
    ref = advance_arc(*measured, 0.2, 0.3, 0.7)  # the plan is an arc: carried, it is the same arc from there
    assert (x[1], y[1], h[1]) == pytest.approx(ref, abs=1e-4)
    mid = tuple(float(a) for a in path.carry(measured, 10.2, 10.5))
    via = path.carry(mid, 10.5, 11.7)
    direct = path.carry(measured, 10.2, 11.7)
    assert tuple(map(float, via)) == pytest.approx(tuple(map(float, direct)), abs=1e-9)


def test_a_stale_a_future_or_no_path_falls_back_to_the_constant_twist():
    path = _arc_path(omega=0.0, v=0.0)  # planned to stand; the measured twist says drive on
    pose, times = (0.0, 0.0, 0.0), np.array([0.5, 1.0])
    twist = advance_arc(*pose, 0.1, 0.2, times)
    for stamp, use in ((10.0 + PATH_MAX_AGE - 1e-3, True), (10.0 + PATH_MAX_AGE + 1e-3, False), (9.9, False)):
        got = predict_robot(pose, stamp, 0.1, 0.2, stamp + times, path)
        assert np.allclose(got[0], 0.0) == use
        if not use:
            np.testing.assert_array_equal(got[0], twist[0])
    np.testing.assert_array_equal(predict_robot(pose, 10.0, 0.1, 0.2, 10.0 + times, None)[1], twist[1])


def test_a_path_is_checked_when_built():
    assert RobotPath.of([], [], [], [], [], []) is None
    with pytest.raises(ValueError, match="unequal"):
        RobotPath.of([0.0, 0.1], [0.0], [0.0], [0.0], [0.0], [0.0])
    with pytest.raises(ValueError, match="increase"):
        RobotPath.of([0.1, 0.1], [0.0] * 2, [0.0] * 2, [0.0] * 2, [0.0] * 2, [0.0] * 2)
    wrapped = RobotPath.of([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [math.pi - 0.05, -math.pi + 0.05], [0.0] * 2, [0.1] * 2)
    assert float(wrapped.poses(0.5)[2]) == pytest.approx(math.pi)  # through the wrap, not back round the circle
