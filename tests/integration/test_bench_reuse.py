"""`capture bench --reuse`: a bench of unchanged code copies every episode of the earlier one and gives its summary."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from deploy.bench import without_wall_clock

from .conftest import ROOT, capture_cmd, processes_with

pytestmark = pytest.mark.slow

BENCH = ("bench", "--episodes", "2", "--seed", "3", "--planners", "moving", "--camera-mode", "model",
         "--time-limit", "5", "--no-optimum", "--quiet", "--jobs", "2")  # fmt: skip


def _bench(out: Path, *flags: str) -> tuple[dict, str]:
    proc = subprocess.run(capture_cmd(*BENCH, "--out", str(out), *flags), cwd=ROOT, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr + proc.stdout
    return json.loads((out / "summary.json").read_text()), proc.stdout


def test_an_unchanged_bench_is_copied_whole_and_sums_up_the_same(tmp_path):
    first, _ = _bench(tmp_path / "a")
    again, out = _bench(tmp_path / "b", "--reuse", str(tmp_path / "a"), "--changed", "estimator,planner,capture")
    assert f"reused 2 of 2 episodes from {tmp_path / 'a'}" in out
    assert again["reused"] == 2 and again["reused_from"] == str(tmp_path / "a")
    assert without_wall_clock(again) == without_wall_clock(first)
    for name in ("hard-00003", "hard-00004"):
        a, b = (tmp_path / run / "episodes" / "moving" / name for run in ("a", "b"))
        assert (a / "report.json").read_bytes() == (b / "report.json").read_bytes()
        assert (a / "recording.mcap").read_bytes() == (b / "recording.mcap").read_bytes()
    assert not processes_with(str(tmp_path))
