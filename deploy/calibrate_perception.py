"""Calibrate the rendered perception pipeline's ground covariance against the world's truth.

    PYTHONPATH=. .venv/bin/python -m deploy.calibrate_perception          # writes services/perception/calibration.json
    PYTHONPATH=. .venv/bin/python -m deploy.calibrate_perception --check  # the committed table on fresh frames

The world is driven directly (no bus, no processes), in render mode at the scenario's camera, and every frame goes
through ``Perception`` (the detector tracking from frame to frame, the frame's own camera pose). Two sources:

- **grid**: robot still, object still at ground ranges ``GRID_RANGES_M`` from the camera at a random bearing, the
  head aimed off the object by a random fraction of the half field of view, so the object lands anywhere in the
  image, up to and past its border (partial views); within ``ARM_NEAR_M`` the arm is moved to random poses
  (joints within their limits), so some frames have the object partly hidden by it.
- **chases**: the object on the bench generator's legs (speed 0.04-0.16 m/s, turn rate within 20 deg/s), the
  robot driving at it with a plain pursuit law until it is ``CHASE_STOP_M`` away and the head following
  perception's own pan/tilt output, the arm moved to random poses once the object is near. These give the
  error's time structure: the autocorrelation of the normalised along/across-ray errors, fitted to
  ``share * exp(-lag / time_s)``.

Each found frame's error against ``Truth.object_x/y`` is split along and across the camera's ground ray, and
binned by range (``RANGE_EDGES_M``). A bin's sigma is its RMS (bias included); errors above ``OUTLIER_M`` (a
detector locked on something else) are left out and counted; a bin with fewer than ``MIN_BIN`` samples is
dropped. Frames cut by the image border (``calibration.condition`` "edge") are few, so the edge bins are the clean
ones scaled per component by the edge frames' RMS normalised error (``edge_scale``, at least 1). The table
(``services.perception.calibration``) records what it is valid for: re-run this when the camera, the renderer,
the object or the detector changes.

Seeds: the grid and chases use seeds from ``--seed`` (default 9000), far from the benches' held-out episodes
(``capture bench --seed 500``); ``--check`` uses ``--seed + 1000``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from services.common.arm_body import ArmReading
from services.common.camera import Intrinsics
from services.common.config import load_scenario, with_overrides
from services.perception import calibration
from services.perception.camera_model import pan_tilt_towards
from services.perception.pipeline import Perception, PerceptionConfig

GRID_RANGES_M = (0.3, 0.4, 0.5, 0.65, 0.8, 1.0, 1.3, 1.7, 2.2, 2.8, 3.5)
RANGE_EDGES_M = (0.0, 0.35, 0.45, 0.57, 0.72, 0.9, 1.15, 1.5, 1.95, 2.5, 3.2, 6.0)
ARM_NEAR_M = 0.7
CHASE_STOP_M = 0.3
OUTLIER_M = 0.3
MIN_BIN = 12
MAX_LAG = 40  # frames (2 s at 20 Hz)


@dataclass
class Sample:
    sequence: int  # chase index, or -1 for grid frames
    frame: int
    range_m: float
    condition: str
    along: float  # m, error along the ground ray
    across: float  # m
    nis: float  # e^T Sigma^-1 e under the covariance the pipeline stated
    score: float = 1.0  # the detector's score


def _scenario(width: int, height: int, robot_pose, object_pose, legs):
    overrides = {
        "camera.mode": "render",
        "camera.width": width,
        "camera.height": height,
        "robot.pose": list(robot_pose),
        "object.pose": list(object_pose),
        "object.legs": [list(leg) for leg in legs],
        "time_limit_s": 1000.0,
    }
    return with_overrides(load_scenario(), **overrides)


def _sample(perception: Perception, frame, truth, dt: float, sequence: int, index: int):
    """Run one frame through the pipeline: (error sample, pipeline result), None when not found."""
    pose = (np.array(frame.cam_pos), np.array(frame.cam_rot).reshape(3, 3))
    result = perception.process(
        robot_pose=tuple(frame.robot_pose), pan=frame.pan, tilt=frame.tilt, dt=dt, image=frame.image, cam_pose=pose,
        arm=ArmReading.of(frame),
    )  # fmt: skip
    if not result.found:
        return None
    m = result.measurement
    true_xy = np.array([truth.object_x, truth.object_y])
    ray = true_xy - pose[0][:2]
    ray /= max(float(np.hypot(*ray)), 1e-9)
    error = m.xy - true_xy
    along = float(error @ ray)
    across = float(error @ np.array([-ray[1], ray[0]]))
    nis = float(error @ np.linalg.solve(m.covariance, error))
    return Sample(sequence, index, m.range_m, m.condition, along, across, nis, m.score), result


def _intrinsics(scenario) -> Intrinsics:
    return Intrinsics.from_fov(scenario.camera.width, scenario.camera.height, scenario.camera_fov)


def grid_samples(width: int, height: int, detector: str, seed: int, frames: int, table=None) -> list[Sample]:
    """The still grid (module docstring); ``table``: the calibration the pipeline states covariances with."""
    from sim.world import World

    rng = np.random.default_rng(seed)
    g = load_scenario().geometry
    out: list[Sample] = []
    for range_m in GRID_RANGES_M:
        for _ in range(frames):
            bearing = float(rng.uniform(-math.pi, math.pi))
            # the camera rides on the pan axis; aim from the head so the range is the camera's
            xy = (g.mast_x + range_m * math.cos(bearing), range_m * math.sin(bearing))
            sc = _scenario(width, height, (0.0, 0.0, 0.0), (*xy, float(rng.uniform(0, 90))), [(1000.0, 0.0, 0.0)])
            k = _intrinsics(sc)
            pan, tilt = pan_tilt_towards((*xy, g.object_size / 2), (0.0, 0.0, 0.0), g)
            hfov = 2 * math.atan(k.width / 2 / k.fx)
            with World(sc) as world:
                if range_m < ARM_NEAR_M:
                    q = rng.uniform(-g.joint_limit, g.joint_limit, 3) if rng.random() < 0.7 else np.zeros(3)
                    world.command_arm(list(q), g.gripper_open)
                off = rng.uniform(-1.0, 1.0, 2) * (hfov / 2, sc.camera_fov / 2) * 1.05
                world.command_pan_tilt(pan + off[0], tilt + off[1])
                for _ in range(30):  # 1.5 s: head and arm get there
                    world.step()
                perception = Perception(k, g, PerceptionConfig(detector=detector, calibration=table))
                _, frame, truth = world.observe()
                got = _sample(perception, frame, truth, 0.05, -1, len(out))
                if got is not None:
                    out.append(got[0])
    return out


def chase_samples(
    width: int, height: int, detector: str, seed: int, chases: int, seconds: float, table=None
) -> list[Sample]:
    """Pursuit chases with the head on perception's own pan/tilt output (module docstring); ``table`` as above."""
    from sim.world import World

    out: list[Sample] = []
    for i in range(chases):
        rng = np.random.default_rng([seed, i])
        distance, bearing = rng.uniform(0.8, 2.0), rng.uniform(-math.pi, math.pi)
        legs = [(rng.uniform(2.0, 5.0), rng.uniform(0.04, 0.16), rng.uniform(-20, 20)) for _ in range(6)]
        start = (distance * math.cos(bearing), distance * math.sin(bearing), rng.uniform(-180, 180))
        sc = _scenario(width, height, (0.0, 0.0, float(rng.uniform(-180, 180))), start, legs)
        g, k, tick = sc.geometry, _intrinsics(sc), sc.clock.tick_s
        perception = Perception(k, g, PerceptionConfig(detector=detector, calibration=table))
        with World(sc) as world:
            state, frame, truth = world.observe()
            pan, tilt = pan_tilt_towards((truth.object_x, truth.object_y, g.object_size / 2), (0, 0, state.heading), g)
            world.command_pan_tilt(pan, tilt)
            for _ in range(10):
                world.step()
            for n in range(round(seconds / tick)):
                state, frame, truth = world.observe()
                got = _sample(perception, frame, truth, tick, i, n)
                if got is not None:
                    out.append(got[0])
                    pt = got[1].pan_tilt
                else:
                    pt = perception.camera.update(None, frame.pan, frame.tilt, tick, None)
                world.command_pan_tilt(pt.pan, pt.tilt)
                dx, dy = truth.object_x - state.x, truth.object_y - state.y
                gap = math.hypot(dx, dy) - CHASE_STOP_M - g.mast_x
                turn = math.remainder(math.atan2(dy, dx) - state.heading, 2 * math.pi)
                v = float(np.clip(0.6 * gap, -0.05, 0.2)) * max(0.0, math.cos(turn))
                w = float(np.clip(1.5 * turn, -1.5, 1.5))
                world.command_wheels(v - w * g.wheel_base / 2, v + w * g.wheel_base / 2)
                if math.hypot(dx, dy) < ARM_NEAR_M and n % 30 == 0:
                    world.command_arm(list(rng.uniform(-1.5, 1.5, 3)), g.gripper_open)
                world.step()
    return out


