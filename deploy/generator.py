"""Seeded random scenarios for benches: feasible chases and infeasible ones, with the ranges as parameters.

Feasible: the object is slower than the robot, starts ``distance`` away at any bearing, any heading, and moves in
legs of piecewise constant speed and turn rate. Infeasible: the object is faster than the robot and runs
straight away from it, so no controller can catch it before the time limit.
Angles are degrees here: this writes the human-edge TOML format.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from services.common.config import PAPER_SCENARIO, load_scenario

from .toml_out import to_toml


@dataclass(frozen=True)
class GeneratorRanges:
    distance: tuple[float, float] = (0.8, 2.0)  # m, object start from the robot
    speed: tuple[float, float] = (0.04, 0.16)  # m/s, feasible objects
    turn_rate_deg: float = 20.0  # |turn rate| <= this, deg/s
    leg_duration: tuple[float, float] = (3.0, 10.0)
    legs: tuple[int, int] = (2, 5)
    infeasible_fraction: float = 0.0
    infeasible_speed: tuple[float, float] = (0.24, 0.30)
    time_limit_s: float = 60.0
    camera_mode: str = "render"


def scenario_dict(seed: int, ranges: GeneratorRanges) -> dict:
    """One scenario (file form) from its seed."""
    rng = np.random.default_rng([seed, 0x5CE7])
    base = load_scenario(PAPER_SCENARIO)
    robot_heading = rng.uniform(-180, 180)
    distance = rng.uniform(*ranges.distance)
    bearing = rng.uniform(-math.pi, math.pi)
    ox, oy = distance * math.cos(bearing), distance * math.sin(bearing)
    infeasible = rng.random() < ranges.infeasible_fraction
    if infeasible:
        heading = math.degrees(bearing)
        legs = [[ranges.time_limit_s, float(rng.uniform(*ranges.infeasible_speed)), 0.0]]
    else:
        heading = rng.uniform(-180, 180)
        legs = [
            [float(rng.uniform(*ranges.leg_duration)), float(rng.uniform(*ranges.speed)),
             float(rng.uniform(-ranges.turn_rate_deg, ranges.turn_rate_deg))]
            for _ in range(int(rng.integers(ranges.legs[0], ranges.legs[1] + 1)))
        ]  # fmt: skip
    return {
        "name": f"gen-{seed}{'-infeasible' if infeasible else ''}",
        "seed": seed,
        "time_limit_s": ranges.time_limit_s,
        "clock": {"mode": "lockstep", "tick_s": base.clock.tick_s},
        "robot": {"pose": [0.0, 0.0, round(robot_heading, 3)], "v_max": base.v_max, "a_max": base.a_max,
                  "wheel_base": base.geometry.wheel_base},
        "object": {"pose": [round(ox, 4), round(oy, 4), round(heading, 3)], "legs": legs},
        "camera": {"mode": ranges.camera_mode, "width": base.camera.width, "height": base.camera.height},
    }  # fmt: skip


def write_scenarios(folder: Path, seeds, ranges: GeneratorRanges) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in seeds:
        path = folder / f"gen-{seed:05d}.toml"
        path.write_text(to_toml(scenario_dict(seed, ranges)))
        paths.append(path)
    return paths
