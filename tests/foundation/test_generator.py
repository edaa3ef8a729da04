"""The bench's scenario generators (deploy/generator.py): the hard one covers its stated ranges, every scenario
loads as a valid scenario file, feasible ones are catchable by construction, and classic is what it always was."""

import math

import numpy as np
import pytest

from deploy.evaluation.metrics import scheduled_object
from deploy.evaluation.oracle import lower_bound
from deploy.generator import CLASSIC, HARD, SECTORS, pursuit_time_s, ranges_for, scenario_dict, write_scenarios
from services.common.config import load_scenario, scenario_from_dict

SEEDS = range(1, 201)
BASE = load_scenario()


def _relative_bearing(d: dict) -> float:
    """The object's start bearing from the robot's heading, degrees in [-180, 180)."""
    x, y, _ = d["object"]["pose"]
    return math.remainder(math.degrees(math.atan2(y, x)) - d["robot"]["pose"][2], 360.0)


def _bound(sc) -> float | None:
    times = np.arange(0.0, sc.time_limit_s + 1e-9, sc.clock.tick_s)
    xy, heading = scheduled_object(sc, times)
    return lower_bound(times, xy, heading, sc.robot_pose, 0.0, sc.limits, sc.geometry, heading_allowance=math.pi)


@pytest.fixture(scope="module")
def hard() -> list[dict]:
    return [scenario_dict(seed, HARD) for seed in SEEDS]


def test_hard_scenarios_cover_the_stated_ranges(hard):
    distances = [math.hypot(*d["object"]["pose"][:2]) for d in hard]
    legs = [leg for d in hard for leg in d["object"]["legs"]]
    speeds, turns, durations = ([leg[i] for leg in legs] for i in (1, 2, 0))
    assert 0.5 <= min(distances) < 0.6 and 2.4 < max(distances) <= 2.5
    assert 0.0 <= min(speeds) < 0.01 and 0.15 < max(speeds) <= 0.16  # still legs up to full speed
    assert -25.0 <= min(turns) < -24.0 and 24.0 < max(turns) <= 25.0
    assert min(durations) >= 2.0 and max(durations) <= 10.0
    assert {len(d["object"]["legs"]) for d in hard} == set(range(3, 9))
    assert all(d["time_limit_s"] == 120.0 and d["name"] == f"hard-{d['seed']}" for d in hard)
    # any bearing, in turn ahead, left, behind and right of the robot: every four seeds start beside and behind
    bearings = [_relative_bearing(d) for d in hard]
    for d, rel in zip(hard, bearings, strict=True):
        centre = 90.0 * (d["seed"] % len(SECTORS))
        assert abs(math.remainder(rel - centre, 360.0)) <= 45.0 + 1e-6
    assert np.histogram(bearings, bins=8, range=(-180, 180))[0].min() >= 15  # spread all round
    behind = [abs(b) > 135.0 for b in bearings]
    beside = [45.0 < abs(b) <= 135.0 for b in bearings]
    assert sum(behind) == pytest.approx(len(hard) / 4, abs=1) and sum(beside) == pytest.approx(len(hard) / 2, abs=1)
    # any heading: towards the robot, away from it and across
    los = [math.remainder(d["object"]["pose"][2] - math.degrees(math.atan2(-d["object"]["pose"][1],
                                                                           -d["object"]["pose"][0])), 360.0)
           for d in hard]  # fmt: skip
    assert np.histogram(los, bins=4, range=(-180, 180))[0].min() >= 30


def test_hard_scenarios_load_as_valid_scenario_files(tmp_path, hard):
    for path in write_scenarios(tmp_path, range(1, 41), HARD):
        sc = load_scenario(path)
        assert path.name == f"hard-{sc.seed:05d}.toml" and sc.time_limit_s == 120.0
    for d in hard:
        sc = scenario_from_dict(d)
        assert sc.v_max == BASE.v_max and sc.a_max == BASE.a_max and sc.camera.mode == "render"
        assert sc.object_drive == BASE.object_drive  # the object's body and motor: the scenario defaults


def test_feasible_means_slower_than_the_robot_and_catchable_within_the_limit(hard):
    assert max(leg[1] for d in hard for leg in d["object"]["legs"]) < BASE.v_max
    assert pursuit_time_s(HARD, BASE.v_max, BASE.a_max, BASE.geometry) == pytest.approx(67.8, abs=0.1)
    assert pursuit_time_s(HARD, BASE.v_max, BASE.a_max, BASE.geometry) < HARD.time_limit_s
    for d in hard[:60]:
        bound = _bound(scenario_from_dict(d))
        assert bound is not None and bound < 68.0  # the oracle bound never exceeds the pursuit time


def test_infeasible_objects_are_faster_and_run_away():
    ranges = ranges_for("hard", infeasible_fraction=1.0)
    for seed in range(1, 21):
        d = scenario_dict(seed, ranges)
        ((duration, speed, turn),) = d["object"]["legs"]
        x, y, heading = d["object"]["pose"]
        assert d["name"].endswith("-infeasible") and speed > BASE.v_max and turn == 0.0 and duration == 120.0
        assert math.remainder(heading - math.degrees(math.atan2(y, x)), 360.0) == pytest.approx(0.0, abs=1e-2)
        assert _bound(scenario_from_dict(d)) is None


def test_classic_is_the_earlier_generator_and_flags_override_either():
    assert ranges_for("classic") == CLASSIC and CLASSIC.time_limit_s == 60.0 and CLASSIC.distance == (0.8, 2.0)
    d = scenario_dict(3, CLASSIC)
    assert d["name"] == "gen-3" and d["time_limit_s"] == 60.0 and 2 <= len(d["object"]["legs"]) <= 5
    r = ranges_for("hard", distance=(1.0, 1.5), turn_rate_deg=None, time_limit_s=90.0)
    assert r.distance == (1.0, 1.5) and r.turn_rate_deg == 25.0 and r.time_limit_s == 90.0


@pytest.mark.parametrize(
    ("generator", "overrides", "says"),
    [
        ("fast", {}, "unknown generator"),
        ("hard", {"speed": (0.1, 0.2)}, "slower than the robot"),
        ("classic", {"distance": (2.0, 1.0)}, "MIN <= MAX"),
    ],
)
def test_bad_generator_settings_are_refused(generator, overrides, says):
    with pytest.raises(ValueError, match=says):
        ranges_for(generator, **overrides)