def fit_bins(samples: list[Sample]) -> tuple[dict, dict, int]:
    """Clean range bins' RMS along/across; the edge condition's scale on them; the outliers left out.

    Edge frames are few (most of a cut-off object is not found at all), so they get no bins of their own: the
    edge scale per component is the RMS of their errors normalised by the clean sigma at their range.
    """
    good = [s for s in samples if math.hypot(s.along, s.across) <= OUTLIER_M]
    rows = []
    for lo, hi in itertools.pairwise(RANGE_EDGES_M):
        inside = [s for s in good if s.condition == "clean" and lo <= s.range_m < hi]
        if len(inside) < MIN_BIN:
            continue
        along = np.array([s.along for s in inside])
        across = np.array([s.across for s in inside])
        rows.append({
            "range_lo_m": float(lo), "range_hi_m": float(hi),
            "range_m": float(np.median([s.range_m for s in inside])), "n": len(inside),
            "sigma_along": max(float(np.sqrt(np.mean(along**2))), 1e-3),
            "sigma_across": max(float(np.sqrt(np.mean(across**2))), 1e-3),
            "bias_along": float(np.mean(along)), "bias_across": float(np.mean(across)),
        })  # fmt: skip
    clean = calibration.ErrorModel.from_dict({"valid_for": {}, "bins": {"clean": rows, "edge": rows},
                                              "correlation": {"time_s": 0.0, "share": 0.0}})  # fmt: skip
    edge = [s for s in good if s.condition == "edge"]
    scale = {"along": 1.0, "across": 1.0, "n": len(edge)}
    if len(edge) >= MIN_BIN:
        sig = np.array([clean.sigmas(s.range_m) for s in edge])
        err = np.array([(s.along, s.across) for s in edge])
        ratio = np.sqrt(np.mean((err / sig) ** 2, axis=0))
        scale.update(along=max(1.0, float(ratio[0])), across=max(1.0, float(ratio[1])))
    edge_rows = [dict(r, sigma_along=r["sigma_along"] * scale["along"],
                      sigma_across=r["sigma_across"] * scale["across"]) for r in rows]  # fmt: skip
    return {"clean": rows, "edge": edge_rows}, scale, len(samples) - len(good)


