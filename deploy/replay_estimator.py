"""Replay recorded episodes' detections through the tracker, with settings changed, against the recorded truth.

The estimator's input in an episode is only its detections, so feeding the recorded ones (in tick order, each at
its exposure stamp, misses as misses) to an ``ObjectTracker`` gives the estimates the episode would have had with
other settings, without the loop's feedback (the camera still points where the recorded run's estimates sent it).
With the episode's own settings it reproduces the report's estimator figures exactly. Per episode: mean 5-D NEES
(over all estimates, and over free motion only as ``metrics.free_motion_ticks`` picks it), position RMSE, the
mean per-state e_i^2 / P_ii, and the detections' own NIS against their stated covariance (mean and median, 2 for
a calibrated perception) and the lag-10 autocorrelation of their x error (0 for white measurement noise, as the
filters assume). From the tracker's own side, which needs no truth: the mean NIS of its accepted updates
(``innovation_nis_mean``, 2 for a consistent filter) and how white the innovations are over the whole track,
``innovation_whiteness`` = mean of eq. M2's bias statistic over mean NIS (whiteness.py, eq. W1-W2): 1 when they
are white, however wrong their scale, more when successive ones agree (a model that lags the motion) and less
when they alternate (more process noise than the motion needs). The robot's pose at each exposure (for
``contact_q``, eq. I1) is the detection's ``robot_pose``, or the truth's in recordings made before detections
carried it. ``nees_mean_ungrasped`` leaves out the estimates made while the gripper closed on the object or held
it (the capture service's phase of the tick before: grasp or holding), when the fingers move the object. Over
several episodes a last line counts each mean in the band of issue 15 (``NEES_BAND``), and under and over it.

    .venv/bin/python deploy/replay_estimator.py runs/bench/episodes/intercept/gen-0000{1,2} [--set q_speed=1e-4 ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from deploy.evaluation import synthetic_tracks as synthetic
from deploy.evaluation.metrics import free_motion_ticks, truth_state
from deploy.evaluation.stats import NEES_BAND
from deploy.recorder import Recording
from services.common.config import parse_assignments
from services.estimator import ObjectTracker, TrackerConfig, manoeuvre, whiteness

GRIPPING = ("grasp", "holding")  # capture phases in which the fingers close on the object or hold it


def replay(episode: Path, cfg: TrackerConfig) -> dict:
    rec = Recording(episode / "recording.mcap", skip=("camera",))
    truth = {t.tick: t for t in rec["truth"]}
    gripping = {c.tick + 1 for c in rec["capture_status"] if c.phase in GRIPPING}  # the estimator's tick after
    last = max(truth.values(), key=lambda t: t.tick, default=None)
    free = free_motion_ticks(truth, last.stamp / last.tick) if last is not None and last.tick else set()
    tracker, nees, nees_free, nees_ungrasped, pos, parts, meas, err_x = ObjectTracker(cfg), [], [], [], [], [], [], []
    innovation_nis, bias_statistic = [], []
    for d in sorted(rec["detection"], key=lambda d: d.tick):
        t = truth.get(d.tick)
        observer = d.robot_pose or (None if t is None else (t.robot_x, t.robot_y, t.robot_heading))
        if d.found and d.x is not None:
            R = np.asarray(d.cov, dtype=float).reshape(2, 2)
            result = tracker.update(
                d.stamp, [d.x, d.y], R, corr_time_s=d.corr_time_s, corr_share=d.corr_share, observer=observer
            )
            if result.reason == "updated":
                innovation_nis.append(result.nis)
                bias_statistic.append(manoeuvre.bias_statistic(tracker.innovation_bias, cfg.manoeuvre_memory))
            if t is not None:
                r = np.array([d.x - t.object_x, d.y - t.object_y])
                meas.append(float(r @ np.linalg.solve(R, r)))
                err_x.append(r[0])
        else:
            tracker.miss(d.stamp, observer=observer)
        e = tracker.estimate(d.stamp)
        if t is None or e.status not in ("tracking", "coasting"):
            continue
        state = truth_state(t)
        err = synthetic.state_error(e.state, state)
        nees.append(synthetic.nees(e.state, e.cov, state))
        if d.tick in free:
            nees_free.append(nees[-1])
        if d.tick not in gripping:
            nees_ungrasped.append(nees[-1])
        parts.append(err**2 / np.diag(e.cov))
        pos.append(float(np.hypot(err[0], err[1])))
    lag = 10
    autocorr = float(np.corrcoef(err_x[:-lag], err_x[lag:])[0, 1]) if len(err_x) > 3 * lag else None
    return {
        "nees_mean": float(np.mean(nees)) if nees else None,
        "nees_mean_free": float(np.mean(nees_free)) if nees_free else None,
        "nees_mean_ungrasped": float(np.mean(nees_ungrasped)) if nees_ungrasped else None,
        "pos_rmse_m": float(np.sqrt(np.mean(np.square(pos)))) if pos else None,
        "nees_per_state": np.mean(parts, axis=0).round(2).tolist() if parts else None,
        "measurement_nis_mean": float(np.mean(meas)) if meas else None,
        "measurement_nis_median": float(np.median(meas)) if meas else None,
        "measurement_error_autocorr_lag10": autocorr,
        "innovation_nis_mean": float(np.mean(innovation_nis)) if innovation_nis else None,
        "innovation_whiteness": _whiteness(innovation_nis, bias_statistic),
        "contact_predictions": tracker.counters.contact_predictions,
    }


def _whiteness(nis: list[float], statistic: list[float]) -> float | None:
    """W of (W2) over the whole track (module doc); None without updates."""
    return whiteness.ratio(float(np.mean(statistic)), float(np.mean(nis))) if nis else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("episodes", nargs="+", type=Path, help="episode folders (with recording.mcap)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a TrackerConfig setting")
    args = ap.parse_args(argv)
    try:
        cfg = TrackerConfig(**parse_assignments(args.set))
    except (ValueError, TypeError) as exc:
        ap.error(str(exc))
    results = []
    for ep in args.episodes:
        results.append(r := replay(ep, cfg))
        print(f"{ep.name}: " + "  ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()))
    if len(results) > 1:
        print(band_line(results))
    return 0


def band_line(results: list[dict]) -> str:
    """How many episodes' means fall in ``NEES_BAND``, under it and over it, for each mean the replay gives."""
    lo, hi = NEES_BAND
    cells = []
    for key in ("nees_mean", "nees_mean_free", "nees_mean_ungrasped"):
        values = [r[key] for r in results if r[key] is not None]
        inside = sum(lo <= v <= hi for v in values)
        under, over = sum(v < lo for v in values), sum(v > hi for v in values)
        cells.append(f"{key} {inside} ({under} under, {over} over)")
    return f"in [{lo:g}, {hi:g}] of {len(results)}: " + ", ".join(cells)


if __name__ == "__main__":
    sys.exit(main())
