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


def test_replay_of_the_unchanged_estimator_reproduces_every_recorded_estimate(tmp_path):
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"', "time_limit_s = 90.0": "time_limit_s = 8.0"})
    proc, report = run_capture(tmp_path / "run", str(path), "--no-images", "--no-optimum")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    out = tmp_path / "replay"
    replayed = subprocess.run(
        capture_cmd("replay", str(tmp_path / "run" / RECORDING), "--services", "estimator", "--out", str(out)),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert not processes_with(str(out))
    assert replayed.returncode == 0, replayed.stderr + replayed.stdout
    recorded, again = _estimates(tmp_path / "run" / RECORDING), _estimates(out / RECORDING)
    assert len(recorded) == report["ticks"] > 100  # one per tick of the 8 s episode
    assert again == recorded  # every estimate, byte for byte
    assert f"estimator/estimate: {len(recorded)}/{len(recorded)} identical" in replayed.stdout


def test_replay_refuses_to_run_the_world_live(tmp_path):
    (tmp_path / RECORDING).write_bytes(b"")
    dump_scenario(load_scenario(), tmp_path / "scenario.json")
    proc = subprocess.run(capture_cmd("replay", str(tmp_path / RECORDING), "--services", "world,estimator"),
                          cwd=ROOT, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert proc.returncode == 2 and "--services: world: not a service the replay can run live" in proc.stderr
