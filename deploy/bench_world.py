"""Bench the world alone: physics steps per second and render time per frame for the paper's scene.

    python -m deploy.bench_world [--ticks N] [--frames N]

Prints, for the paper's scenario: raw PyBullet steps per second of this scene, the world's own physics rate
(its control-tick work included: limits, joint set-points, the object's motor), the camera frame time at 160x120
and 320x240 (TinyRenderer plus the painted floor), and the lockstep speed of a whole tick (physics + one camera
frame + messages) as a multiple of real time. One process, one core: the figures are what a world node spends.
"""

from __future__ import annotations

import argparse
import time

from services.common.config import load_scenario, with_overrides
from sim import camera as cam
from sim.world import World


def _per_second(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - t0)


def _drive(world: World) -> None:
    world.command_wheels(0.15, 0.2)
    world.step()


def bench_physics(ticks: int) -> tuple[float, float]:
    """(raw stepSimulation per second, world physics substeps per second through World.step)."""
    with World(with_overrides(load_scenario(), **{"camera.mode": "model"})) as world:
        raw = _per_second(world._p.stepSimulation, ticks * world._substeps)
        ticks_per_s = _per_second(lambda: _drive(world), ticks)
        return raw, ticks_per_s * world._substeps


def bench_camera(width: int, height: int, frames: int) -> tuple[float, float]:
    """(ms per rendered frame, lockstep real-time factor of step + observe) at one resolution."""
    sc = with_overrides(load_scenario(), **{"camera.width": width, "camera.height": height})
    with World(sc) as world:
        pose = world._camera_pose()
        render_ms = 1000.0 / _per_second(lambda: cam.render(world._p, world._k, pose, world._floor_look), frames)

        def tick():
            _drive(world)
            world.observe()

        factor = _per_second(tick, frames) * sc.clock.tick_s
        return render_ms, factor


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=400, help="control ticks for the physics figure")
    ap.add_argument("--frames", type=int, default=200, help="frames per resolution")
    args = ap.parse_args(argv)
    raw, stepped = bench_physics(args.ticks)
    print("scene: paper-fig5 (robot with arm + mast, object, floor), physics 240 Hz, tick 50 ms")
    print(f"physics: {raw:8.0f} steps/s raw stepSimulation, {stepped:8.0f} steps/s through World.step")
    for width, height in ((160, 120), (320, 240)):
        render_ms, factor = bench_camera(width, height, args.frames)
        print(
            f"camera {width}x{height}: {render_ms:6.2f} ms/frame render; "
            f"lockstep tick (step + observe) {factor:5.1f}x real time"
        )


if __name__ == "__main__":
    main()
