"""Bad scenario files and flags exit 2 before anything starts, naming the key and the reason."""

import subprocess

import pytest

from .conftest import ROOT, capture_cmd, processes_with, scenario_file


@pytest.mark.parametrize(
    ("replace", "extra", "key", "reason"),
    [
        ({"v_max = 0.20\n": ""}, "", "robot.v_max", "missing"),
        ({"a_max = 0.15": 'a_max = "quick"'}, "", "robot.a_max", "Expected `float`"),
        ({"[8.0, 0.16, 4.0]": "[8.0, -0.16, 4.0]"}, "", "object.legs[0][1]", "speed must be >= 0"),
        ({"v_max = 0.20": "v_max = -0.20"}, "", "robot.v_max", "> 0"),
        ({'mode = "render"': 'mode = "stereo"'}, "", "camera.mode", "'render', 'model'"),
        ({}, '[faults."estimator/camera"]\ndelay_ms = 10\n', "faults.estimator/camera", "does not subscribe"),
        # a name no registry knows: refused by the registry itself, before perception ever sees a frame
        ({}, '[perception]\ndetector = "blob"\n', "perception.detector", "expected one of blocks, colour"),
    ],
)
def test_bad_scenario_exits_2_naming_the_key(tmp_path, replace, extra, key, reason):
    path = scenario_file(tmp_path, replace, extra)
    out = tmp_path / "out"
    proc = subprocess.run(
        capture_cmd("run", str(path), "--out", str(out)), cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2, proc.stderr
    assert key in proc.stderr and reason in proc.stderr and str(path) in proc.stderr
    assert not out.exists(), "nothing starts for a bad scenario"
    assert not processes_with(str(out))


def test_bad_flag_exits_2(tmp_path):
    proc = subprocess.run(
        capture_cmd("run", "--planner", "teleport"), cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2 and "teleport" in proc.stderr
