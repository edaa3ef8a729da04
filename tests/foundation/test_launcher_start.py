"""A signal during the launcher's start-up still leaves it every service already started, to stop by its PID."""

import pytest

from deploy import launcher
from services.runtime.graph import load_graph


class _FakeProcess:
    def __init__(self, pid: int):
        self.pid = pid


def test_services_started_before_a_sigterm_are_in_procs(tmp_path, monkeypatch):
    (tmp_path / "logs").mkdir()
    started = []

    def popen(cmd, **_):
        if len(started) == 2:
            raise launcher.Terminated  # SIGTERM arrives while the third service starts
        started.append(_FakeProcess(1000 + len(started)))
        return started[-1]

    monkeypatch.setattr(launcher.subprocess, "Popen", popen)
    graph, procs = load_graph(), {}
    with pytest.raises(launcher.Terminated):
        launcher._start(graph, "run", tmp_path / "s.json", "tcp/127.0.0.1:1", tmp_path,
                        launcher.RunOptions(out=tmp_path), None, procs)  # fmt: skip
    assert list(procs.values()) == started and len(procs) == 2
