"""The scenario loader: the paper's case loads; bad files name the key and the reason."""

import math
from pathlib import Path

import pytest

from services.common.config import PAPER_SCENARIO, ScenarioError, load_scenario, with_overrides

BASE = PAPER_SCENARIO.read_text()


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_paper_scenario_in_si_units():
    s = load_scenario()
    assert s.name == "paper-fig5" and s.robot_pose[:2] == (0.0, 0.0)
    assert s.robot_pose[2] == pytest.approx(math.radians(120.0))
    assert (s.v_max, s.a_max) == (0.20, 0.15)
    assert max(leg.speed for leg in s.object_legs) <= 0.16
    assert s.camera.mode == "render" and s.clock.mode == "lockstep"


@pytest.mark.parametrize(
    ("edit", "key", "reason"),
    [
        (lambda t: t.replace("v_max = 0.20\n", ""), "robot.v_max", "missing"),
        (lambda t: t.replace("v_max = 0.20", 'v_max = "fast"'), "robot.v_max", "Expected `float`"),
        (lambda t: t.replace("v_max = 0.20", "v_max = -0.2"), "robot.v_max", "> 0"),
        (lambda t: t.replace('mode = "render"', 'mode = "fisheye"'), "camera.mode", "render"),
        (lambda t: t.replace("[8.0, 0.16, 4.0]", "[8.0, -0.16, 4.0]"), "object.legs[0][1]", "speed"),
        (lambda t: t.replace("[8.0, 0.16, 4.0]", "[0.0, 0.16, 4.0]"), "object.legs[0][0]", "duration"),
        (lambda t: t.replace("seed = 7", "seed = 7\nsede = 8"), "sede", "unknown key"),
        (
            lambda t: t + '\n[faults."estimator"]\ndelay_ms = 5\n',
            "faults.estimator",
            "<receiving service>/<topic>",
        ),
        (
            lambda t: t + '\n[faults."estimator/detection"]\ndrop = 1.5\n',
            "faults.estimator/detection.drop",
            "<=",
        ),
        (lambda t: t.replace("name = ", "name == "), "(syntax)", ""),
    ],
)
def test_bad_files_name_the_key(tmp_path, edit, key, reason):
    path = _write(tmp_path, edit(BASE))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key == key
    assert reason in info.value.reason
    assert str(path) in str(info.value)


def test_missing_file():
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario("/nonexistent/scenario.toml")


def test_overrides_revalidate_and_round_trip_through_json(tmp_path):
    from deploy.choices import check_choices
    from services.common.config import dump_scenario

    s = with_overrides(load_scenario(), **{"seed": 3, "planner.name": "paper", "camera.mode": "model"})
    assert (s.seed, s.planner.name, s.camera.mode) == (3, "paper", "model")
    again = load_scenario(dump_scenario(s, tmp_path / "scenario.json"))
    assert again == s
    with pytest.raises(ScenarioError, match=r"planner\.name"):
        check_choices(with_overrides(s, **{"planner.name": "teleport"}), "s.toml")
