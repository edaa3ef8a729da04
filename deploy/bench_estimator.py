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

``--peers`` prints instead one table of the project's filters beside Stone Soup's constant-turn EKF and UKF and
constant-velocity KF (``deploy/bench_peers.py``, the optional ``peers`` extra; skipped, saying so, without it)
on the same measurements, in three variants: 10 Hz with 1 cm noise, 10 Hz with 3 cm, 20 Hz with 1 cm.
``--seed0`` moves the seeds (tuning used seeds 1000 on; the published figures use 0 on). Measured with
``--peers --runs 30 --duration 60`` (seeds 0-29; pos / 1 s RMSE in cm, mean NEES):

    variant       ekf (defaults)        ekf-paper             ss-ct-ukf             ss-ct-ekf
    10 Hz 1 cm    0.711 / 2.406  3.15   0.591 / 2.094  3.77   0.620 / 2.158  3.32   0.625 / 2.174  3.33
    10 Hz 3 cm    1.766 / 4.299  3.20   1.513 / 3.815  4.28   1.597 / 3.942  4.12   1.686 / 4.136  4.58
    20 Hz 1 cm    0.558 / 2.107  3.12   0.462 / 1.830  3.74   0.481 / 1.878  3.22   4.204 / 5.172  321

``ekf-paper`` (the project's EKF tuned for this object, ``PAPER_TUNED``) beats Stone Soup's CT-UKF tuned the
same way by 3-5 % in every cell; us/update on a quiet machine (reference 12-14 us): 48 / 58 at 10 / 20 Hz against
707 / 728 (15x, 13x). The defaults, tuned for the closed-loop episodes' speed-changing objects, do not beat it on
this constant-speed object. Stone Soup's CT-EKF was far off at 20 Hz (4.2 cm, NEES 321; not investigated).

    .venv/bin/python deploy/bench_estimator.py [--runs N] [--duration S] [--json] [--peers] [--seed0 K]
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

from deploy import bench_peers
from deploy.evaluation import synthetic_tracks as synthetic
from deploy.generator import CLASSIC, HARD, GeneratorRanges
from services.estimator import ObjectTracker, TrackerConfig

SPEED = 0.16  # m/s
MAX_TURN_RATE = np.radians(12.0)  # rad/s
SIGMA = 0.01  # m, measurement noise per axis
GRID_DT = 0.01  # s, truth grid (camera ticks and the 1 s look-ahead fall on it)
WARMUP_S = 2.0
AHEAD_S = 1.0
R = SIGMA**2 * np.eye(2)
VARIANTS = ((10.0, 0.01), (10.0, 0.03), (20.0, 0.01))  # (rate Hz, sigma m) of the peer table
# The project's turn-rate filters tuned for this object (16 cm/s held) as the peers are, by deploy/tune_estimator.py
# on seeds 1000-1009 (the defaults are tuned for the closed-loop episodes, whose objects change speed: see
# TrackerConfig). The peer table runs both, "ekf" (defaults) and "ekf-paper" (these).
PAPER_TUNED = {"q_speed": 3e-6, "q_turn_rate": 8e-3}
PEER_TABLE_FILTERS = "ekf,ukf,cv,ekf-paper,ukf-paper"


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


def measured_run(seed: int, duration: float, rate_hz: float, sigma: float = SIGMA, objects: str = "paper"):
    """Truth on the grid, and the camera ticks (grid indices) with their measurements."""
    rng, truth = truth_run(seed, duration, objects)
    ticks = np.arange(0, round(duration / GRID_DT), round(1.0 / rate_hz / GRID_DT))
    return truth, ticks, synthetic.measure(rng, truth[ticks], sigma)


def truth_run(seed: int, duration: float, objects: str = "paper"):
    """``objects`` "paper": the bench's object (16 cm/s, +-12 deg/s); "generator" and "hard": the closed-loop
    episodes' classes (``deploy.generator.CLASSIC`` and ``HARD``: speed and turn rate change at every leg)."""
    rng = np.random.default_rng(seed)
    if objects in EPISODE_OBJECTS:
        legs = generator_legs(rng, duration + AHEAD_S + 1.0, EPISODE_OBJECTS[objects])
    else:
        legs = synthetic.random_legs(rng, duration + AHEAD_S + 1.0, SPEED, MAX_TURN_RATE)
    pose0 = [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi)]
    return rng, synthetic.leg_truth(pose0, legs, duration + AHEAD_S + 1.0, GRID_DT)


#: ``objects`` names of the closed-loop generators' object classes
EPISODE_OBJECTS = {"generator": CLASSIC, "hard": HARD}
OBJECTS = ("paper", *EPISODE_OBJECTS)


def generator_legs(rng, duration: float, g: GeneratorRanges = CLASSIC) -> list:
    """Legs of a closed-loop generator's ranges (speed m/s, turn rate rad/s), covering ``duration``."""
    legs, total = [], 0.0
    while total < duration:
        length = float(rng.uniform(*g.leg_duration))
        turn = np.radians(rng.uniform(-g.turn_rate_deg, g.turn_rate_deg))
        legs.append((length, float(rng.uniform(*g.speed)), float(turn)))
        total += length
    return legs