def fit_correlation(samples: list[Sample], model: calibration.ErrorModel, tick_s: float) -> dict:
    """Autocorrelation of the chases' normalised errors by lag, fitted to share * exp(-lag tick / time_s).

    Lags use consecutive found frames of one chase only (a gap breaks the run). The fit is least squares of
    log(rho) on lag over the lags whose rho is above 0.05, weighted to the short lags (they are the best known).
    """
    by_seq: dict[int, list[Sample]] = {}
    for s in samples:
        if s.sequence >= 0 and math.hypot(s.along, s.across) <= OUTLIER_M:
            by_seq.setdefault(s.sequence, []).append(s)
    num, den = np.zeros(MAX_LAG + 1), np.zeros(MAX_LAG + 1)
    for seq in by_seq.values():
        seq.sort(key=lambda s: s.frame)
        frames = np.array([s.frame for s in seq])
        z = []
        for s in seq:
            sa, sc = model.sigmas(s.range_m, s.condition)
            z.append((s.along / sa, s.across / sc))
        z = np.array(z)
        index = {f: j for j, f in enumerate(frames)}
        for lag in range(MAX_LAG + 1):
            pairs = [(j, index[f + lag]) for j, f in enumerate(frames) if f + lag in index]
            if not pairs:
                continue
            a, b = np.array(pairs).T
            num[lag] += float(np.sum(z[a] * z[b]))
            den[lag] += 2 * len(pairs)
    rho = num / np.maximum(den, 1) / (num[0] / max(den[0], 1))
    lags = np.arange(1, MAX_LAG + 1)
    use = lags[rho[1:] > 0.05]
    use = use[: np.argmax(np.diff(np.r_[use, 10**9]) > 1) + 1] if use.size else use  # the first unbroken run
    if use.size >= 2:
        w = 1.0 / use
        slope, intercept = np.polyfit(use, np.log(rho[use]), 1, w=np.sqrt(w))
        time_s = -tick_s / slope if slope < 0 else 0.0
        share = float(min(1.0, math.exp(intercept)))
    else:
        time_s, share = 0.0, 0.0
    return {"time_s": float(time_s), "share": share, "lag_s": [float(x) for x in np.arange(MAX_LAG + 1) * tick_s],
            "rho": [float(x) for x in rho]}  # fmt: skip


