"""Bad scenario files and flags exit 2 before anything starts, naming the key and the reason."""

import subprocess
from pathlib import Path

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


def _run(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(capture_cmd("run", *args), cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def test_a_time_limit_of_inf_exits_2_naming_the_key(tmp_path):
    proc = _run("--time-limit", "inf", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "time_limit_s" in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("where", ["file", "under-a-file", "proc"])
def test_an_out_that_cannot_be_a_writable_folder_exits_2_in_one_line(tmp_path, where):
    (tmp_path / "f").write_text("not a folder")
    out = {"file": tmp_path / "f", "under-a-file": tmp_path / "f" / "run", "proc": Path("/proc/capture-run")}[where]
    proc = _run("--out", str(out))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and str(out) in proc.stderr and "Traceback" not in proc.stderr
    assert not processes_with(str(out))


def test_run_folders_stay_inside_the_output_root(tmp_path):
    from deploy.cli import run_folder

    root = tmp_path / "runs"
    for name in ("../../../tmp/x", "/etc/passwd", "..", "a/../../b", "paper-fig5"):
        folder = run_folder(None, name, root)
        assert folder.resolve().parent == root.resolve(), (name, folder)
    assert run_folder("elsewhere", "../x", root) == Path("elsewhere")  # --out is the user's to choose


def test_a_reused_out_is_cleared_of_the_previous_run(tmp_path):
    from deploy.cli import prepare_out

    out = tmp_path / "run"
    (out / "logs").mkdir(parents=True)
    for name in ("report.json", "recording.mcap", "overview_capture.png", "logs/world.log", "notes.txt"):
        (out / name).write_text("old")
    cleared = prepare_out(out)
    assert sorted(cleared) == ["logs/world.log", "overview_capture.png", "recording.mcap", "report.json"]
    assert sorted(p.name for p in out.rglob("*")) == ["logs", "notes.txt"]  # nothing but a run's outputs goes
