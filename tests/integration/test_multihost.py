"""A lockstep run spread over three network-namespace hosts, secured by default, gives the single-host report."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from deploy.multihost import namespaces_available
from deploy.report import WALL_CLOCK_KEYS

from .conftest import ROOT, capture_cmd, processes_with, run_capture, scenario_file

pytestmark = [pytest.mark.slow, pytest.mark.alone]

REASON = namespaces_available()


def _namespaces() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


@pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")
@pytest.mark.parametrize("delay_ms", [15.0])  # the unimpaired wire: the baseline of the realtime stress below
def test_three_hosts_give_the_single_host_report(tmp_path, delay_ms):
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'})
    flags = ["--time-limit", "4", "--no-images", "--no-optimum"]
    proc, single = run_capture(tmp_path / "single", str(path), *flags)
    assert proc.returncode == 0, proc.stderr
    before = _namespaces()
    multi_out = tmp_path / "multi"
    cmd = [sys.executable, "-m", "deploy.multihost", "--scenario", str(path), "--out", str(multi_out),
           "--delay-ms", str(delay_ms), *flags]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    multi = json.loads((multi_out / "report.json").read_text())
    assert multi["secure"] and not single["secure"]  # across hosts secured mode is on by default
    drop = (*WALL_CLOCK_KEYS, "messages", "secure")  # counters are identical too, but the router's traffic is not
    assert {k: v for k, v in multi.items() if k not in drop} == {k: v for k, v in single.items() if k not in drop}
    assert multi["messages"]["published"] == single["messages"]["published"]
    assert _namespaces() == before, "the namespaces were not torn down"
    assert not processes_with(str(multi_out))


@pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")
def test_a_realtime_stress_across_hosts_delays_the_planners_wire(tmp_path):
    """`capture stress --multihost`: 50 ms on h3's wire each way puts >= 100 ms between the camera frame a wheel
    command was planned from and the world applying it (the chain's own latency is ~25 ms); the baseline is the
    same three hosts unimpaired."""
    before = _namespaces()
    out = tmp_path / "stress"
    cmd = capture_cmd("stress", "--multihost", "--clock-mode", "realtime", "--links", "h3", "--delays", "50",
                      "--handling", "commands", "--episodes", "1", "--time-limit", "3", "--camera-mode", "model",
                      "--no-optimum", "--quiet", "--jobs", "1", "--out", str(out))  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    report = json.loads((out / "stress.json").read_text())
    assert report["multihost"] and report["episodes_run"] == 2
    latency = {}
    for run in ("baseline", "wire.h3-delay_ms50--commands"):
        episode = json.loads(next((out / "episodes" / run).glob("*/report.json")).read_text())
        assert episode["secure"] and episode["clock"] == "realtime"
        latency[run] = episode["latency_ms"]["p50"]
    assert latency["wire.h3-delay_ms50--commands"] >= 100.0 > latency["baseline"]
    assert _namespaces() == before, "the namespaces were not torn down"
    assert not processes_with(str(out))
