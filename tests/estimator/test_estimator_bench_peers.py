"""The peer table of deploy/bench_estimator.py: runs without Stone Soup (saying so), and the peers' state map."""

import numpy as np
import pytest

from deploy import bench_estimator, bench_peers
from services.estimator.models import polar_state


def test_the_peer_table_runs_without_stonesoup_and_says_the_peers_were_skipped(monkeypatch, capsys):
    monkeypatch.setattr(bench_peers, "_IMPORT_ERROR", ImportError("No module named 'stonesoup'"))
    monkeypatch.setattr(bench_estimator, "VARIANTS", ((10.0, 0.01),))
    assert bench_estimator.main(["--peers", "--runs", "1", "--duration", "6", "--filters", "ekf"]) == 0
    out = capsys.readouterr().out
    assert "peers skipped: stonesoup is not installed" in out
    assert "ekf" in out and "ss-ct-ukf" not in out


def test_the_peers_state_map_agrees_with_the_projects():
    """(P1) on [x, vx, y, vy] is models.polar_state on [x, y, vx, vy] (turn rate aside)."""
    rng = np.random.default_rng(3)
    A = 0.01 * rng.normal(size=(4, 4))  # small enough that polar_state does not cap the heading variance
    P_cv, x_cv = A @ A.T, np.array([0.1, -0.2, 0.12, 0.05])
    order = [0, 2, 1, 3]
    x5, P5 = bench_peers.to_paper_state(x_cv[order], P_cv[np.ix_(order, order)])
    x_ref, P_ref = polar_state(x_cv, P_cv, 0.0, 1.0)
    np.testing.assert_allclose(x5, x_ref, rtol=1e-12)
    np.testing.assert_allclose(P5, P_ref, rtol=1e-9, atol=1e-15)


@pytest.mark.skipif(not bench_peers.available(), reason="stonesoup (the peers extra) is not installed")
def test_a_stonesoup_peer_tracks_the_bench_object():
    from services.estimator import TrackerConfig

    r = bench_estimator.bench(TrackerConfig(), 10.0, 0.0, 1, 8.0, 0.01, "ss-ct-ukf", 0)
    assert r["pos_rmse_m"] < 0.012 and r["nees_dof"] == 5
