"""`capture replay RUN.mcap --services A,B`: a recorded run's other services stand in, the named ones run live.

The replayer takes the place of the world and of every service not named: it publishes their recorded messages
(the raw MessagePack of the recording's msgpack channels, byte for byte) onto a fresh run's keys, tick by tick, and
before tick k+1 waits until each live service has published what it published at tick k in the recording. In
lockstep a live service therefore sees the inputs it saw, in the same ticks; an unchanged service reproduces its
recorded outputs exactly, a changed one shows how it differs. The loop is open: a live planner's new commands do
not move the recorded world.

The replay is recorded like a run (``recording.mcap`` in its folder, with the recorded run's scenario.json), and
:class:`Comparison` counts per live topic the messages identical to the recorded ones: the same content
(``Message.content``: every field but the publisher's sequence number and the wall-clock figures, such as the
planner's ``compute_ms``). ``--in-process`` steps the named services here instead (replay_in_process.py).
"""

from __future__ import annotations

import threading
import time
import uuid
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from messages import MessageError, alive_pattern, decode, parse_key, topic_key
from services.common.config import Scenario, dump_scenario, load_scenario, with_overrides
from services.runtime.graph import Graph
from services.runtime.session import ZenohSettings, free_tcp_port, open_session

from .channels import Channels
from .launcher import STARTUP_TIMEOUT_S, RunOptions, _start, _stop
from .recorder import RECORDING, Recorder, read_recording


@dataclass
class Script:
    """What a recording gives a replay: per tick, the stand-ins' messages in recorded order and the live
    services' recorded outputs ((service, topic) -> payload)."""

    ticks: list[int]
    stand_in: dict[int, list[tuple[str, str, bytes]]]
    expected: dict[int, dict[tuple[str, str], bytes]]

    @classmethod
    def from_recording(cls, path: Path, graph: Graph, live: set[str]) -> Script:
        stand_in: dict[int, list] = defaultdict(list)
        expected: dict[int, dict] = defaultdict(dict)
        publishers = graph.publishers
        for _, key, payload in read_recording(path):
            try:
                _, service, topic = parse_key(key)
                if publishers.get(topic) != service:
                    continue  # strangers' messages are evidence, not part of the run
                tick = decode(service, topic, payload).tick
            except (ValueError, MessageError):
                continue
            if service in live:
                expected[tick].setdefault((service, topic), payload)  # the first: what the tick's step gave
            else:
                stand_in[tick].append((service, topic, payload))
        return cls(sorted(set(stand_in) | set(expected)), dict(stand_in), dict(expected))


@dataclass
class Comparison:
    """Per live topic: messages expected (recorded), received in the replay, and identical to the recorded in
    content (:func:`same_content`)."""

    expected: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    received: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    identical: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, name: str, recorded: bytes, replayed: bytes | None) -> None:
        self.expected[name] += 1
        if replayed is not None:
            self.received[name] += 1
            self.identical[name] += same_content(name, recorded, replayed)

    def lines(self) -> list[str]:
        return [
            f"{name}: {self.identical[name]}/{n} identical to the recording ({self.received[name]} received)"
            for name, n in sorted(self.expected.items())
        ]


def recorded_scenario(recording: Path, overrides: dict | None = None) -> Scenario:
    """The scenario a run folder's recording ran (its scenario.json), with ``overrides``; ValueError naming the
    file and the reason when there is none, it does not validate, or it is not lockstep (a replay's ticks are)."""
    scenario_path = recording.parent / "scenario.json"
    if not recording.is_file():
        raise ValueError(f"{recording}: no such recording")
    if not scenario_path.is_file():
        raise ValueError(f"{recording}: no scenario.json beside it (replay a run folder's recording)")
    scenario = load_scenario(scenario_path)  # a ScenarioError is a ValueError naming the key
    scenario = with_overrides(scenario, **overrides) if overrides else scenario
    if scenario.clock.mode != "lockstep":
        raise ValueError(f"{scenario_path}: clock.mode: replay needs a lockstep recording, got {scenario.clock.mode!r}")
    return scenario


