"""deploy/nees_band.py: the share of tracks a filter puts in the NEES band, on its own model and on the legs."""

import json

import numpy as np
import pytest

from deploy import nees_band
from deploy.replay_estimator import parse_settings


def test_on_its_own_model_the_tracker_is_consistent_track_by_track():
    # truth drawn from the filter's own random walks: the per-track mean NEES must centre on 5 and mostly fall
    # in the band (a mis-scaled covariance, a broken Joseph form or a wrong Q would move the median off 5)
    r = nees_band.band_share([200] * 16, "walk", 0.004, repeats=1)
    assert np.all(np.isfinite(r.means))
    assert 3.8 <= np.median(r.means) <= 6.5
    assert r.inside >= 12
    assert r.under + r.inside + r.over == 16


def test_the_same_seed_gives_the_same_track_and_seeds_differ():
    a = nees_band.track_mean_nees(7, 60, "hard", 0.004, nees_band.TrackerConfig())
    assert a == nees_band.track_mean_nees(7, 60, "hard", 0.004, nees_band.TrackerConfig())
    assert a != nees_band.track_mean_nees(8, 60, "hard", 0.004, nees_band.TrackerConfig())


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


def test_the_command_reads_the_bench_lengths_and_prints_the_share(tmp_path, capsys):
    folder = _bench(tmp_path, [30, 40])
    assert nees_band.bench_lengths(folder) == [30, 40]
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
        parse_settings(["q_speed=1e-3x"])
