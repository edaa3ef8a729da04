"""A lockstep run spread over three network-namespace hosts, secured by default, gives the single-host report."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from deploy.multihost import namespaces_available
from deploy.report import WALL_CLOCK_KEYS

from .conftest import ROOT, processes_with, run_capture, scenario_file

pytestmark = pytest.mark.slow

REASON = namespaces_available()


def _namespaces() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


@pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")
@pytest.mark.parametrize("delay_ms", [0.0, 15.0])
def test_three_hosts_give_the_single_host_report(tmp_path, delay_ms):
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'})
    flags = ["--time-limit", "8", "--no-images"]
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
