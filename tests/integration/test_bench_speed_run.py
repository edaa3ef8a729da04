"""`capture bench-speed` end to end: the world alone and a whole-system run per camera, in one command."""

import re
import subprocess

import pytest

from .conftest import ROOT, capture_cmd, processes_with, scenario_file

# not alone: what it asserts (both cameras measured, their ratio and CPU lines consistent, the world alone the
# faster) holds beside another test; the figures it prints are only meaningful on an idle machine
pytestmark = pytest.mark.slow


def test_bench_speed_measures_both_cameras_and_leaves_their_runs(tmp_path):
    """On a scenario of the user's: the paper's with its planner's solves off the tick, said (the default)."""
    out = tmp_path / "speed"
    scenario = scenario_file(tmp_path, extra='[planner]\nlockstep_solve = "off_tick"\n')
    flags = ("--ticks", "40", "--frames", "10", "--repeat", "1", "--out", str(out), "--scenario", str(scenario))
    proc = subprocess.run(capture_cmd("bench-speed", *flags), cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "lockstep, scenario paper-fig5, its planner" in proc.stdout
    for camera in ("model", "render"):
        row = re.search(rf"^{camera}\s+([\d.]+)x\s+([\d.]+)x\s+(\d+)%\s+([\d.]+)", proc.stdout, re.M)
        assert row, proc.stdout
        alone, whole, ratio, caught_at = (float(g) for g in row.groups())
        assert 0 < whole < alone and abs(ratio - 100 * whole / alone) < 1.5 and caught_at > 0  # printed rounded
        assert (out / "run0" / camera / "report.json").is_file()
        assert f"per tick, {camera} camera" in proc.stdout
    line = r"cpu per tick ([\d.]+) ms \(launcher ([\d.]+)\) on (\d+) cores: at most ([\d.]+)x"
    bounds = [tuple(float(g) for g in found) for found in re.findall(line, proc.stdout)]
    assert len(bounds) == 2, proc.stdout  # one per camera, from the runs' own reports
    for total, launcher, cores, bound in bounds:
        assert 0 < launcher < total and bound == pytest.approx(50 * cores / total, rel=0.05)  # printed rounded
    assert not processes_with(str(out))


@pytest.mark.parametrize(("text", "reason"), [(None, "cannot read"), ("realtime", "bench-speed measures lockstep")])
def test_bench_speed_names_a_scenario_it_cannot_run(tmp_path, text, reason):
    path = tmp_path / "missing.toml"
    if text:
        path = scenario_file(tmp_path, {'mode = "lockstep"': 'mode = "realtime"'})
    proc = subprocess.run(capture_cmd("bench-speed", "--scenario", str(path)), cwd=ROOT, capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert proc.returncode == 2 and str(path) in proc.stderr and reason in proc.stderr
