"""Grid search of process noise on the bench's object class, on tuning seeds the published figures do not use.

The object class is ``deploy/bench_estimator.py``'s: 16 cm/s, legs of constant turn rate uniform in +-12 deg/s
lasting 3-8 s, measured in the three peer-table variants (10 Hz 1 cm, 10 Hz 3 cm, 20 Hz 1 cm). Each setting is
scored by its position and 1 s prediction RMSE, each relative to the first setting of the grid, averaged over
the variants (S1):

    score = mean_variants (pos / pos_ref + pred1s / pred1s_ref) / 2

so a setting that trades one error for the other is not preferred. NEES is printed beside it. Seeds 1000 on
(``--seed0``) tune; the bench reports on 0 on.

    .venv/bin/python deploy/tune_estimator.py --filter ekf [--runs 10 --duration 60]
    .venv/bin/python deploy/tune_estimator.py --filter ss-ct-ukf [--runs 5 --duration 40]
"""

from __future__ import annotations

import argparse
import itertools
import sys

from deploy import bench_estimator as bench
from deploy import bench_peers
from services.estimator import TrackerConfig

# (q_speed or q_accel, q_turn_rate); the first entry is the reference of the score. The turn-rate filters, the
# project's and the peer's, are searched on the same grid: the bench's object holds its speed, so both prefer the
# smallest speed (acceleration) noise, and the grid's floor, 3e-6, is the same for both.
_SPEEDS = (1e-4, 3e-5, 1e-5, 3e-6)
_TURNS = (4e-3, 8e-3, 1.2e-2, 1.6e-2)
GRIDS = {
    "ekf": [(1e-4, 4e-3), *itertools.product(_SPEEDS, _TURNS)],
    "ukf": [(1e-4, 4e-3), *itertools.product(_SPEEDS, _TURNS)],
    "cv": [(3e-4, 0.0), (1e-4, 0.0), (1e-3, 0.0)],
    "ss-ct-ukf": [(1e-4, 4e-3), *itertools.product(_SPEEDS, _TURNS)],
}
# the closed-loop episodes' objects change speed at every leg, so their grid sits higher (docs/estimator.md)
EPISODE_GRID = [(3e-4, 1.6e-2), *itertools.product((1e-4, 3e-4, 1e-3), (8e-3, 1.6e-2, 3.2e-2, 6.4e-2))]


def evaluate(name, q, runs: int, duration: float, seed0: int, objects: str = "paper") -> list[dict]:
    out = []
    for rate, sigma in bench.VARIANTS:
        if name in bench_peers.PEERS:
            cfg, peer = TrackerConfig(), name
            bench_peers.PEER_Q[name] = q
        else:
            peer = None
            cfg = (
                TrackerConfig(filter=name, q_accel=q[0])
                if name == "cv"
                else TrackerConfig(filter=name, q_speed=q[0], q_turn_rate=q[1])
            )
        out.append(bench.bench(cfg, rate, 0.0, runs, duration, sigma, peer, seed0, objects))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--filter", default="ekf", choices=sorted(GRIDS))
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--seed0", type=int, default=1000)
    ap.add_argument("--objects", default="paper", choices=bench.OBJECTS, help="object class (see bench)")
    args = ap.parse_args(argv)
    ref, best = None, None
    episodes = args.objects in bench.EPISODE_OBJECTS and args.filter in ("ekf", "ukf")
    grid = EPISODE_GRID if episodes else GRIDS[args.filter]
    for q in dict.fromkeys(grid):  # the reference once
        res = evaluate(args.filter, q, args.runs, args.duration, args.seed0, args.objects)
        ref = ref or res
        score = sum(
            r["pos_rmse_m"] / f["pos_rmse_m"] + r["pred1s_rmse_m"] / f["pred1s_rmse_m"] for r, f in zip(res, ref)
        ) / (2 * len(res))
        cells = "  ".join(
            f"{r['pos_rmse_m'] * 100:.3f}/{r['pred1s_rmse_m'] * 100:.3f} cm NEES {r['nees_mean']:.2f}" for r in res
        )
        print(f"q = ({q[0]:.1e}, {q[1]:.1e})  score {score:.4f}  {cells}", flush=True)
        best = min(best or (score, q), (score, q))
    print(
        f"best for {args.filter}: q = {best[1]} (score {best[0]:.4f}; seeds {args.seed0}..{args.seed0 + args.runs - 1})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