def run_once(
    cfg: TrackerConfig, rate_hz: float, delay_s: float, seed: int, duration: float, sigma=SIGMA, peer=None,
    objects="paper",
) -> Errors:  # fmt: skip
    """One run; ``peer`` (a ``bench_peers`` name) runs that filter instead of the project's ``cfg.filter``."""
    truth, ticks, z = measured_run(seed, duration, rate_hz, sigma, objects)
    R = sigma**2 * np.eye(2)
    lag = round(delay_s / GRID_DT)
    ahead = round(AHEAD_S / GRID_DT)
    k_ahead = round(AHEAD_S / cfg.path_dt)
    dof = 4 if (peer or cfg.filter) in ("cv", "ss-cv") else 5
    tracker = bench_peers.PeerTracker(peer, cfg, k_ahead + 1) if peer else ObjectTracker(cfg)
    out, started = Errors(), None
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


def update_cost_us(cfg: TrackerConfig, rate_hz: float, batches: int = 9, peer=None) -> float:
    """Mean cost of an in-order ``update`` over one 20 s run, best of several batches."""
    _, ticks, z = measured_run(0, 20.0, rate_hz)
    best = float("inf")
    for _ in range(batches):
        tracker = bench_peers.PeerTracker(peer, cfg, 2) if peer else ObjectTracker(cfg)
        t0 = time.perf_counter()
        for i, zk in zip(ticks, z):
            tracker.update(i * GRID_DT, zk, R)
        best = min(best, time.perf_counter() - t0)
    return best / len(ticks) * 1e6


def reference_us() -> float:
    """A fixed pure-Python workload, to scale the timings: ~10 us on a current desktop core."""
    return min(timeit.repeat("sum(range(1000))", number=2000, repeat=5)) / 2000 * 1e6


def bench(
    cfg: TrackerConfig, rate_hz: float, delay_s: float, runs: int, duration: float, sigma=SIGMA, peer=None, seed0=0,
    objects="paper",
) -> dict:  # fmt: skip
    total = Errors()
    for seed in range(seed0, seed0 + runs):
        total.extend(run_once(cfg, rate_hz, delay_s, seed, duration, sigma, peer, objects))
    dof = 4 if (peer or cfg.filter) in ("cv", "ss-cv") else 5
    band = chi2.ppf([0.025, 0.975], runs * dof) / runs
    return {**total.summary(), "nees_band": [float(b) for b in band], "nees_dof": dof}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--filters", default="ekf,ukf,cv")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--peers", action="store_true", help="the peer table (Stone Soup beside the project's filters)")
    ap.add_argument("--seed0", type=int, default=0, help="first seed (tuning used 1000 on)")
    ap.add_argument("--variants", help="peer table variants as rate:sigma,... (default 10:0.01,10:0.03,20:0.01)")
    args = ap.parse_args(argv)
    reference = reference_us()
    if not args.json:
        print(f"reference: sum(range(1000)) takes {reference:.1f} us here (~10 us on a current desktop core)")
    if args.peers:
        return peer_table(args, reference)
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


def peer_table(args, reference: float) -> int:
    """pos RMSE, 1 s RMSE, NEES and us/update of every filter, project's and peers', in the three VARIANTS."""
    peers = list(bench_peers.PEERS) if bench_peers.available() else []
    if not peers:
        print(f"peers skipped: {bench_peers.why_unavailable()}", file=sys.stderr if args.json else sys.stdout)
    rows = []
    variants = [tuple(map(float, v.split(":"))) for v in args.variants.split(",")] if args.variants else VARIANTS
    names = args.filters if args.filters != "ekf,ukf,cv" else PEER_TABLE_FILTERS
    for rate, sigma in variants:
        for name in [*names.split(","), *peers]:
            peer = name if name in bench_peers.PEERS else None
            base, _, tuned = name.partition("-")
            cfg = TrackerConfig() if peer else TrackerConfig(filter=base, **(PAPER_TUNED if tuned else {}))
            cost = update_cost_us(cfg, rate, batches=3, peer=peer)
            r = bench(cfg, rate, 0.0, args.runs, args.duration, sigma, peer, args.seed0)
            rows.append({"filter": name, "rate_hz": rate, "sigma_m": sigma, **r, "us_per_update": cost})
            if not args.json:
                print(_peer_line(rows[-1]), flush=True)
    if args.json:
        print(json.dumps({"reference_us": reference, "peers_skipped": not peers, "results": rows}, indent=1))
    return 0


def _peer_line(r: dict) -> str:
    return (
        f"{r['rate_hz']:4.0f} Hz {r['sigma_m'] * 100:3.0f} cm  {r['filter']:10s} pos {r['pos_rmse_m'] * 100:6.3f} cm  "
        f"1 s {r['pred1s_rmse_m'] * 100:6.3f} cm  NEES {r['nees_mean']:6.2f} (dof {r['nees_dof']})  "
        f"{r['us_per_update']:6.0f} us/update"
    )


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
