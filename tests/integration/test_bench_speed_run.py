"""`capture bench-speed` end to end: the world alone and a whole-system run per camera, in one command."""

import re
import subprocess

import pytest

from .conftest import ROOT, capture_cmd, processes_with

pytestmark = [pytest.mark.slow, pytest.mark.alone]


def test_bench_speed_measures_both_cameras_and_leaves_their_runs(tmp_path):
    out = tmp_path / "speed"
    proc = subprocess.run(
        capture_cmd("bench-speed", "--ticks", "40", "--frames", "10", "--repeat", "1", "--out", str(out)),
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    for camera in ("model", "render"):
        row = re.search(rf"^{camera}\s+([\d.]+)x\s+([\d.]+)x\s+(\d+)%\s+([\d.]+)", proc.stdout, re.M)
        assert row, proc.stdout
        alone, whole, ratio, caught_at = (float(g) for g in row.groups())
        assert 0 < whole < alone and abs(ratio - 100 * whole / alone) < 1.5 and caught_at > 0  # printed rounded
        assert (out / "run0" / camera / "report.json").is_file()
        assert f"per tick, {camera} camera" in proc.stdout
    assert not processes_with(str(out))
