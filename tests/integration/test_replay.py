"""`capture replay`: the recorded world and services stand in, the named service runs live and, unchanged,
reproduces its recorded outputs byte for byte (lockstep)."""

from __future__ import annotations

import subprocess

import pytest

from deploy.recorder import RECORDING, read_recording
from messages import decode, parse_key
from services.common.config import dump_scenario, load_scenario

from .conftest import ROOT, capture_cmd, processes_with, run_capture, scenario_file

pytestmark = pytest.mark.slow


def _estimates(path) -> dict[int, bytes]:
    found = {}
    for _, key, payload in read_recording(path):
        _, service, topic = parse_key(key)
        if (service, topic) == ("estimator", "estimate"):
            found[decode(service, topic, payload).tick] = payload
    return found


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """An 8 s lockstep run of the paper case with the model camera: (its folder, its report)."""
    tmp = tmp_path_factory.mktemp("replay")
    path = scenario_file(tmp, {'mode = "render"': 'mode = "model"', "time_limit_s = 90.0": "time_limit_s = 8.0"})
    proc, report = run_capture(tmp / "run", str(path), "--no-images", "--no-optimum")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return tmp / "run", report


def test_replay_of_the_unchanged_estimator_reproduces_every_recorded_estimate(run, tmp_path):
    folder, report = run
    out = tmp_path / "replay"
    replayed = subprocess.run(
        capture_cmd("replay", str(folder / RECORDING), "--services", "estimator", "--out", str(out)),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert not processes_with(str(out))
    assert replayed.returncode == 0, replayed.stderr + replayed.stdout
    recorded, again = _estimates(folder / RECORDING), _estimates(out / RECORDING)
    assert len(recorded) == report["ticks"] > 100  # one per tick of the 8 s episode
    assert again == recorded  # every estimate, byte for byte
    assert f"estimator/estimate: {len(recorded)}/{len(recorded)} identical" in replayed.stdout


def _in_process(folder, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        capture_cmd("replay", str(folder / RECORDING), "--services", "estimator,planner,capture", "--in-process",
                    *flags),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def test_in_process_replay_of_the_unchanged_services_reproduces_their_outputs(run):
    folder, report = run
    proc = _in_process(folder)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    n = report["ticks"]
    for topic in (
        "estimator/estimate",
        "planner/wheel_cmd",
        "planner/plan",
        "capture/arm_cmd",
        "capture/capture_status",
    ):
        assert f"{topic}: {n}/{n} identical to the recording ({n} received)" in proc.stdout
    assert "first departs" not in proc.stdout
    assert f"planner: {n} steps," in proc.stdout


def test_in_process_replay_with_another_planner_shows_where_it_departs(run):
    folder, report = run
    proc = _in_process(folder, "--set", 'planner.name="intercept"', "--trace", "plan.planner", "--window", "0:0.1")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert "    0.00  plan.planner 'moving' | 'intercept' *" in proc.stdout
    assert "planner/plan: first departs at tick 0, planner: recorded 'moving', replayed 'intercept'" in proc.stdout
    n = report["ticks"]
    assert f"estimator/estimate: {n}/{n} identical" in proc.stdout  # the loop is open: its inputs are the recorded


def test_replay_refuses_to_run_the_world_live(tmp_path):
    (tmp_path / RECORDING).write_bytes(b"")
    dump_scenario(load_scenario(), tmp_path / "scenario.json")
    proc = subprocess.run(capture_cmd("replay", str(tmp_path / RECORDING), "--services", "world,estimator"),
                          cwd=ROOT, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert proc.returncode == 2 and "--services: world: not a service the replay can run live" in proc.stderr
