"""`capture replay RUN.mcap --services A,B --in-process`: the named services' algorithms stepped in this process on
a recording's inputs, tick by tick: no bus, no processes, seconds per episode where a bench takes minutes.

Each service module declares the step its node serves (``STEP``). Step k of a replayed service gets what the
node's lockstep join gives it (services/runtime/node.py): for each input of the graph, the message of tick k,
or of tick k - 1 on a lagged edge, at ``now = k * tick``. The message comes from the recording when its
publisher stands in, and from this replay's own step when the publisher is replayed too. So two replayed
services feed each other as in a run, stepped within the tick in the order of their unlagged edges. A step that
raises is counted, and what the node would publish instead (``substitute_outputs``) goes on.

An unchanged service reproduces its recorded outputs (``Message.content``: every field but the sequence number
and the wall-clock figures). A changed one, or other settings (``--set planner.name='"intercept"'``), shows where
it first departs: the tick, the field, both values. The loop is open: the stand-ins do not answer the replayed
commands, so past the first departure the replay says what the service would have done in the recorded
situation, not what the run would have become. Fault gates are not applied, so a recording with faults on a
replayed service's inputs is refused.
"""

from __future__ import annotations

import importlib
import math
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from messages import Message, MessageError, decode
from services.common.config import Scenario
from services.runtime.graph import Graph
from services.runtime.node import Inbox, RunContext, substitute_outputs
from services.runtime.session import ZenohSettings

from .replay import Comparison, Script, recorded_scenario


@dataclass(frozen=True)
class Departure:
    """The first tick at which a replayed topic's content differs from the recording, and the first field."""

    tick: int
    field: str
    recorded: object
    replayed: object

    def line(self, topic: str) -> str:
        return f"{topic}: first departs at tick {self.tick}, {self.field}: recorded {self.recorded!r}, " \
               f"replayed {self.replayed!r}"  # fmt: skip


@dataclass
class InProcessResult:
    comparison: Comparison = field(default_factory=Comparison)
    departures: dict[str, Departure] = field(default_factory=dict)
    step_ms: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    errors: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    stopped: str | None = None  # why the replay ended before the recording did
    trace: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        out = list(self.trace)
        out += self.comparison.lines()
        out += [d.line(topic) for topic, d in sorted(self.departures.items())]
        for name, ms in sorted(self.step_ms.items()):
            p50, p99 = np.percentile(ms, [50, 99]) if ms else (math.nan, math.nan)
            out.append(f"{name}: {len(ms)} steps, {p50:.2f} ms p50, {p99:.2f} ms p99 (this machine, in process), "
                       f"{self.errors.get(name, 0)} raised")  # fmt: skip
        if self.stopped:
            out.append(f"stopped early: {self.stopped}")
        return out


def replay_in_process(recording: Path, scenario: Scenario, graph: Graph, live: set[str],
                      trace: tuple[str, ...] = (), window: tuple[float, float] = (-math.inf, math.inf),
                      ) -> InProcessResult:  # fmt: skip
    """Step the services ``live`` on ``recording``'s other messages (module doc); ``trace``: ``topic.field``
    names printed per tick, recorded beside replayed, for the ticks whose sim time is within ``window``."""
    check_no_faults(scenario, graph, live)
    script = Script.from_recording(recording, graph, live)
    messages: dict[tuple[str, str], dict[int, Message]] = defaultdict(dict)
    for k, items in script.stand_in.items():
        for service, topic, payload in items:
            try:
                messages[service, topic].setdefault(k, decode(service, topic, payload))
            except MessageError:
                continue  # a payload its subscribers rejected too: they stepped on without it
    steps = {name: _make_step(graph, scenario, name) for name in live}
    result = InProcessResult()
    last: dict[str, dict[str, Message]] = defaultdict(dict)
    order = tick_order(graph, live)
    try:
        for k in script.ticks:
            now = k * scenario.clock.tick_s
            for name in order:
                inbox = _inbox(graph, name, k, messages)
                if inbox is None:  # the recording ends here, or it lacks what the run's step had
                    if any(service == name for service, _ in script.expected.get(k, {})):
                        result.stopped = f"tick {k}: an input of {name} is not in the recording"
                    return result
                outputs = _step(steps[name], name, k, now, inbox, last[name], result)
                last[name].update(outputs)
                for topic, msg in outputs.items():
                    messages[name, topic][k] = msg
            _compare(
                script.expected.get(k, {}),
                messages,
                k,
                scenario.clock.tick_s,
                result,
                trace if window[0] <= now <= window[1] else (),
            )
    finally:
        for step in steps.values():
            if callable(close := getattr(step, "close", None)):
                close()
    return result


