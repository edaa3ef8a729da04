"""What share of episodes a filter can put in the NEES band: synthetic tracks as long as a bench's, no simulator.

A bench judges the estimator by each episode's mean 5-D NEES (``nees_mean``, in [2.5, 8] in 90 % of episodes
for issue 15). A mean over a short track is a noisy figure even for a perfect filter: the errors of successive
estimates are correlated (the speed and turn rate are averaged over a second or more), so a 3 s track holds only
a few independent samples. This tool measures how far that alone goes, and how far the object's motion takes it:

- ``--truth walk``: the object moves as the filter's own model says (eq. 12-13: speed and turn rate random walks of
  the tracker's ``q_speed`` and ``q_turn_rate``), measured with white noise of the stated sigma. The filter is then
  consistent by construction, so the share it reaches is the band's ceiling at these track lengths.
- ``--truth hard``: the hard generator's legs (``deploy.generator.HARD``: speed and turn rate stepping at every
  2-10 s leg), the same white measurements: what the motion model's mismatch costs, before any camera.
- ``--truth recorded``: each episode's own recorded truth (its legs through the motor's dynamics, the pushes of
  the end game), from its first detection to its end, with the robot's pose for the contact law, the same white
  measurements every frame: what is left for the camera is the difference from the episode's own figure.

Each track runs the project's tracker with its defaults (``ObjectTracker``, initiation included) and is scored
like an episode: the mean NEES over its first N tracked estimates, for N = each episode's ``tracked_ticks`` in
the bench folder given (``--lengths``; recorded truth: all its tracked estimates), repeated ``--repeats`` times on
fresh seeds. Printed: the share in the band with its Wilson 95 % interval, the counts under and over, and the
share by quartile of track length.

    .venv/bin/python -m deploy.nees_band --lengths runs/bench --truth walk|hard|recorded [--repeats 3] [--sigma 0.004]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deploy.bench_estimator import GRID_DT, generator_legs
from deploy.evaluation import synthetic_tracks as synthetic
from deploy.evaluation.metrics import truth_state
from deploy.evaluation.stats import NEES_BAND, wilson_interval
from deploy.generator import HARD
from deploy.recorder import Recording
from services.common.config import parse_assignments
from services.estimator import ObjectTracker, TrackerConfig

TICK_S = 0.05  # the camera's frame period in an episode (20 Hz)
START_S = 3.0  # s of track before the first scored estimate may be needed: initiation takes 0.4 s and more
TRUTHS = ("walk", "hard", "recorded")


@dataclass(frozen=True)
class BandShare:
    """Per-track mean NEES, and the band's counts over them."""

    means: np.ndarray
    lengths: np.ndarray

    @property
    def inside(self) -> int:
        return int(np.sum(_in_band(self.means)))

    @property
    def under(self) -> int:
        return int(np.sum(self.means < NEES_BAND[0]))

    @property
    def over(self) -> int:
        return int(np.sum(self.means > NEES_BAND[1]))

    def by_length_quartile(self) -> list[float]:
        """The share in the band in each quarter of the tracks, shortest first."""
        quarters = np.array_split(np.argsort(self.lengths, kind="stable"), 4)
        return [float(np.mean(_in_band(self.means[q]))) for q in quarters if len(q)]


def _in_band(means: np.ndarray) -> np.ndarray:
    return (means >= NEES_BAND[0]) & (means <= NEES_BAND[1])


def truth_path(rng, truth: str, duration: float, cfg: TrackerConfig) -> np.ndarray:
    """States on the GRID_DT grid: the filter's own random walks, or the hard generator's legs."""
    pose = [0.0, 0.0, float(rng.uniform(-np.pi, np.pi))]
    if truth == "walk":
        speed = rng.uniform(*HARD.speed)  # drawn before the turn rate: the published figures' seeds
        x0 = np.array([*pose, speed, np.radians(rng.uniform(-HARD.turn_rate_deg, HARD.turn_rate_deg))])
        return synthetic.random_walk_truth(rng, x0, duration, GRID_DT, cfg.q_speed, cfg.q_turn_rate)
    if truth == "hard":
        return synthetic.leg_truth(pose, generator_legs(rng, duration, HARD), duration, GRID_DT)
    raise ValueError(f"truth: unknown {truth!r}; choose one of {', '.join(TRUTHS)}")


@dataclass(frozen=True)
class Track:
    """Truth at each frame (stamps, (K, 5) states) and, for a recorded one, the robot's pose there (or None)."""

    stamps: np.ndarray
    states: np.ndarray
    observers: list | None = None


