"""Seeded random scenarios for benches: feasible chases and infeasible ones, with the ranges as parameters.

Two generators (``GENERATORS``, ``capture bench --generator``):

- ``hard`` (the bench's default): the object starts 0.5-2.5 m away, in one of four 90-degree sectors around the
  robot's heading taken in turn by seed (ahead, left, behind, right, uniform within the sector: every bearing,
  and every run of four seeds has a start beside and one behind the robot), with any heading, and moves in 3-8
  legs of 2-10 s at 0-0.16 m/s (a still leg turns on the spot) turning at up to +-25 deg/s; 120 s limit.
- ``classic`` (the generator the bench had before): 0.8-2.0 m at a uniform bearing, any heading, 2-5 legs of 3-10
  s at 0.04-0.16 m/s and up to +-20 deg/s; 60 s limit. Same seed, same scenario as it always gave.

Feasible: every leg of the object is slower than the robot (at most ``speed[1]``, which must be below the robot's
v_max: 0.16 against 0.20 m/s). That is what guarantees a capture is possible: pursuing along the line of sight the
robot closes in at v_max - speed[1] or faster, so after turning on the spot to face the object (pi b / v_max) and
ramping up (v_max / a_max) it has the object within the gripper's reach r within

    T_pursuit = t_turn + t_ramp + (distance[1] + speed[1] (t_turn + t_ramp) - r) / (v_max - speed[1])

(:func:`pursuit_time_s`: 68 s for ``hard``, 55 s for ``classic``), inside the time limit; the oracle bound, on the
scheduled path, is never later. Infeasible (``infeasible_fraction``): the object is faster than the robot and runs
straight away from it, so no controller can catch it before the time limit.
Angles are degrees here: this writes the human-edge TOML format.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from services.common.config import PAPER_SCENARIO, load_scenario

from .toml_out import to_toml

SECTORS = ("ahead", "left", "behind", "right")  # the hard generator's start sector, by seed % 4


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
    generator: str = "classic"  # "classic": uniform bearing; "hard": the start sector goes round with the seed


CLASSIC = GeneratorRanges()
HARD = GeneratorRanges(
    distance=(0.5, 2.5), speed=(0.0, 0.16), turn_rate_deg=25.0, leg_duration=(2.0, 10.0), legs=(3, 8),
    time_limit_s=120.0, generator="hard",
)  # fmt: skip
GENERATORS = {"hard": HARD, "classic": CLASSIC}


def ranges_for(generator: str, **overrides) -> GeneratorRanges:
    """The named generator's ranges with the given fields replaced (None leaves a field as the generator has it).

    Raises ValueError for an unknown name, for feasible objects not slower than the robot, and for ranges out of
    order; warns on stderr when the pursuit time (module docstring) does not fit in the time limit.
    """
    if generator not in GENERATORS:
        raise ValueError(f"--generator: unknown generator {generator!r}; generators are {', '.join(GENERATORS)}")
    ranges = replace(GENERATORS[generator], **{k: v for k, v in overrides.items() if v is not None})
    base = load_scenario(PAPER_SCENARIO)
    for name in ("distance", "speed", "leg_duration"):
        lo, hi = getattr(ranges, name)
        if not 0.0 <= lo <= hi:
            raise ValueError(f"--{name.replace('_', '-')}: need 0 <= MIN <= MAX, got {lo:g} {hi:g}")
    if ranges.speed[1] >= base.v_max:
        raise ValueError(f"--speed: feasible objects must be slower than the robot (v_max {base.v_max:g} m/s), "
                         f"got up to {ranges.speed[1]:g} m/s; use --infeasible-fraction for faster ones")  # fmt: skip
    pursuit = pursuit_time_s(ranges, base.v_max, base.a_max, base.geometry)
    if pursuit > ranges.time_limit_s:
        print(f"capture bench: warning: a feasible object may need {pursuit:.0f} s of pursuit, more than the "
              f"{ranges.time_limit_s:g} s limit", file=sys.stderr)  # fmt: skip
    return ranges


def ranges_of(args) -> GeneratorRanges:
    """The ranges that ``capture bench`` / ``capture stress`` flags ask for (--generator and its overrides)."""
    return ranges_for(
        args.generator, distance=_pair(args.distance), speed=_pair(args.speed), turn_rate_deg=args.turn_rate,
        infeasible_fraction=args.infeasible_fraction, time_limit_s=args.time_limit, camera_mode=args.camera_mode,
    )  # fmt: skip


def _pair(values) -> tuple[float, float] | None:
    return None if values is None else (float(values[0]), float(values[1]))


def pursuit_time_s(ranges: GeneratorRanges, v_max: float, a_max: float, geometry) -> float:
    """Time by which a robot pursuing along the line of sight has any feasible object within reach (docstring)."""
    t_turn = math.pi * geometry.half_track / v_max
    t_ramp = v_max / a_max
    head_start = ranges.distance[1] + ranges.speed[1] * (t_turn + t_ramp) - geometry.reach_max
    return t_turn + t_ramp + max(head_start, 0.0) / (v_max - ranges.speed[1])


def scenario_dict(seed: int, ranges: GeneratorRanges) -> dict:
    """One scenario (file form) from its seed."""
    if ranges.generator == "hard":
        return _hard_dict(seed, ranges)
    rng = np.random.default_rng([seed, 0x5CE7])
    robot_heading = rng.uniform(-180, 180)
    distance = rng.uniform(*ranges.distance)
    bearing = rng.uniform(-math.pi, math.pi)
    return _scenario(f"gen-{seed}", seed, rng, ranges, robot_heading, distance, bearing)


def _hard_dict(seed: int, ranges: GeneratorRanges) -> dict:
    rng = np.random.default_rng([seed, 0x4A2D])
    robot_heading = rng.uniform(-180, 180)
    distance = rng.uniform(*ranges.distance)
    relative = math.radians(90.0 * (seed % len(SECTORS)) + rng.uniform(-45.0, 45.0))  # from the robot's heading
    bearing = math.radians(robot_heading) + relative
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    return _scenario(f"hard-{seed}", seed, rng, ranges, robot_heading, distance, bearing)


def _scenario(name, seed, rng, ranges: GeneratorRanges, robot_heading, distance, bearing) -> dict:
    base = load_scenario(PAPER_SCENARIO)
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
        "name": f"{name}{'-infeasible' if infeasible else ''}",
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
    prefix = "hard" if ranges.generator == "hard" else "gen"
    for seed in seeds:
        path = folder / f"{prefix}-{seed:05d}.toml"
        path.write_text(to_toml(scenario_dict(seed, ranges)))
        paths.append(path)
    return paths