def check_no_faults(scenario: Scenario, graph: Graph, live: set[str]) -> None:
    """ValueError naming the fault if the scenario injects one on an input of a replayed service: its gate would
    delay or drop what the replay hands over at once."""
    inputs = {f"{name}/{i.topic}" for name in live for i in graph.services[name].subscribes}  # the fault keys
    if hit := sorted(inputs & set(scenario.faults)):
        raise ValueError(f"faults.{hit[0]}: an in-process replay applies no fault gates; replay it live instead")


def tick_order(graph: Graph, live: set[str]) -> list[str]:
    """The replayed services in the order a tick computes them: each after every replayed service it joins
    unlagged (a lagged edge takes the tick before, already there). The graph's own order breaks ties."""
    order: list[str] = []
    waiting = [n for n in graph.services if n in live]
    while waiting:
        ready = [n for n in waiting if all(i.lag or i.publisher not in waiting or i.publisher == n
                                           for i in graph.services[n].subscribes)]  # fmt: skip
        if not ready:
            raise ValueError(f"services {', '.join(waiting)} join each other unlagged: no order to step them in")
        order += ready
        waiting = [n for n in waiting if n not in ready]
    return order


def _make_step(graph: Graph, scenario: Scenario, name: str):
    ctx = RunContext(run_id="in-process", service=name, scenario=scenario, zenoh=ZenohSettings(), graph=graph)
    return importlib.import_module(graph.services[name].module).STEP(ctx)


def _inbox(graph: Graph, name: str, k: int, messages) -> Inbox | None:
    """What the lockstep join gives step k (None: a joined input is missing). A lagged input has nothing to
    give at the first tick."""
    inbox: Inbox = {}
    for i in graph.services[name].subscribes:
        if k - i.lag < 0:
            continue
        msg = messages.get((i.publisher, i.topic), {}).get(k - i.lag)
        if msg is None:
            return None
        inbox[i.topic] = [msg]
    return inbox


def _step(step, name: str, k: int, now: float, inbox: Inbox, last: dict, result: InProcessResult) -> dict:
    started = time.perf_counter()
    try:
        outputs = step(k, now, inbox)
    except Exception:
        result.errors[name] += 1
        outputs = substitute_outputs(step, k, now, last, name)
    result.step_ms[name].append((time.perf_counter() - started) * 1e3)
    if callable(after := getattr(step, "after_publish", None)):
        after()  # the planner's solve worker takes the tick's solve here, and the next step waits for it
    return outputs


def _compare(expected: dict, messages, k: int, tick_s: float, result: InProcessResult, trace: tuple[str, ...]) -> None:
    replayed_now = {}
    for (service, topic), payload in expected.items():
        name = f"{service}/{topic}"
        recorded = decode(service, topic, payload)
        replayed = messages.get((service, topic), {}).get(k)
        replayed_now[topic] = (recorded, replayed)
        result.comparison.expected[name] += 1
        if replayed is None:
            continue
        result.comparison.received[name] += 1
        a, b = recorded.content(), replayed.content()
        result.comparison.identical[name] += a == b
        if a != b and name not in result.departures:
            result.departures[name] = Departure(k, *first_difference(a, b))
    cells = []
    for item in trace:
        topic, _, attr = item.partition(".")
        if topic in replayed_now:
            recorded, replayed = replayed_now[topic]
            a, b = getattr(recorded, attr, None), None if replayed is None else getattr(replayed, attr, None)
            cells.append(f"{item} {_short(a)} | {_short(b)}{'' if a == b else ' *'}")
    if cells:
        result.trace.append(f"{k * tick_s:8.2f}  " + "   ".join(cells))


