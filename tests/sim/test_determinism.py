"""Same scenario and seed => bit-identical world outputs; the model camera's noise comes from the seed."""

from __future__ import annotations

import math

import msgspec
import numpy as np

from sim.world import World

from .helpers import scenario


def run(sc, ticks: int = 60) -> list[bytes]:
    out = []
    with World(sc) as world:
        for k in range(ticks):
            world.command_wheels(0.08 + 0.001 * k, 0.12)
            world.command_pan_tilt(-0.4 + 0.01 * k, -0.3)
            world.step()
            out += [msgspec.msgpack.encode(m) for m in (*world.observe(), *world.events())]
    return out


def projected_noise(sc, ticks: int = 60) -> np.ndarray:
    gaps = []
    with World(sc) as world:
        for _ in range(ticks):
            world.step()
            _, frame, truth = world.observe()
            if frame.projected is not None:
                gaps.append(np.subtract(frame.projected, truth.object_pixel))
    return np.array(gaps)


def test_same_seed_gives_identical_messages():
    assert run(scenario(seed=3)) == run(scenario(seed=3))


def test_model_noise_depends_on_the_seed_and_has_the_scenario_std():
    a, b = projected_noise(scenario(seed=3)), projected_noise(scenario(seed=4))
    assert len(a) == len(b) > 40
    assert not np.array_equal(a, b)
    std = scenario().camera.pixel_noise_px
    assert math.isclose(a.std(), std, rel_tol=0.3) and abs(a.mean()) < std / 2


def test_zero_noise_gives_the_exact_projection():
    assert np.abs(projected_noise(scenario(**{"camera.pixel_noise_px": 0.0}))).max() == 0.0
