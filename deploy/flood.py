"""A flood on a running episode (issue 17): is every message processed or counted?

A foreign zenoh session joins a lockstep episode (open mode: secured mode keeps strangers out at the router, see
tests/integration/test_hostile_messages.py) and sends ``--rate`` messages a second for ``--seconds`` on every
topic some service subscribes to, cycling through six kinds per topic:

- well-formed copies of the episode's own messages (as heard on the bus) re-ticked to a past tick (``stale``
  at the receiver), to a tick up to ``--ahead`` ticks ahead (``received``: held and joined at that tick, or
  ``shed`` when ``MAX_HELD`` are held already, or ``stale`` if the receiver has passed it by then) and beyond the
  lockstep join window (``shed``);
- malformed: random bytes, the copy cut short, the copy with a string for its tick (``rejected``).

Afterwards, per receiver and input topic, received + rejected + shed + stale minus what the topic's publisher
published must equal what the flood sent on it: nothing vanished uncounted. What reached the router is read back
from the recording, and the world's resident memory is sampled before and after (its queues for future ticks are
bounded: ``JOIN_WINDOW`` ticks, ``MAX_HELD`` messages, services/runtime/node.py).

    .venv/bin/python -m deploy.flood [--rate 10000] [--seconds 2] [--time-limit 14] [--out runs/flood]
"""

from __future__ import annotations

import argparse
import json
import random
import subprocess
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import msgpack
import zenoh

from services.runtime.graph import Graph, load_graph
from services.runtime.node import JOIN_WINDOW
from services.runtime.session import ZenohSettings, open_session

from .recorder import RECORDING, read_recording

KINDS = ("past", "ahead", "beyond_window", "garbage", "truncated", "bad_tick")


@dataclass
class FloodResult:
    status: int
    sent: dict[str, int]  # topic -> messages the flood sent on it
    recorded: dict[str, int]  # topic -> flood messages the router's recorder heard (sent + the episode's own)
    accounted: dict[str, dict[str, dict[str, int]]]  # receiver -> topic -> its publisher's count, its counters
    uncounted: dict[str, int]  # "<receiver>/<topic>" -> sent minus accounted (0 everywhere: nothing vanished)
    rate: float  # msg/s achieved
    world_rss_mb: tuple[float, float]  # before, after
    report: dict = field(default_factory=dict)

    def lines(self) -> list[str]:
        total = sum(self.sent.values())
        before, after = self.world_rss_mb
        out = [f"flood: {total} messages in {total / self.rate:.2f} s ({self.rate:.0f} msg/s) on "
               f"{len(self.sent)} topics; world RSS {before:.0f} -> {after:.0f} MB"]  # fmt: skip
        for receiver, topics in self.accounted.items():
            for topic, counts in topics.items():
                shares = ", ".join(f"{k} {v}" for k, v in counts.items())
                gap = self.uncounted[f"{receiver}/{topic}"]
                out.append(f"  {receiver:<10} {topic:<13} sent {self.sent[topic]:>5}: {shares}; uncounted {gap}")
        heard = sum(self.recorded.values())
        out.append(f"router heard {heard} messages on these topics (the flood's and the episode's own)")
        out.append(f"episode: status {self.status}, captured {self.report.get('captured')}, "
                   f"ticks {self.report.get('ticks')}")  # fmt: skip
        return out


def receivers(graph: Graph) -> dict[str, tuple[str, list[str]]]:
    """topic -> (its publisher, the services that subscribe to it)."""
    out: dict[str, tuple[str, list[str]]] = {}
    for name, spec in graph.services.items():
        for inp in spec.subscribes:
            out.setdefault(inp.topic, (inp.publisher, []))[1].append(name)
    return out


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _service_argv(launcher: int) -> dict[str, list[str]]:
    """service name -> command line, for the launcher's children."""
    out = {}
    for child in _children(launcher):
        try:
            argv = Path(f"/proc/{child}/cmdline").read_bytes().decode().split("\0")
        except OSError:
            continue
        if "service" in argv:
            out[argv[argv.index("service") + 1]] = [*argv, f"--pid={child}"]
    return out


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def _wait(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if value := predicate():
            return value
        time.sleep(0.05)
    raise RuntimeError(f"flood: timed out waiting for {what}")


def _payloads(template: bytes, rng: random.Random, n: int, ahead: int) -> list[bytes]:
    """``n`` flood payloads from one real message: the six kinds in turn (module docstring)."""
    real = msgpack.unpackb(template)
    tick = int(real["tick"])

    def reticked(k: int) -> bytes:
        return msgpack.packb(real | {"tick": max(0, k), "stamp": max(0, k) * 0.05})

    out = []
    for i in range(n):
        kind = KINDS[i % len(KINDS)]
        if kind == "past":
            out.append(reticked(tick - 1 - rng.randrange(tick) if tick else 0))
        elif kind == "ahead":
            out.append(reticked(tick + 2 + rng.randrange(ahead)))
        elif kind == "beyond_window":
            out.append(reticked(tick + JOIN_WINDOW + 100 + rng.randrange(10_000)))
        elif kind == "garbage":
            out.append(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 64))))
        elif kind == "truncated":
            out.append(template[: rng.randrange(1, max(2, len(template)))])
        else:
            out.append(msgpack.packb(real | {"tick": "seven"}))
    return out