def first_difference(a, b, path: str = "") -> tuple[str, object, object]:
    """(the dotted path of the first differing leaf, its two values) of two plain-data trees that differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in list(a) + [key for key in b if key not in a]:
            if a.get(key) != b.get(key):
                return first_difference(a.get(key), b.get(key), f"{path}.{key}" if path else str(key))
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            if x != y:
                return first_difference(x, y, f"{path}[{j}]")
    return path or "$", a, b


def _short(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list) and len(value) > 4:
        return f"[{len(value)} values]"
    return repr(value)


# -- many episodes --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EpisodeReplay:
    """One episode's in-process replay, as plain data (it crosses a process pool): ``ticks`` compared, the topics
    that reproduced every output, the earliest departure as (tick, topic, field), or why it could not run."""

    name: str
    ticks: int = 0
    identical: tuple[str, ...] = ()
    departed: tuple[str, ...] = ()
    first: tuple[int, str, str] | None = None
    tick_s: float = 0.05
    error: str | None = None

    def line(self) -> str:
        if self.error:
            return f"{self.name}: not replayed: {self.error}"
        if self.first is None:
            return f"{self.name}: {self.ticks} ticks, every output identical"
        tick, topic, field_ = self.first
        return (f"{self.name}: {self.ticks} ticks, departs at tick {tick} ({tick * self.tick_s:.2f} s) on {topic} "
                f"({field_}); {', '.join(self.departed)} differ")  # fmt: skip


def episode_recordings(folder: Path) -> list[Path]:
    """Every run recording under ``folder`` (a bench's episodes/<planner>/<name>/, or run folders), in path
    order, each with its scenario.json beside it."""
    return sorted(p for p in folder.rglob("recording.mcap") if (p.parent / "scenario.json").is_file())


def replay_episode(recording: Path, graph: Graph, live: frozenset[str], overrides: dict) -> EpisodeReplay:
    """:func:`replay_in_process` of one run folder's recording under its own scenario (with ``overrides``)."""
    name = recording.parent.name
    try:
        scenario = recorded_scenario(recording, overrides)
        result = replay_in_process(recording, scenario, graph, set(live))
    except ValueError as exc:  # a ScenarioError too
        return EpisodeReplay(name, error=str(exc))
    c = result.comparison
    firsts = sorted((d.tick, topic, d.field) for topic, d in result.departures.items())
    return EpisodeReplay(
        name,
        ticks=max(c.expected.values(), default=0),
        identical=tuple(sorted(t for t in c.expected if c.identical[t] == c.expected[t])),
        departed=tuple(sorted(result.departures)),
        first=firsts[0] if firsts else None,
        tick_s=scenario.clock.tick_s,
        error=result.stopped,
    )


def replay_episodes(recordings: list[Path], graph: Graph, live: set[str], overrides: dict, jobs: int = 1):
    """:func:`replay_episode` of each, ``jobs`` at a time in worker processes; yields in the given order."""
    args = [(r, graph, frozenset(live), overrides) for r in recordings]
    if jobs <= 1:
        yield from (replay_episode(*a) for a in args)
        return
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=jobs) as pool:
        yield from pool.map(replay_episode, *zip(*args, strict=True))


def summary(replays: list[EpisodeReplay]) -> str:
    """How many episodes reproduced every output, and when the others first departed."""
    ran = [r for r in replays if r.error is None]
    departed = [r for r in ran if r.first is not None]
    text = f"{len(replays)} episodes: {len(ran) - len(departed)} reproduce every output, {len(departed)} depart"
    if departed:
        times = np.array([r.first[0] * r.tick_s for r in departed])
        text += (
            f" (first departure p10 / p50 / p90 {' / '.join(f'{t:.2f}' for t in np.percentile(times, [10, 50, 90]))} s)"
        )
    if failed := len(replays) - len(ran):
        text += f", {failed} not replayed"
    return text
