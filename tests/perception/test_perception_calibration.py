"""The calibrated error model: the committed table loads and covers its grid, its covariance has the stated
shape, and on held-out rendered frames (seeds the calibration never used) the covariance perception states
matches its real ground error (mean NIS of a 2-D error near 2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from deploy import calibrate_perception as cal
from services.common.camera import Intrinsics
from services.common.config import load_scenario
from services.perception import calibration
from services.perception.pipeline import Perception, PerceptionConfig

HELD_OUT_SEED = 777  # the calibration uses 9000-9001, its --check 10000-10001


def test_committed_table_loads_fits_the_scenario_camera_and_covers_its_grid():
    model = calibration.load()
    sc = load_scenario()
    assert model.fits(sc.camera.width, sc.camera.height, sc.camera_fov, "blocks", "render")
    assert not model.fits(320, 240, sc.camera_fov, "blocks", "render")
    assert not model.fits(sc.camera.width, sc.camera.height, sc.camera_fov, "colour", "render")
    for name in calibration.CONDITIONS:
        rows = model.bins[name]
        assert all(b.n >= cal.MIN_BIN for b in rows)
        # the bench's ranges: the start (0.8-2 m plus what the robot turns through) down to the grasp (~0.35 m)
        assert rows[0].range_m <= 0.4 and rows[-1].range_m >= 2.5
    data = json.loads(calibration.DEFAULT_PATH.read_text())
    assert data["valid_for"]["detector"] == "blocks" and "rerun" in data
    assert model.corr_time_s > 0.1 and 0.0 < model.corr_share <= 1.0


def test_covariance_is_along_and_across_the_ray():
    model = calibration.load()
    along, across = model.sigmas(1.0)
    ray = np.array([math.cos(0.7), math.sin(0.7)])
    cov = model.covariance(1.0, 3.0 * ray)
    np.testing.assert_allclose(ray @ cov @ ray, along**2)
    side = np.array([-ray[1], ray[0]])
    np.testing.assert_allclose(side @ cov @ side, across**2)
    np.testing.assert_allclose(side @ cov @ ray, 0.0, atol=1e-15)
    # flat beyond the table, and the edge condition never trusted more than a clean view
    first, last = model.bins["clean"][0], model.bins["clean"][-1]
    assert model.sigmas(0.01) == pytest.approx((first.sigma_along, first.sigma_across))
    assert model.sigmas(50.0) == pytest.approx((last.sigma_along, last.sigma_across))
    for r in (0.4, 1.0, 2.0):
        assert all(e >= c for e, c in zip(model.sigmas(r, "edge"), model.sigmas(r, "clean"), strict=True))


def test_a_bad_table_is_refused_with_the_file_named(tmp_path):
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps({"valid_for": {}, "bins": {"clean": []}}))
    with pytest.raises(ValueError, match=r"calibration\.json"):
        calibration.load(path)
    good = json.loads(calibration.DEFAULT_PATH.read_text())
    good["bins"]["clean"] = list(reversed(good["bins"]["clean"]))
    path.write_text(json.dumps(good))
    with pytest.raises(ValueError, match="increasing"):
        calibration.load(path)


def test_the_pipeline_states_the_table_in_render_mode_only():
    k = Intrinsics.from_fov(160, 120, math.radians(60.0))
    assert Perception(k, config=PerceptionConfig()).error_model is not None
    assert Perception(k, config=PerceptionConfig(camera_mode="model")).error_model is None
    assert Perception(k, config=PerceptionConfig(calibration=None)).error_model is None
    assert Perception(Intrinsics.from_fov(320, 240, math.radians(60.0))).error_model is None  # not calibrated


def test_the_edge_condition_is_the_expected_extent_past_the_border():
    assert calibration.condition(80.0, 60.0, 160, 120, 5.0) == "clean"
    assert calibration.condition(4.0, 60.0, 160, 120, 5.0) == "edge"
    assert calibration.condition(80.0, 116.0, 160, 120, 5.0) == "edge"
    # a 6 cm cube 1 m away at f = 104 px: about 4.4 px half-extent
    assert calibration.half_extent_px(104.0, 0.06, 1.0) == pytest.approx(4.41, abs=0.01)


def test_stated_covariance_matches_the_error_on_held_out_rendered_frames():
    """Mean NIS of the ground error under the stated covariance near 2, and >= 85 % of frames under the 2-dof
    90 % quantile. The analytic covariance (``calibration=None``) fails both on these frames: mean 4.85, 76 %
    (heavy tails: too large on most frames, far too small on the near, biased ones); the table gives 1.31, 94 %."""
    sc = load_scenario()
    w, h = sc.camera.width, sc.camera.height
    table = str(calibration.DEFAULT_PATH)
    samples = cal.grid_samples(w, h, "blocks", HELD_OUT_SEED, 3, table)
    samples += cal.chase_samples(w, h, "blocks", HELD_OUT_SEED + 1, 1, 12.0, table)
    nis = np.array([s.nis for s in samples])
    assert len(nis) >= 200
    assert 0.7 <= nis.mean() <= 3.0
    assert np.mean(nis < 4.605) >= 0.85


def test_the_scenario_switches_the_calibrated_covariance_and_the_arm_occlusion():
    """`[perception] calibrated_covariance` (off by default: docs/estimator.md, "Correlated measurement error")
    and `arm_occlusion`."""
    from services.common.config import load_scenario, with_overrides
    from services.perception.node import PerceptionStep
    from services.runtime.graph import load_graph
    from services.runtime.node import RunContext
    from services.runtime.session import ZenohSettings

    def config(**keys):
        sc = with_overrides(load_scenario(), **{f"perception.{k}": v for k, v in keys.items()})
        return PerceptionStep(RunContext("t", "perception", sc, ZenohSettings(), load_graph())).config

    assert config().calibration is None and config().arm_occlusion  # the defaults (docs/perception.md)
    assert config(calibrated_covariance=True).calibration is not None
    assert config(arm_occlusion=False).arm_occlusion is False
