"""Perception bench: time per frame of each detector, and accuracy against the world's truth by range.

    .venv/bin/python -m deploy.bench_perception                # both tables
    .venv/bin/python -m deploy.bench_perception --no-world     # timing only (no pybullet)

**Timing** runs on synthetic frames (``services.perception.synthetic``: the object at known sub-pixel
positions, about 1 m away: 6 px at 160x120) moving along a random walk. ``track`` passes the previous
detection as the prediction (the normal case); ``search`` passes none (after a loss: the colour detector's
full frame, the block matcher's colour-seeded search). Frames are rendered before the clock starts; the figure
is wall time of ``detect`` alone, so it includes the detector's re-learning when it happens.

**Accuracy** renders with the world itself (PyBullet TinyRenderer): robot still, object still at a ground
range of 0.5, 1, 2, 3 m from the camera, the head pointed near it with a small jitter so the object lands at
varied sub-pixel places. Each frame goes through the ``Perception`` pipeline (the frame's own camera pose) and
is compared with the world's truth: pixel error against the segmentation-mask centroid, ground error against
the true position, and ``NEES = e^T S^-1 e`` of the ground error under the reported covariance (about 2 when
the covariance is honest, far above when it is over-confident).
"""

from __future__ import annotations

import argparse
import math
import time

import cv2
import numpy as np

from deploy.evaluation.synthetic_images import SquareObject, render_scene
from services.common.camera import Intrinsics
from services.perception.camera_model import pan_tilt_towards
from services.perception.detectors import DETECTORS, make_detector
from services.perception.pipeline import Perception, PerceptionConfig

RESOLUTIONS = ((160, 120), (320, 240))
RANGES_M = (0.5, 1.0, 2.0, 3.0)
VERTICAL_FOV = math.radians(60.0)


def _synthetic_sequence(width: int, height: int, frames: int, seed: int = 0):
    """(image, true pixel) of a 6 cm object ~1 m away wandering round the image centre."""
    rng = np.random.default_rng(seed)
    size = 6.0 * width / 160
    start = np.array([width / 2 + 0.37, height / 2 - 0.21])
    path = start + np.cumsum(rng.uniform(-0.8, 0.8, (frames, 2)), axis=0) * width / 160
    path = np.clip(path, [0.2 * width, 0.2 * height], [0.8 * width, 0.8 * height])
    return [(render_scene(width, height, [SquareObject(u, v, size)], seed=i), (u, v)) for i, (u, v) in enumerate(path)]


def _time_detector(name: str, sequence, gated: bool) -> dict:
    detector = make_detector(name)
    detector.detect(sequence[0][0])  # learn / warm up outside the clock
    times, errors, predicted = [], [], None
    for image, truth in sequence:
        start = time.perf_counter_ns()
        found = detector.detect(image, predicted if gated else None)
        times.append((time.perf_counter_ns() - start) / 1e6)
        errors.append(math.dist((found.u, found.v), truth) if found.found else math.inf)
        predicted = (found.u, found.v) if found.found else None
    times, errors = np.array(times), np.array(errors)
    finite = errors[np.isfinite(errors)]
    return {
        "mean": times.mean(),
        "p50": np.percentile(times, 50),
        "p95": np.percentile(times, 95),
        "found": np.isfinite(errors).mean(),
        "rms_px": math.sqrt(np.mean(finite**2)) if finite.size else math.nan,
    }


def timing_table(frames: int) -> None:
    print(f"\nTime per frame (ms), synthetic frames, {frames} per row, cv2 threads = {cv2.getNumThreads()}")
    print(f"{'detector':9} {'size':8} {'mode':7} {'mean':>6} {'p50':>6} {'p95':>6} {'found':>6} {'rms px':>7}")
    for width, height in RESOLUTIONS:
        sequence = _synthetic_sequence(width, height, frames)
        for name in sorted(DETECTORS):
            for gated in (True, False):
                r = _time_detector(name, sequence, gated)
                mode = "track" if gated else "search"
                print(
                    f"{name:9} {width}x{height:<4} {mode:7} {r['mean']:6.3f} {r['p50']:6.3f} {r['p95']:6.3f} "
                    f"{r['found']:6.1%} {r['rms_px']:7.3f}"
                )


