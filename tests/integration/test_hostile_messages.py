"""Running episodes under a stranger's fire (issue 17).

Two lockstep runs of the same seed (model camera) run side by side:
- ``fired`` (open): a foreign zenoh session fires random, wrong-shaped, extreme and forged-source payloads at every
  topic while it runs, and 2 bytes on ``capture/<run>/evil/x`` once it has captured: every payload is counted as
  rejected by every receiver of its topic, no service fails a step, and the episode ends as the other one.
- ``secured`` (``--secure``): a session without a certificate cannot connect, and one holding the capture
  service's own certificate sends well-formed forged wheel commands (full spin, for the coming ticks) and a forged
  capture and end event: the router drops them all (nothing foreign is even recorded), and it still captures.
Both must end with the same capture time: the fire changed nothing, and secured mode costs the result nothing.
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
import zenoh

from messages import TOPICS, Event, MessageError, WheelCmd, decode, encode, topic_key
from services.runtime.graph import load_graph
from services.runtime.session import TlsFiles, ZenohSettings, open_session

from ..foundation.wire_samples import PUBLISHER, valid
from .conftest import ROOT, capture_cmd, processes_with, scenario_file, wait_for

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


def _connect(out: Path, secure: bool):
    run_id, endpoint = wait_for(lambda: _service_args(str(out)), 180, "the services to start")
    tls = None
    if secure:
        tls = TlsFiles(str(out / "tls" / "ca.pem"), str(out / "tls" / "capture.pem"), str(out / "tls" / "capture.key"))
    return run_id, endpoint, open_session(ZenohSettings(mode="client", connect=(endpoint,), tls=tls))


def _fire_garbage(session, run_id: str, sent: dict[str, int]) -> None:
    rng = random.Random(17)
    for _round in range(3):
        for topic in sorted(TOPICS):
            key = topic_key(run_id, PUBLISHER[topic], topic)
            for payload in hostile_payloads(topic, rng):
                session.put(key, payload)
                sent[topic] = sent.get(topic, 0) + 1
        time.sleep(0.5)


def _fire_forgeries(session, run_id: str, endpoint: str) -> None:
    """Well-formed lies from a member of the run (the capture service's certificate) and a stranger's attempt."""
    with pytest.raises(zenoh.ZError):
        open_session(ZenohSettings(mode="client", connect=(endpoint.replace("tls/", "tcp/"),)))
    wheel = topic_key(run_id, "planner", "wheel_cmd")
    for k in range(0, 600):
        session.put(wheel, encode(WheelCmd(tick=k, stamp=k * 0.05, source="planner", left=0.2, right=-0.2)))
    for kind in ("capture", "end"):
        event = Event(tick=20, stamp=1.0, source="world", kind=kind, reason="forged", captured=True, x=0.0, y=0.0)
        session.put(topic_key(run_id, "world", "event"), encode(event))


def test_hostile_messages_change_nothing_and_are_all_counted_or_kept_out(tmp_path):
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'})
    runs = {}
    for name in ("secured", "fired"):
        out = tmp_path / name
        secure = ["--secure"] if name == "secured" else []
        cmd = capture_cmd("run", str(path), "--out", str(out), "--no-images", *secure)
        runs[name] = (out, subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    out = runs["fired"][0]
    sent: dict[str, int] = {}
    sessions = []
    try:
        run_id, _, session = _connect(out, secure=False)
        sessions.append(session)
        secured_run, secured_endpoint, member = _connect(runs["secured"][0], secure=True)
        sessions.append(member)
        captured = threading.Event()
        watch = session.declare_subscriber(
            topic_key(run_id, "world", "event"),
            lambda s: captured.set() if b"capture" in s.payload.to_bytes() else None,
        )
        for o in (out, runs["secured"][0]):
            rec = o / "recording.mcap"
            wait_for(lambda rec=rec: rec.exists() and rec.stat().st_size > 50_000, 180, "the episodes to be going")
        _fire_forgeries(member, secured_run, secured_endpoint)
        _fire_garbage(session, run_id, sent)
        wait_for(captured.is_set, 300, "the capture")
        session.put(f"capture/{run_id}/evil/x", b"ab")  # the 2-byte message after a captured episode
        watch.undeclare()
        results = {name: p.communicate(timeout=400) for name, (_, p) in runs.items()}
    finally:
        for s in sessions:
            s.close()
        for _, p in runs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    for name, (o, p) in runs.items():
        assert p.returncode == 0, (name, results[name][1][-2000:])
        assert not processes_with(str(o))
    secured = json.loads((tmp_path / "secured" / "report.json").read_text())
    fired = json.loads((out / "report.json").read_text())
    assert secured["captured"] and fired["captured"] and secured["secure"] and not fired["secure"]
    assert fired["capture_time_s"] == secured["capture_time_s"] and fired["ticks"] == secured["ticks"]
    graph = load_graph()
    # secured: the forgeries never got past the router (recorded nothing foreign, nothing rejected, counts exact)
    m = secured["messages"]
    assert m["rejected"] == 0 and m["undecodable"] == 0 and m["foreign"] == 0
    world, planner = m["services"]["world"], m["services"]["planner"]
    assert world["by_topic"]["received"]["wheel_cmd"] == planner["published"] // 2  # wheel_cmd + plan per tick
    assert secured["end_reason"] != "forged"
    # open: every garbage payload was rejected by every receiver of its topic, and no step failed
    services = fired["messages"]["services"]
    for name, spec in graph.services.items():
        rejected = services[name]["by_topic"]["rejected"]
        assert "step" not in rejected, (name, rejected)
        for inp in spec.subscribes:
            assert rejected[inp.topic] == sent[inp.topic], (name, inp.topic, rejected, sent)
    assert fired["messages"]["rejected"] == sum(sent[i.topic] for s in graph.services.values() for i in s.subscribes)
    assert fired["messages"]["undecodable"] == sum(sent.values())  # the recording keeps them all, as evidence
    assert fired["messages"]["foreign"] in (0, 1) and fired["report_errors"] == {}  # evil/x, if it came in time
