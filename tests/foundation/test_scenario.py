"""The scenario loader: the paper's case loads; bad files name the key and the reason."""

import math
import tomllib
from pathlib import Path

import pytest

from services.common.config import PAPER_SCENARIO, ScenarioError, load_scenario, scenario_from_dict, with_overrides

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
        (lambda t: t + '\n[planner]\nlockstep_solve = "later"\n', "planner.lockstep_solve", "in_tick"),
        (lambda t: t.replace("legs =", "motor_force_n = 0.0\nlegs ="), "object.motor_force_n", "> 0"),
        (lambda t: t.replace("legs =", "motor_torque_nm = -1\nlegs ="), "object.motor_torque_nm", "> 0"),
        (lambda t: t.replace("legs =", "mass_kg = 0.01\nlegs ="), "object.mass_kg", ">= 0.05"),
        # stronger than its weight: more traction than a floor gives, and a push at its top edge would tip it
        (lambda t: t.replace("legs =", "motor_force_n = 4.0\nlegs ="), "object.motor_force_n", "mass_kg * 9.81"),
    ],
)
def test_bad_files_name_the_key(tmp_path, edit, key, reason):
    path = _write(tmp_path, edit(BASE))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key == key
    assert reason in info.value.reason
    assert str(path) in str(info.value)


def test_the_object_drive_defaults_so_older_files_load_and_its_keys_convert():
    s = load_scenario()  # the paper's file names none of the drive's keys
    assert (s.object_drive.mass, s.object_drive.force, s.object_drive.torque) == (0.4, 3.0, 0.1)
    t = with_overrides(s, **{"object.mass_kg": 1.0, "object.motor_force_n": 8.0, "object.motor_torque_nm": 0.3})
    assert (t.object_drive.mass, t.object_drive.force, t.object_drive.torque) == (1.0, 8.0, 0.3)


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


# the 13 fields issue 17 found taking inf (and NaN legs), and the absurd values that crashed a process later
_ABSURD = [
    ("robot.v_max", "inf"), ("robot.a_max", "inf"), ("time_limit_s", "inf"), ("clock.tick_timeout_s", "inf"),
    ("clock.rate", "inf"), ("clock.watchdog_s", "inf"), ("object.legs[0][0]", "inf"), ("object.legs[0][2]", "inf"),
    ("object.legs[0][1]", "nan"), ("object.legs[0][2]", "nan"), ("camera.pixel_noise_px", "inf"),
    ("perception.pixel_sigma_px", "inf"), ("faults.estimator/detection.delay_ms", "inf"),
    ("faults.estimator/detection.jitter_ms", "inf"), ("robot.v_max", "1e300"), ("robot.pose[0]", "1e300"),
    ("object.pose[1]", "-1e300"), ("robot.pose[2]", "nan"), ("object.legs[0][1]", "11.0"),
]  # fmt: skip


def _set(data: dict, dotted: str, value: float) -> None:
    *parents, leaf = dotted.split(".")
    for p in parents:
        data = data.setdefault(p, {})
    if "[" in leaf:
        name, *idx = leaf.replace("]", "").split("[")
        seq = data[name]
        for i in idx[:-1]:
            seq = seq[int(i)]
        seq[int(idx[-1])] = value
    else:
        data[leaf] = value


@pytest.mark.parametrize(("key", "value"), _ABSURD, ids=[f"{k}={v}" for k, v in _ABSURD])
def test_non_finite_and_absurd_values_are_refused_naming_the_key(key, value):
    data = tomllib.loads(BASE)
    data["object"]["legs"] = [list(leg) for leg in data["object"]["legs"]]
    for pose in ("robot", "object"):
        data[pose]["pose"] = list(data[pose]["pose"])
    data["faults"] = {"estimator/detection": {}}
    _set(data, key, float(value))
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, "s.toml")
    assert info.value.key == key, info.value


def test_a_time_limit_override_of_inf_is_refused():
    with pytest.raises(ScenarioError) as info:
        with_overrides(load_scenario(), time_limit_s=math.inf)
    assert info.value.key == "time_limit_s"
