"""deploy/replay_estimator.py: recorded detections through the tracker; the NEES with the gripper's ticks left out."""

import numpy as np
import pytest

from deploy.recorder import McapSink
from deploy.replay_estimator import band_line, replay
from messages import CaptureStatus, Detection, Truth, encode
from services.estimator import TrackerConfig

TICKS, GRASP_FROM = 80, 70


def _record(episode, push: float, rho: float = 0.0, ticks: int = TICKS, seed: int = 3):
    """An object at 0.1 m/s along x, detected every tick (sigma 3 mm, stated so; its errors AR(1) with ``rho``
    from tick to tick); from GRASP_FROM on the capture service says grasp and the truth is ``push`` m off the
    detections (the fingers moving the object)."""
    rng = np.random.default_rng(seed)
    error = np.zeros(2)
    with (episode / "recording.mcap").open("wb") as f:
        sink = McapSink(f, "r1", t0_ns=1_000_000_000)
        for k in range(ticks):
            gripped = k >= GRASP_FROM
            error = rho * error + np.sqrt(1.0 - rho**2) * rng.normal(0.0, 0.003, 2)
            x = 0.005 * k
            t = Truth(tick=k, stamp=k * 0.05, source="world", object_x=x + (push if gripped else 0.0), object_y=0.0,
                      object_heading=0.0, object_speed=0.1, object_turn_rate=0.0, robot_x=0.0, robot_y=1.0,
                      robot_heading=0.5, robot_v=0.0, robot_omega=0.0, wheel_left=0.0, wheel_right=0.0,
                      captured=False)  # fmt: skip
            d = Detection(tick=k, stamp=k * 0.05, source="perception", found=True, detector="blocks",
                          x=x + float(error[0]), y=float(error[1]), cov=[9e-6, 0.0, 0.0, 9e-6])  # fmt: skip
            c = CaptureStatus(tick=k, stamp=k * 0.05, source="capture", phase="grasp" if gripped else "reach")
            for key, msg in (("world/truth", t), ("perception/detection", d), ("capture/capture_status", c)):
                sink.write(0.05 * k, f"capture/r1/{key}", encode(msg), None)
        sink.finish()


def test_the_ungrasped_mean_leaves_out_the_ticks_after_the_gripper_closed(tmp_path):
    _record(tmp_path, push=0.0)
    calm = replay(tmp_path, TrackerConfig())
    _record(tmp_path, push=0.05)
    pushed = replay(tmp_path, TrackerConfig())
    # the estimates of ticks GRASP_FROM + 1 on (the phase of the tick before) are the ones left out: the push
    # moves the truth from GRASP_FROM, so one pushed estimate stays in
    assert pushed["nees_mean"] > 50 * calm["nees_mean"]
    assert calm["nees_mean_ungrasped"] == pytest.approx(calm["nees_mean"], rel=0.2)
    assert pushed["nees_mean_ungrasped"] < pushed["nees_mean"] / 5
    assert pushed["nees_mean_ungrasped"] > calm["nees_mean_ungrasped"]  # tick GRASP_FROM's estimate


def test_the_band_line_counts_each_mean():
    results = [
        {"nees_mean": 1.0, "nees_mean_free": 3.0, "nees_mean_ungrasped": 1.0},
        {"nees_mean": 5.0, "nees_mean_free": None, "nees_mean_ungrasped": 9.0},
        {"nees_mean": 8.0, "nees_mean_free": 2.0, "nees_mean_ungrasped": 8.5},
    ]
    assert band_line(results) == (
        "in [2.5, 8] of 3: nees_mean 2 (1 under, 0 over), nees_mean_free 1 (1 under, 0 over), "
        "nees_mean_ungrasped 0 (1 under, 2 over)"
    )


def test_the_innovations_whiteness_is_one_for_white_errors_and_more_for_correlated_ones(tmp_path):
    """Judged from the tracker's side alone: white errors of the stated size give a NIS near 2 and a whiteness of
    at most about 1 (under it here: the default process noise, chosen for the bench's legs, is more than this
    straight object needs, so the filter over-reacts and successive innovations alternate); errors of the same
    size correlated over ~1 s (rho 0.95 at 20 Hz) give a small NIS, the filter following them as if they were
    motion, and a whiteness well above 1."""
    white, correlated = [], []
    for seed in range(4):
        _record(tmp_path, push=0.0, ticks=GRASP_FROM, seed=seed)
        white.append(replay(tmp_path, TrackerConfig()))
        _record(tmp_path, push=0.0, rho=0.95, ticks=GRASP_FROM, seed=seed)
        correlated.append(replay(tmp_path, TrackerConfig()))
    assert 1.0 < np.mean([r["innovation_nis_mean"] for r in white]) < 3.0
    assert np.mean([r["innovation_nis_mean"] for r in correlated]) < 1.0
    white_mean = np.mean([r["innovation_whiteness"] for r in white])
    assert 0.2 < white_mean < 1.2
    assert np.mean([r["innovation_whiteness"] for r in correlated]) > max(1.5, 2.5 * white_mean)