def nis_summary(samples: list[Sample], model: calibration.ErrorModel) -> dict:
    """Mean NIS (2 when honest) of the samples under the table, per condition and over all."""
    out = {}
    for name in (*calibration.CONDITIONS, "all"):
        chosen = [s for s in samples if name in ("all", s.condition)]
        values = []
        for s in chosen:
            sa, sc = model.sigmas(s.range_m, s.condition)
            values.append((s.along / sa) ** 2 + (s.across / sc) ** 2)
        out[name] = {"n": len(values), "mean_nis": float(np.mean(values)) if values else None,
                     "median_nis": float(np.median(values)) if values else None}  # fmt: skip
    return out


def build_table(args) -> dict:
    sc = load_scenario()
    width, height = sc.camera.width, sc.camera.height
    grid = grid_samples(width, height, args.detector, args.seed, args.grid_frames)
    chases = chase_samples(width, height, args.detector, args.seed + 1, args.chases, args.chase_s)
    print(f"grid frames found: {len(grid)}, chase frames found: {len(chases)}", file=sys.stderr)
    samples = grid + chases
    bins, edge_scale, outliers = fit_bins(samples)
    table = {
        "about": "Perception's ground error model (services/perception/calibration.py), written by "
        "deploy/calibrate_perception.py; re-run it when the camera, renderer, object or detector changes.",
        "rerun": "PYTHONPATH=. .venv/bin/python -m deploy.calibrate_perception",
        "valid_for": {
            "camera_mode": "render", "detector": args.detector, "width": width, "height": height,
            "vertical_fov_deg": round(math.degrees(sc.camera_fov), 6), "object_size_m": sc.geometry.object_size,
        },
        "seed": args.seed, "grid_frames_per_range": args.grid_frames, "chases": args.chases, "chase_s": args.chase_s,
        "samples": len(samples), "outliers_left_out": outliers, "outlier_m": OUTLIER_M,
        "bins": bins, "edge_scale": edge_scale,
        "correlation": {"time_s": 0.0, "share": 0.0},
    }  # fmt: skip
    model = calibration.ErrorModel.from_dict(table)
    table["correlation"] = fit_correlation(chases, model, sc.clock.tick_s)
    table["fit_nis"] = nis_summary([s for s in samples if math.hypot(s.along, s.across) <= OUTLIER_M], model)
    return table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=9000)
    parser.add_argument("--detector", default="blocks")
    parser.add_argument("--grid-frames", type=int, default=40, help="still frames per grid range")
    parser.add_argument("--chases", type=int, default=12)
    parser.add_argument("--chase-s", type=float, default=25.0)
    parser.add_argument("--out", type=Path, default=calibration.DEFAULT_PATH)
    parser.add_argument("--check", action="store_true", help="NIS of the committed table on fresh frames only")
    args = parser.parse_args(argv)
    if args.check:
        sc = load_scenario()
        model = calibration.load(args.out)
        w, h, table = sc.camera.width, sc.camera.height, str(args.out)
        grid = grid_samples(w, h, args.detector, args.seed + 1000, args.grid_frames, table)
        chases = chase_samples(w, h, args.detector, args.seed + 1001, args.chases, args.chase_s, table)
        good = [s for s in grid + chases if math.hypot(s.along, s.across) <= OUTLIER_M]
        stated = float(np.mean([s.nis for s in good]))
        print(json.dumps({"nis": nis_summary(good, model), "stated_mean_nis": stated,
                          "outliers": len(grid + chases) - len(good)}, indent=1))  # fmt: skip
        return 0
    table = build_table(args)
    args.out.write_text(json.dumps(table, indent=1) + "\n")
    corr = table["correlation"]
    print(f"wrote {args.out}: {table['samples']} samples, {table['outliers_left_out']} outliers left out; "
          f"correlation {corr['time_s']:.2f} s, share {corr['share']:.2f}; fit NIS {table['fit_nis']}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