def _world_frames(width: int, height: int, range_m: float, frames: int, seed: int):
    """(frame, truth) pairs from the world with the object ``range_m`` from the camera on the ground."""
    from services.common.config import load_scenario, with_overrides
    from sim.world import World

    rng = np.random.default_rng(seed)
    scenario = load_scenario()
    g = scenario.geometry
    bearing = rng.uniform(-0.3, 0.3)
    # the camera sits camera_forward ahead of the pivot: close enough at these ranges to aim from the pivot
    xy = (g.mast_x + range_m * math.cos(bearing), range_m * math.sin(bearing))
    overrides = {
        "camera.mode": "render",
        "camera.width": width,
        "camera.height": height,
        "robot.pose": [0.0, 0.0, 0.0],
        "object.pose": [xy[0], xy[1], float(rng.uniform(0.0, 90.0))],
        "object.legs": [[1000.0, 0.0, 0.0]],
    }
    pan, tilt = pan_tilt_towards((*xy, g.object_size / 2), (0.0, 0.0, 0.0), g)
    out = []
    with World(with_overrides(scenario, **overrides)) as world:
        for _ in range(frames):
            jitter = rng.uniform(-1.0, 1.0, 2) * 0.25 * VERTICAL_FOV / 2  # keeps the object in view
            world.command_pan_tilt(pan + jitter[0], tilt + jitter[1])
            for _ in range(4):  # 0.2 s: the head gets there
                world.step()
            _, frame, truth = world.observe()
            out.append((frame, truth))
    return out


def _measure(perception: Perception, frame, truth, range_m: float) -> dict | None:
    pose = (np.array(frame.cam_pos), np.array(frame.cam_rot).reshape(3, 3))
    result = perception.process(
        robot_pose=tuple(frame.robot_pose), pan=frame.pan, tilt=frame.tilt, dt=0.2, image=frame.image, cam_pose=pose
    )
    if truth.object_pixel is None:
        return None
    row = {"found": result.found}
    if result.found:
        m = result.measurement
        error = m.xy - np.array([truth.object_x, truth.object_y])
        row["px"] = math.dist(m.pixel, truth.object_pixel)
        row["ground"] = float(np.hypot(*error))
        row["nees"] = float(error @ np.linalg.solve(m.covariance, error))
        row["sigma"] = math.sqrt(np.linalg.eigvalsh(m.covariance).max())
    return row


def accuracy_table(frames: int) -> None:
    print(f"\nAccuracy against the world's truth (PyBullet render), {frames} frames per row")
    print(
        f"{'detector':9} {'size':8} {'range':>5} {'found':>6} {'px med':>7} {'px p95':>7} "
        f"{'gnd rms':>8} {'max sd':>7} {'NEES':>6}"
    )
    for width, height in RESOLUTIONS:
        k = Intrinsics.from_fov(width, height, VERTICAL_FOV)
        for i, range_m in enumerate(RANGES_M):
            frames_ = _world_frames(width, height, range_m, frames, seed=100 + i)
            for name in sorted(DETECTORS):
                perception = Perception(k, config=PerceptionConfig(detector=name))
                rows = [r for r in (_measure(perception, f, t, range_m) for f, t in frames_) if r is not None]
                hits = [r for r in rows if r["found"]]
                px = np.array([r["px"] for r in hits]) if hits else np.array([math.nan])
                ground = np.array([r["ground"] for r in hits]) if hits else np.array([math.nan])
                print(
                    f"{name:9} {width}x{height:<4} {range_m:5.1f} {len(hits) / max(1, len(rows)):6.1%} "
                    f"{np.median(px):7.3f} {np.percentile(px, 95):7.3f} {math.sqrt(np.mean(ground**2)):8.4f} "
                    f"{np.mean([r['sigma'] for r in hits]) if hits else math.nan:7.4f} "
                    f"{np.mean([r['nees'] for r in hits]) if hits else math.nan:6.2f}"
                )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=300, help="synthetic frames per timing row")
    parser.add_argument("--world-frames", type=int, default=25, help="world frames per accuracy row")
    parser.add_argument("--no-world", action="store_true", help="skip the accuracy table (needs pybullet)")
    parser.add_argument("--threads", type=int, default=None, help="cv2.setNumThreads before timing")
    args = parser.parse_args(argv)
    if args.threads is not None:
        cv2.setNumThreads(args.threads)
    timing_table(args.frames)
    if not args.no_world:
        accuracy_table(args.world_frames)


if __name__ == "__main__":
    main()
