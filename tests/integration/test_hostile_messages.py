"""A running episode under a stranger's fire (issue 17): random, wrong-shaped and extreme messages on every topic.

Two lockstep runs of the same seed (model camera) run side by side; a foreign zenoh session fires rejectable
payloads at every topic of one of them while it runs, and a 2-byte message on ``capture/<run>/evil/x`` once the
episode has captured. The fired-at run must end the same (same capture time), with every payload counted as
rejected by every receiver of its topic and no service failing a step.
"""

from __future__ import annotations

import json
import math
import random
import subprocess
import threading
import time
from pathlib import Path

import msgpack
import pytest

from messages import TOPICS, MessageError, decode, topic_key
from services.runtime.graph import load_graph
from services.runtime.session import ZenohSettings, open_session

from ..foundation.wire_samples import PUBLISHER, valid
from .conftest import ROOT, capture_cmd, processes_with, scenario_file

pytestmark = pytest.mark.slow

EXTREMES = {"stamp": 1e308, "tick": -1, "source": "evil"}


def hostile_payloads(topic: str, rng: random.Random) -> list[bytes]:
    """Payloads every receiver must reject: garbage, wrong shapes, extremes, a forged source."""
    good = valid(topic)
    out = [b"", b"\xc1", bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 200)))]
    out += [msgpack.packb(good | {k: v}) for k, v in EXTREMES.items()]
    out.append(msgpack.packb(good | {"tick": 2**63}))
    out.append(msgpack.packb({k: [math.nan] * 3 for k in good}))
    out.append(msgpack.packb([good]))
    field = rng.choice([k for k in good if k not in ("tick", "stamp", "source", "schema")])
    out.append(msgpack.packb(good | {field: {"nested": [1e308]}}))
    if topic == "estimate":
        out.append(msgpack.packb(good | {"state": [1.0, 2.0]}))  # the planner- and report-killer of issue 17
    for payload in out:  # every one of them is rejectable, so the expected counts are exact
        with pytest.raises(MessageError):
            decode(PUBLISHER[topic], topic, payload)
    return out


def _service_args(marker: str) -> tuple[str, str] | None:
    """(run id, router endpoint) from a service's command line."""
    for pid in processes_with(marker):
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
        except OSError:
            continue
        if "service" in argv and "--run-id" in argv and "--connect" in argv:
            return argv[argv.index("--run-id") + 1], argv[argv.index("--connect") + 1]
    return None


def _wait(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if value := predicate():
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def test_hostile_messages_on_every_topic_change_nothing_and_are_all_counted(tmp_path):
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'})
    runs = {}
    for name in ("quiet", "fired"):
        out = tmp_path / name
        cmd = capture_cmd("run", str(path), "--out", str(out), "--no-images")
        runs[name] = (out, subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    out = runs["fired"][0]
    sent: dict[str, int] = {}
    session = None
    try:
        run_id, endpoint = _wait(lambda: _service_args(str(out)), 60, "the services to start")
        session = open_session(ZenohSettings(mode="client", connect=(endpoint,)))
        captured = threading.Event()
        watch = session.declare_subscriber(
            topic_key(run_id, "world", "event"),
            lambda s: captured.set() if b"capture" in s.payload.to_bytes() else None,
        )
        recording = out / "recording.msgpack"
        _wait(lambda: recording.exists() and recording.stat().st_size > 50_000, 60, "the episode to be going")
        rng = random.Random(17)
        for _round in range(3):
            for topic in sorted(TOPICS):
                key = topic_key(run_id, PUBLISHER[topic], topic)
                for payload in hostile_payloads(topic, rng):
                    session.put(key, payload)
                    sent[topic] = sent.get(topic, 0) + 1
            time.sleep(0.5)
        _wait(captured.is_set, 120, "the capture")
        session.put(f"capture/{run_id}/evil/x", b"ab")  # the 2-byte message after a captured episode
        watch.undeclare()
        results = {name: p.communicate(timeout=240) for name, (_, p) in runs.items()}
    finally:
        if session is not None:
            session.close()
        for _, p in runs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    for name, (o, p) in runs.items():
        assert p.returncode == 0, (name, results[name][1][-2000:])
        assert not processes_with(str(o))
    quiet = json.loads((tmp_path / "quiet" / "report.json").read_text())
    fired = json.loads((out / "report.json").read_text())
    assert quiet["captured"] and fired["captured"]
    assert fired["capture_time_s"] == quiet["capture_time_s"] and fired["ticks"] == quiet["ticks"]
    graph = load_graph()
    services = fired["messages"]["services"]
    for name, spec in graph.services.items():
        rejected = services[name]["by_topic"]["rejected"]
        assert "step" not in rejected, (name, rejected)  # no step raised
        for inp in spec.subscribes:
            assert rejected[inp.topic] == sent[inp.topic], (name, inp.topic, rejected, sent)
    assert quiet["messages"]["rejected"] == 0
    assert fired["messages"]["rejected"] == sum(sent[i.topic] for s in graph.services.values() for i in s.subscribes)
    assert fired["messages"]["undecodable"] == sum(sent.values())  # the recording keeps them all, as evidence
    assert fired["messages"]["foreign"] in (0, 1) and fired["report_errors"] == {}  # evil/x, if it came in time