def flood_episode(out: Path, rate: float = 10_000, seconds: float = 2.0, time_limit: float = 14.0,
                  scenario: str | None = None, ahead: int = 20, block: bool = True) -> FloodResult:  # fmt: skip
    """Run one lockstep episode (model camera) and flood it from a foreign session (module docstring)."""
    graph = load_graph()
    topics = receivers(graph)
    cmd = [sys.executable, "-m", "deploy.cli", "run", *([scenario] if scenario else []), "--out", str(out),
           "--camera-mode", "model", "--clock-mode", "lockstep", "--time-limit", str(time_limit), "--no-images",
           "--no-optimum", "--no-secure"]  # fmt: skip
    launcher = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    session = None
    try:
        argv = _wait(lambda: (a := _service_argv(launcher.pid)) and len(a) == len(graph.services) and a, 60,
                     "the services to start")  # fmt: skip
        first = next(iter(argv.values()))
        run_id, endpoint = first[first.index("--run-id") + 1], first[first.index("--connect") + 1]
        world_pid = int(argv[graph.publisher_of("clock")][-1].split("=")[1])
        session = open_session(ZenohSettings(mode="client", connect=(endpoint,)))
        templates: dict[str, bytes] = {}
        lock = threading.Lock()

        def keep(sample) -> None:
            topic = str(sample.key_expr).rsplit("/", 1)[-1]
            with lock:
                templates.setdefault(topic, sample.payload.to_bytes())

        sub = session.declare_subscriber(f"capture/{run_id}/**", keep)
        _wait(lambda: set(topics) <= set(templates), 60, "a message on every input topic")
        sub.undeclare()
        rss_before = _rss_mb(world_pid)
        sent, took = _flood(session, run_id, topics, templates, rate, seconds, ahead, block)
        rss_after = _rss_mb(world_pid)
        _, stderr = launcher.communicate(timeout=time_limit * 6 + 120)
    finally:
        if session is not None:
            session.close()
        if launcher.poll() is None:
            launcher.terminate()
            launcher.wait(timeout=30)
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
    if launcher.returncode != 0:
        print(stderr, file=sys.stderr)
    recorded = Counter(key.rsplit("/", 1)[-1] for _, key, _ in read_recording(out / RECORDING))
    accounted, uncounted = _account(report, topics, sent)
    return FloodResult(launcher.returncode, sent, {t: recorded[t] for t in sent}, accounted, uncounted,
                       sum(sent.values()) / took, (rss_before, rss_after), report)  # fmt: skip


def _flood(session, run_id: str, topics, templates, rate: float, seconds: float, ahead: int,
           block: bool) -> tuple[dict[str, int], float]:  # fmt: skip
    """Send round-robin over the topics, paced to ``rate`` in 10 ms batches; returns per-topic counts, seconds.
    ``block``: congestion control BLOCK (what is counted as sent left this session) or zenoh's default DROP."""
    congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
    rng = random.Random(17)
    n = int(rate * seconds)
    per_topic = -(-n // len(topics))
    queues = {t: _payloads(templates[t], rng, per_topic, ahead) for t in topics}
    keys = {t: f"capture/{run_id}/{publisher}/{t}" for t, (publisher, _) in topics.items()}
    order = [(t, p) for i in range(per_topic) for t in topics for p in [queues[t][i]]][:n]
    sent: Counter = Counter()
    start = time.monotonic()
    batch = max(1, int(rate / 100))
    for i in range(0, len(order), batch):
        for topic, payload in order[i : i + batch]:
            session.put(keys[topic], payload, congestion_control=congestion)
            sent[topic] += 1
        ahead = start + (i + batch) / rate - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
    return dict(sent), time.monotonic() - start


def _account(report: dict, topics, sent: dict[str, int]):
    """Per receiver and topic: the flood's share of each counter, and what is left uncounted."""
    services = report.get("messages", {}).get("services", {})
    accounted, uncounted = {}, {}
    for topic, (publisher, names) in topics.items():
        legit = _published(services.get(publisher, {}), topic)
        for name in names:
            by = services.get(name, {}).get("by_topic", {})
            counts = {k: by.get(k, {}).get(topic, 0) for k in ("received", "rejected", "shed", "stale")}
            # the episode's own messages on this edge are among them (received, or stale once a forged one for
            # their tick had been joined instead, or shed by a full raw queue): the flood's share is the rest
            uncounted[f"{name}/{topic}"] = sent.get(topic, 0) - (sum(counts.values()) - legit)
            accounted.setdefault(name, {})[topic] = {"published": legit, **counts}
    return accounted, uncounted


def _published(row: dict, topic: str) -> int:
    return row.get("by_topic", {}).get("published", {}).get(topic, 0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.flood", description=__doc__.split("\n")[0])
    p.add_argument("--rate", type=float, default=10_000, help="messages per second")
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument("--time-limit", type=float, default=14.0, help="the episode's (sim s); it outlasts the flood")
    p.add_argument("--ahead", type=int, default=20,
                   help="'ahead' messages are 2 to 2 + AHEAD ticks ahead (up to the join window: held)")  # fmt: skip
    p.add_argument("--drop", action="store_true", help="send with congestion control DROP (zenoh's default)")
    p.add_argument("--scenario", help="scenario file (default: the paper's case)")
    p.add_argument("--out", default="runs/flood")
    args = p.parse_args(argv)
    result = flood_episode(Path(args.out), args.rate, args.seconds, args.time_limit, args.scenario, args.ahead,
                           block=not args.drop)  # fmt: skip
    print("\n".join(result.lines()))
    return 0 if result.status == 0 and not any(result.uncounted.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
