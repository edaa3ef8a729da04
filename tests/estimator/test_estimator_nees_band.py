"""deploy/nees_band.py: the share of tracks a filter puts in the NEES band, on its own model and on the legs."""

import json

import numpy as np
import pytest

from deploy import nees_band
from deploy.recorder import McapSink
from deploy.replay_estimator import main as replay_main
from messages import Detection, Truth, encode
from services.common.config import parse_assignments

CFG = nees_band.TrackerConfig()


def test_on_its_own_model_the_tracker_is_consistent_track_by_track(tmp_path):
    # truth drawn from the filter's own random walks: the per-track mean NEES must centre on 5 and mostly fall
    # in the band (a mis-scaled covariance, a broken Joseph form or a wrong Q would move the median off 5)
    r = nees_band.band_share(_bench(tmp_path, [200] * 16), "walk", 0.004, repeats=1)
    assert np.all(np.isfinite(r.means))
    assert 3.8 <= np.median(r.means) <= 6.5
    assert r.inside >= 12
    assert r.under + r.inside + r.over == 16


def _mean(seed: int, truth="hard", n=60) -> float:
    rng = np.random.default_rng(seed)
    return nees_band.track_mean_nees(nees_band.synthetic_track(rng, truth, n, CFG), n, 0.004, CFG, rng)


def test_the_same_seed_gives_the_same_track_and_seeds_differ():
    assert _mean(7) == _mean(7)
    assert _mean(7) != _mean(8)


def test_counts_and_quartiles_follow_the_band():
    r = nees_band.BandShare(np.array([1.0, 3.0, 5.0, 9.0]), np.array([40, 10, 30, 20]))
    assert (r.under, r.inside, r.over) == (1, 2, 1)
    assert r.by_length_quartile() == [1.0, 0.0, 1.0, 0.0]  # lengths 10, 20, 30, 40


def test_unknown_truth_is_refused_by_name():
    with pytest.raises(ValueError, match="truth: unknown 'legs'"):
        nees_band.truth_path(np.random.default_rng(0), "legs", 1.0, nees_band.TrackerConfig())


def _bench(tmp_path, ticks):
    for i, n in enumerate(ticks):
        ep = tmp_path / "episodes" / "moving" / f"hard-{i:05d}"
        ep.mkdir(parents=True)
        (ep / "report.json").write_text(json.dumps({"estimator": {"tracked_ticks": n}}))
    return tmp_path


def _record(episode, ticks=80, first_found=10):
    """A recording of an object at 0.1 m/s along x, detected from ``first_found`` on, the robot at (0, 1)."""
    with (episode / "recording.mcap").open("wb") as f:
        sink = McapSink(f, "r1", t0_ns=1_000_000_000)
        for k in range(ticks):
            t = Truth(tick=k, stamp=k * 0.05, source="world", object_x=0.005 * k, object_y=0.0, object_heading=0.0,
                      object_speed=0.1, object_turn_rate=0.0, robot_x=0.0, robot_y=1.0, robot_heading=0.5,
                      robot_v=0.0, robot_omega=0.0, wheel_left=0.0, wheel_right=0.0, captured=False)  # fmt: skip
            d = Detection(tick=k, stamp=k * 0.05, source="perception", found=k >= first_found, detector="blocks")
            sink.write(0.05 * k, "capture/r1/world/truth", encode(t), None)
            sink.write(0.05 * k, "capture/r1/perception/detection", encode(d), None)
        sink.finish()


def test_a_recorded_truth_is_read_from_its_first_detection_with_the_robot_pose(tmp_path):
    folder = _bench(tmp_path, [50])
    episode = next(iter(nees_band.bench_episodes(folder)))
    _record(episode)
    track = nees_band.recorded_track(episode)
    assert track.stamps[0] == pytest.approx(0.5) and len(track.stamps) == 70
    np.testing.assert_allclose(track.states[0], [0.05, 0.0, 0.0, 0.1, 0.0])
    assert track.observers[0] == (0.0, 1.0, 0.5)
    r = nees_band.band_share(folder, "recorded", 0.004, repeats=2)
    assert len(r.means) == 2 and np.all(np.isfinite(r.means)) and r.means[0] != r.means[1]  # fresh noise each


def test_the_command_reads_the_bench_lengths_and_prints_the_share(tmp_path, capsys):
    folder = _bench(tmp_path, [30, 40])
    assert list(nees_band.bench_episodes(folder).values()) == [30, 40]
    assert nees_band.main(["--lengths", str(folder), "--truth", "hard", "--repeats", "1", "--set", "q_speed=2e-3"]) == 0
    out = capsys.readouterr().out
    assert "q_speed=2e-3; truth hard" in out and "2 track lengths x 1" in out and "/2 = " in out


def test_bad_input_names_the_folder_or_the_setting(tmp_path, capsys):
    assert nees_band.main(["--lengths", str(tmp_path)]) == 2
    assert f"no episodes/*/*/report.json under {tmp_path}" in capsys.readouterr().err
    folder = _bench(tmp_path / "b", [30])
    assert nees_band.main(["--lengths", str(folder), "--set", "q_speed"]) == 2
    assert "--set 'q_speed': expected KEY=VALUE" in capsys.readouterr().err
    assert nees_band.main(["--lengths", str(folder), "--set", "no_such_key=1"]) == 2
    assert "no_such_key" in capsys.readouterr().err
    with pytest.raises(ValueError, match="--set 'q_speed=1e-3x'"):
        parse_assignments(["q_speed=1e-3x"])


def test_the_replay_command_refuses_a_bad_setting_by_name(tmp_path, capsys):
    for bad, says in (("q_speed", "--set 'q_speed': expected KEY=VALUE"), ("nope=1", "nope")):
        with pytest.raises(SystemExit) as stop:
            replay_main([str(tmp_path), "--set", bad])
        assert stop.value.code == 2 and says in capsys.readouterr().err