def synthetic_track(rng, truth: str, n: int, cfg: TrackerConfig) -> Track:
    """A generated truth long enough for ``n`` tracked estimates, sampled at the frames (every TICK_S)."""
    states = truth_path(rng, truth, START_S + n * TICK_S, cfg)
    frames = np.arange(0, len(states), round(TICK_S / GRID_DT))
    return Track(frames * GRID_DT, states[frames])


def recorded_track(episode: Path) -> Track:
    """An episode's recorded truth from its first found detection on (Truth messages, tick order)."""
    rec = Recording(episode / "recording.mcap", skip=("camera",))
    first = min((d.tick for d in rec["detection"] if d.found), default=None)
    truth = sorted((t for t in rec["truth"] if first is not None and t.tick >= first), key=lambda t: t.tick)
    if not truth:
        raise ValueError(f"--truth recorded: {episode} has no truth after a detection")
    states = np.array([truth_state(t) for t in truth])
    observers = [(t.robot_x, t.robot_y, t.robot_heading) for t in truth]
    return Track(np.array([t.stamp for t in truth]), states, observers)


def track_mean_nees(track: Track, n: int | None, sigma: float, cfg: TrackerConfig, rng) -> float:
    """Mean 5-D NEES over the first ``n`` (None: all) tracked estimates, each frame measured with white noise of
    std ``sigma`` (nan if the track never started)."""
    z = synthetic.measure(rng, track.states, sigma)
    R = sigma**2 * np.eye(2)
    tracker, nees = ObjectTracker(cfg), []
    for k, stamp in enumerate(track.stamps):
        tracker.update(float(stamp), z[k], R, observer=None if track.observers is None else track.observers[k])
        e = tracker.estimate(float(stamp))
        if e.status in ("tracking", "coasting"):
            nees.append(synthetic.nees(e.state[:5], e.cov[:5, :5], track.states[k]))
            if len(nees) == n:
                break
    return float(np.mean(nees)) if nees else float("nan")


def band_share(folder: Path, truth: str, sigma: float, repeats: int, seed0: int = 0, cfg=None) -> BandShare:
    """Every episode of the bench ``folder`` once per repeat, each track on its own seed."""
    cfg = cfg or TrackerConfig()
    episodes = bench_episodes(folder)
    recorded = {ep: recorded_track(ep) for ep in episodes} if truth == "recorded" else {}
    means, seed = [], seed0
    for _ in range(repeats):
        for ep, n in episodes.items():
            rng = np.random.default_rng(seed)
            track = recorded[ep] if recorded else synthetic_track(rng, truth, n, cfg)
            means.append(track_mean_nees(track, None if recorded else n, sigma, cfg, rng))
            seed += 1
    return BandShare(np.array(means), np.array(list(episodes.values()) * repeats))


def bench_episodes(folder: Path) -> dict[Path, int]:
    """Every episode folder under a bench folder with the ``tracked_ticks`` of its report."""
    reports = sorted(folder.glob("episodes/*/*/report.json"))
    if not reports:
        raise FileNotFoundError(f"--lengths: no episodes/*/*/report.json under {folder}")
    out = {}
    for path in reports:
        ticks = json.loads(path.read_text()).get("estimator", {}).get("tracked_ticks")
        if ticks:
            out[path.parent] = int(ticks)
    if not out:
        raise ValueError(f"--lengths: no report under {folder} has estimator.tracked_ticks")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lengths", type=Path, required=True, help="a bench folder: its episodes' tracked_ticks")
    ap.add_argument("--truth", choices=TRUTHS, default="walk")
    ap.add_argument("--sigma", type=float, default=0.004, help="measurement noise per axis, m (stated and real)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a TrackerConfig setting")
    args = ap.parse_args(argv)
    if args.sigma <= 0 or args.repeats < 1:
        ap.error("--sigma must be > 0 and --repeats >= 1")
    try:
        cfg = TrackerConfig(**parse_assignments(args.set))
        r = band_share(args.lengths, args.truth, args.sigma, args.repeats, args.seed0, cfg)
    except (OSError, ValueError, TypeError) as exc:
        print(exc, file=sys.stderr)
        return 2
    lo, hi = wilson_interval(r.inside, len(r.means))
    share, median, (b0, b1) = r.inside / len(r.means), np.nanmedian(r.means), NEES_BAND
    print(f"{' '.join(args.set) or 'defaults'}; truth {args.truth}, sigma {args.sigma * 100:.1f} cm, "
          f"{len(r.means) // args.repeats} track lengths x {args.repeats}: in [{b0}, {b1}] {r.inside}/{len(r.means)} = "
          f"{share:.1%} [{lo:.3f}, {hi:.3f}], under {r.under}, over {r.over}, median {median:.2f}")  # fmt: skip
    print("by track length quartile (shortest first): " + " ".join(f"{s:.0%}" for s in r.by_length_quartile()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