def replayable(graph: Graph, names: str, flag: str = "--services") -> set[str]:
    """The comma-separated service names a replay may run (every service but the clock's owner, which stands
    for the recorded world); ValueError naming the flag and the names that are not, or that there are none."""
    chosen = {s.strip() for s in names.split(",") if s.strip()}
    world = graph.publisher_of("clock")
    bad = sorted((chosen - set(graph.services)) | (chosen & {world}))
    if bad or not chosen:
        choices = ", ".join(n for n in graph.services if n != world)
        raise ValueError(f"{flag}: {', '.join(bad) or '(none)'}: not a service the replay can run live "
                         f"(choose from {choices})")  # fmt: skip
    return chosen


def same_content(name: str, recorded: bytes, replayed: bytes) -> bool:
    """Whether two payloads of ``<service>/<topic>`` say the same (``Message.content``); bytes first, as the
    common case is byte-identical but for the wall-clock fields."""
    if recorded == replayed:
        return True
    service, topic = name.split("/")
    try:
        return decode(service, topic, recorded).content() == decode(service, topic, replayed).content()
    except MessageError:
        return False


@dataclass
class ReplayResult:
    status: int
    reason: str
    out: Path
    comparison: Comparison


class _Arrivals:
    """The live services' messages of the replay run, by (service, topic, tick); filled from zenoh threads."""

    def __init__(self):
        self.got: dict[tuple[str, str, int], bytes] = {}
        self.cond = threading.Condition()

    def on_message(self, _wall: float, service: str, topic: str, payload: bytes) -> None:
        try:
            tick = decode(service, topic, payload).tick
        except MessageError:
            return
        with self.cond:
            self.got.setdefault((service, topic, tick), payload)
            self.cond.notify_all()

    def wait(self, tick: int, wanted, timeout: float) -> list[tuple[str, str]]:
        """The (service, topic) of ``wanted`` still missing for ``tick`` after at most ``timeout`` s."""
        deadline = time.monotonic() + timeout
        with self.cond:
            while missing := [w for w in wanted if (*w, tick) not in self.got]:
                left = deadline - time.monotonic()
                if left <= 0:
                    return missing
                self.cond.wait(min(left, 0.1))
        return []


def replay(recording: Path, scenario: Scenario, graph: Graph, live: set[str], out: Path) -> ReplayResult:
    """Replay ``recording`` with the services ``live`` running (lockstep scenarios only)."""
    script = Script.from_recording(recording, graph, live)
    run_id = "r" + uuid.uuid4().hex[:12]
    (out / "logs").mkdir(parents=True, exist_ok=True)
    scenario_path = dump_scenario(scenario, out / "scenario.json")
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    session = open_session(ZenohSettings(mode="router", listen=(endpoint,)))
    arrivals = _Arrivals()
    channels = Channels(scenario.geometry, graph.publishers)
    recorder = Recorder(session, run_id, out / RECORDING, images=True, on_message=arrivals.on_message,
                        channels=channels)  # fmt: skip
    pubs = {
        (spec.name, t): session.declare_publisher(topic_key(run_id, spec.name, t))
        for spec in graph.services.values()
        if spec.name not in live
        for t in spec.publishes
    }
    comparison = Comparison()
    procs: dict = {}
    status, reason = 0, "replayed"
    try:
        _start(graph, run_id, scenario_path, endpoint, out, RunOptions(out=out), None, procs, names=sorted(live))
        if not _wait_alive(session, run_id, live, procs):
            return ReplayResult(1, "start-up timed out: no liveliness token from the live services", out, comparison)
        timeout = scenario.clock.tick_timeout_s
        for k in script.ticks:
            for service, topic, payload in script.stand_in.get(k, []):
                pubs[service, topic].put(payload)
            wanted = list(script.expected.get(k, {}))
            if missing := arrivals.wait(k, wanted, timeout):
                status = 1
                reason = f"tick {k}: no {', '.join(f'{s}/{t}' for s, t in missing)} within {timeout:g} s"
                break
        for k, outputs in script.expected.items():
            for (service, topic), payload in outputs.items():
                comparison.add(f"{service}/{topic}", payload, arrivals.got.get((service, topic, k)))
    finally:
        _stop(procs)
        recorder.close()
        session.close()
    if recorder.failure:
        status, reason = 1, recorder.failure
    return ReplayResult(status, reason, out, comparison)


def _wait_alive(session, run_id: str, live: set[str], procs: dict) -> bool:
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while time.monotonic() < deadline:
        replies = session.liveliness().get(alive_pattern(run_id), timeout=1.0)
        alive = {str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok is not None}
        if live <= alive:
            return True
        if any(p.poll() is not None for p in procs.values()):
            return False
        time.sleep(0.05)
    return False
