"""Estimator benchmark: seeded synthetic runs against ground truth, no simulator, no bus.

An object at 16 cm/s follows legs of constant turn rate (uniform in +-12 deg/s, 3-8 s each, so the turn rate
keeps changing); its ground position is measured with 1 cm noise per axis at 10 and 20 Hz. For each filter
(ekf, ukf, cv) the tracker is run and, each camera tick, asked for the estimate at the current time:

- pos RMSE:    estimate(now) position against the truth at now
- 1 s RMSE:    the predicted path 1 s ahead against the truth 1 s later
- NEES:        mean normalised estimation error squared, with the 95 % chi-square band for the mean over the
               runs (dof 5; the CV filter does not estimate turn rate, so dof 4 without it). The time average
               only narrows the spread, so being inside this band is necessary, not sufficient.
- us/update:   wall time of one ``update`` call: best of 5 batches over one run (the least disturbed by other
               processes), and the median inside the benchmark loop; a reference loop timing is printed first
               so the figures can be scaled to another machine

and again with every measurement arriving 200 ms after its stamp, delay compensation on and off (off: the
tracker takes it as fresh, at its arrival). Metrics skip the first 2 s after the track starts.

    .venv/bin/python deploy/bench_estimator.py [--runs N] [--duration S] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import timeit
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig

SPEED = 0.16  # m/s
MAX_TURN_RATE = np.radians(12.0)  # rad/s
SIGMA = 0.01  # m, measurement noise per axis
GRID_DT = 0.01  # s, truth grid (camera ticks and the 1 s look-ahead fall on it)
WARMUP_S = 2.0
AHEAD_S = 1.0
R = SIGMA**2 * np.eye(2)


@dataclass
class Errors:
    pos: list = field(default_factory=list)
    ahead: list = field(default_factory=list)
    nees: list = field(default_factory=list)
    update_us: list = field(default_factory=list)

    def extend(self, other: Errors):
        for name in ("pos", "ahead", "nees", "update_us"):
            getattr(self, name).extend(getattr(other, name))

    def summary(self) -> dict:
        rms = lambda e: float(np.sqrt(np.mean(np.sum(np.square(e), axis=1))))  # noqa: E731
        return {
            "pos_rmse_m": rms(self.pos),
            "pred1s_rmse_m": rms(self.ahead),
            "nees_mean": float(np.mean(self.nees)),
            "us_per_update_loop_median": float(np.median(self.update_us)),
        }


def measured_run(seed: int, duration: float, rate_hz: float):
    """Truth on the grid, and the camera ticks (grid indices) with their measurements."""
    rng, truth = truth_run(seed, duration)
    ticks = np.arange(0, round(duration / GRID_DT), round(1.0 / rate_hz / GRID_DT))
    return truth, ticks, synthetic.measure(rng, truth[ticks], SIGMA)


def truth_run(seed: int, duration: float):
    rng = np.random.default_rng(seed)
    legs = synthetic.random_legs(rng, duration + AHEAD_S + 1.0, SPEED, MAX_TURN_RATE)
    pose0 = [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi)]
    return rng, synthetic.leg_truth(pose0, legs, duration + AHEAD_S + 1.0, GRID_DT)


def run_once(cfg: TrackerConfig, rate_hz: float, delay_s: float, seed: int, duration: float) -> Errors:
    truth, ticks, z = measured_run(seed, duration, rate_hz)
    lag = round(delay_s / GRID_DT)
    ahead = round(AHEAD_S / GRID_DT)
    k_ahead = round(AHEAD_S / cfg.path_dt)
    dof = 4 if cfg.filter == "cv" else 5
    tracker, out, started = ObjectTracker(cfg), Errors(), None
    for now_i in ticks:
        now = now_i * GRID_DT
        for j in np.flatnonzero(ticks == now_i - lag):  # the measurement that arrives at this tick
            t0 = time.perf_counter()
            tracker.update(ticks[j] * GRID_DT, z[j], R, arrival=now)
            out.update_us.append((time.perf_counter() - t0) * 1e6)
        e = tracker.estimate(now)
        if e.status not in ("tracking", "coasting"):
            started = None
            continue
        started = now if started is None else started
        if now - started < WARMUP_S:
            continue
        out.pos.append(e.state[:2] - truth[now_i, :2])
        out.ahead.append(e.path_xy[k_ahead] - truth[now_i + ahead, :2])
        out.nees.append(synthetic.nees(e.state[:dof], e.cov[:dof, :dof], truth[now_i, :dof]))
    return out


def update_cost_us(cfg: TrackerConfig, rate_hz: float, batches: int = 9) -> float:
    """Mean cost of an in-order ``update`` over one 20 s run, best of several batches."""
    _, ticks, z = measured_run(0, 20.0, rate_hz)
    best = float("inf")
    for _ in range(batches):
        tracker = ObjectTracker(cfg)
        t0 = time.perf_counter()
        for i, zk in zip(ticks, z):
            tracker.update(i * GRID_DT, zk, R)
        best = min(best, time.perf_counter() - t0)
    return best / len(ticks) * 1e6


def reference_us() -> float:
    """A fixed pure-Python workload, to scale the timings: ~10 us on a current desktop core."""
    return min(timeit.repeat("sum(range(1000))", number=2000, repeat=5)) / 2000 * 1e6


def bench(cfg: TrackerConfig, rate_hz: float, delay_s: float, runs: int, duration: float) -> dict:
    total = Errors()
    for seed in range(runs):
        total.extend(run_once(cfg, rate_hz, delay_s, seed, duration))
    dof = 4 if cfg.filter == "cv" else 5
    band = chi2.ppf([0.025, 0.975], runs * dof) / runs
    return {**total.summary(), "nees_band": [float(b) for b in band], "nees_dof": dof}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--filters", default="ekf,ukf,cv")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    args = ap.parse_args(argv)
    reference = reference_us()
    if not args.json:
        print(f"reference: sum(range(1000)) takes {reference:.1f} us here (~10 us on a current desktop core)")
    results = []
    for filt in args.filters.split(","):
        for rate in (10.0, 20.0):
            cost = update_cost_us(TrackerConfig(filter=filt), rate)
            for delay, comp in ((0.0, True), (0.2, True), (0.2, False)):
                cfg = TrackerConfig(filter=filt, delay_compensation=comp)
                case = {"filter": filt, "rate_hz": rate, "delay_s": delay, "compensation": comp}
                results.append({**case, **bench(cfg, rate, delay, args.runs, args.duration), "us_per_update": cost})
                if not args.json:
                    print(_line(results[-1]), flush=True)
    if args.json:
        print(json.dumps({"reference_us": reference, "results": results}, indent=1))
    return 0


def _line(r: dict) -> str:
    lo, hi = r["nees_band"]
    delay = f"delay {r['delay_s'] * 1000:3.0f} ms comp {'on ' if r['compensation'] else 'off'}"
    return (
        f"{r['filter']:3s} {r['rate_hz']:4.0f} Hz {delay}: pos {r['pos_rmse_m'] * 100:5.2f} cm  "
        f"1 s {r['pred1s_rmse_m'] * 100:5.2f} cm  NEES {r['nees_mean']:6.2f} [{lo:.2f}, {hi:.2f}] "
        f"dof {r['nees_dof']}  {r['us_per_update']:4.0f} us/update (loop median {r['us_per_update_loop_median']:.0f})"
    )


if __name__ == "__main__":
    sys.exit(main())
