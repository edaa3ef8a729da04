"""The node runtime shared by every process: binds a pure algorithm to the bus.

A :class:`Node` opens the zenoh session, declares the service's inputs and outputs from the graph file, counts
what it publishes, receives, rejects and what its fault gates drop, answers those counters on a queryable, and
declares a liveliness token once everything else is declared (so a token that is up means the service hears).

Zenoh callbacks only queue raw bytes; decoding, fault injection and stepping all happen on the node's main thread,
in arrival order, so a service's algorithm never sees concurrency.

Pacing (docs/architecture.md, "Clocks"):

- lockstep: :meth:`Node.wait_tick` joins the inputs on ``tick``. It waits until every subscribed topic's raw
  message for tick k has arrived, then delivers what the fault gates release at tick k (in sim time). Upstream
  publishes exactly one message per topic per tick, so the join always completes and the run is deterministic.
- realtime: :meth:`Node.serve` steps whenever the service's trigger input is released, with everything released
  since the last step; the current sim time is extrapolated from the world's last clock message.

Rejoining (lockstep, a process the launcher restarted: ``RunContext.rejoin``): the inputs of the tick the world
holds were sent before this process could hear them, so it asks the world (its stats queryable) which tick that
is, answers it with the step's reply to no inputs (the planner stands still, the estimator has no track yet) and
joins the next tick. The world's ``tick`` is set before it publishes that tick, and this process has declared its
subscriptions before it asks, so every input of the next tick, sent after the world moves on, reaches it; only a
feedback input (lagged: the answer to the held tick) may have gone out before, so that one tick does without it.
Messages for a tick already stepped (the old process's answers, duplicates) are dropped and counted as ``stale``.

No message stops a service (issue 17). A payload that does not decode is counted in ``rejected`` (with its sender
in ``rejected_from``) and logged once per topic and sender. A step that raises is counted under ``rejected["step"]``,
logged once per exception type, and the service still publishes for that tick (lockstep needs one output per topic
per tick): the step's ``fallback(tick, now)`` when it has one (the planner's stops the robot), else its previous
outputs re-stamped to this tick (hold); before it has any output, nothing. Queues are bounded and what they shed is
counted in ``shed``: raw arrivals beyond ``MAX_QUEUED``, lockstep ticks more than ``JOIN_WINDOW`` ahead of the join,
and held (delayed) messages beyond ``MAX_HELD``.

A step may have an ``after_publish()``: the node calls it once the step's outputs are out. Work a step starts for
later (the planner's solve worker) starts there, so it cannot delay this tick's messages: a zenoh put releases
the GIL, and a thread started before it would hold the GIL for a switch interval as the put came back.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import queue
import signal
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import msgspec

from messages import Message, MessageError, NodeStats, alive_key, decode, encode, stats_key, topic_key
from services.common.config import Scenario

from .faults import FaultGate
from .graph import Graph, ServiceSpec
from .session import ZenohSettings, open_session
from .timing import StepTiming

log = logging.getLogger("capture.node")

MAX_QUEUED = 10_000  # raw arrivals not yet decoded (a flood is shed here, counted, instead of eating memory)
MAX_HELD = 10_000  # decoded messages held by the fault gates or waiting for their tick
JOIN_WINDOW = 1_000  # lockstep: ticks ahead of the one being joined that a message may be for (50 s at 50 ms)

Inbox = dict[str, list[Message]]
Step = Callable[[int, float, Inbox], dict[str, Message]]


@dataclass(frozen=True)
class RunContext:
    """Everything a service process is started with."""

    run_id: str
    service: str
    scenario: Scenario
    zenoh: ZenohSettings
    graph: Graph
    artifacts: Path | None = None  # where the service may write files (the world's overview images)
    gui: bool = False
    rejoin: bool = False  # a restarted process: lockstep rejoins at the world's current tick

    @property
    def spec(self) -> ServiceSpec:
        return self.graph.services[self.service]


class Latest:
    """The newest message of each input: a step whose input was dropped or delayed reuses the last one."""

    def __init__(self):
        self.values: dict[str, Message] = {}

    def update(self, inbox: Inbox) -> None:
        for topic, msgs in inbox.items():
            if msgs:
                self.values[topic] = msgs[-1]

    def get(self, topic: str) -> Message | None:
        return self.values.get(topic)


class StopRequested(Exception):
    pass


class Node:
    def __init__(self, ctx: RunContext):
        self.ctx = ctx
        self.spec = ctx.spec
        self.tick_s = ctx.scenario.clock.tick_s
        self.lockstep = ctx.scenario.clock.mode == "lockstep"
        self.stop = StopEvent()  # set from signal handlers (install_signal_handlers)
        self._queue: queue.Queue = queue.Queue(maxsize=MAX_QUEUED)
        self._held: list = []  # heap of (release tick or wall time, seq, topic, message)
        self._seq = itertools.count()
        self._arrived: dict[int, set[str]] = defaultdict(set)
        self._inputs = {i.topic for i in self.spec.subscribes}
        self._lag = {i.topic: i.lag for i in self.spec.subscribes}
        self._logged_rejects: set[tuple[str, str]] = set()
        self._joining = 0  # lockstep: the tick being joined (messages beyond it + JOIN_WINDOW are shed)
        self._first = 0  # lockstep: the first tick this process joins (after a rejoin, the one after it answered)
        self._last_outputs: dict[str, Message] = {}
        self._clock: tuple[float, float] | None = None  # (stamp, monotonic arrival) of the last clock
        self.last_tick = -1
        self.steps = 0
        self._stepper: Step | None = None
        self.published: dict[str, int] = dict.fromkeys(self.spec.publishes, 0)
        self.received: dict[str, int] = dict.fromkeys(self._inputs, 0)
        self.rejected: dict[str, int] = dict.fromkeys(self._inputs, 0)
        self.rejected_from: dict[str, int] = defaultdict(int)
        self.shed: dict[str, int] = defaultdict(int)
        self.stale: dict[str, int] = defaultdict(int)
        self.rejoined_at = -1
        self.gates = {i.topic: self._gate(i.topic) for i in self.spec.subscribes}
        self.timing = StepTiming()
        self.session = open_session(ctx.zenoh)
        self._declare()

    # ------------------------------------------------------------------ declarations -------------------------

    def _gate(self, topic: str) -> FaultGate:
        f = self.ctx.scenario.faults.get(f"{self.ctx.service}/{topic}")
        seed = self.ctx.scenario.seed
        if f is None:
            return FaultGate(seed, self.ctx.service, topic)
        return FaultGate(seed, self.ctx.service, topic, f.delay_s, f.jitter_s, f.drop, f.duplicate)

    def _declare(self) -> None:
        import zenoh

        run = self.ctx.run_id
        self._subs = []
        for inp in self.spec.subscribes:
            self._subs.append(
                self.session.declare_subscriber(topic_key(run, inp.publisher, inp.topic), self._enqueue(inp))
            )
        clock = self.spec.clock
        if not self.lockstep and clock is not None:
            self._subs.append(
                self.session.declare_subscriber(topic_key(run, clock.publisher, clock.topic), self._on_clock)
            )
        congestion = zenoh.CongestionControl.BLOCK
        self._pubs = {
            t: self.session.declare_publisher(topic_key(run, self.ctx.service, t), congestion_control=congestion)
            for t in self.spec.publishes
        }
        self._stats_q = self.session.declare_queryable(stats_key(run, self.ctx.service), self._answer_stats)
        self._token = self.session.liveliness().declare_token(alive_key(run, self.ctx.service))

    def _enqueue(self, inp):
        topic, publisher, q, shed = inp.topic, inp.publisher, self._queue, self.shed

        def callback(sample) -> None:
            try:
                q.put_nowait((publisher, topic, sample.payload.to_bytes(), time.monotonic()))
            except queue.Full:
                shed[topic] += 1

        return callback

    def _on_clock(self, sample) -> None:
        try:
            clock = decode(self.spec.clock.publisher, self.spec.clock.topic, sample.payload.to_bytes())
        except MessageError as exc:
            self._reject(self.spec.clock.topic, exc)
            return
        self._clock = (clock.stamp, time.monotonic())

    def _answer_stats(self, query) -> None:
        query.reply(query.key_expr, encode(self.stats()))

    def refused(self) -> dict[str, int]:
        """Inputs that decoded but the step's algorithm refused (its ``refused`` counters, if it has them)."""
        counts = getattr(self._stepper, "refused_inputs", None)
        return dict(counts()) if callable(counts) else {}

    def stats(self) -> NodeStats:
        gates = self.gates.items()
        return NodeStats(
            tick=max(self.last_tick, 0),
            stamp=max(self.last_tick, 0) * self.tick_s,
            source=self.ctx.service,
            published=dict(self.published),
            received=dict(self.received),
            rejected=dict(self.rejected),
            dropped_by_faults={t: g.counters.dropped for t, g in gates},
            delayed_by_faults={t: g.counters.delayed for t, g in gates},
            duplicated_by_faults={t: g.counters.duplicated for t, g in gates},
            rejected_from=dict(self.rejected_from),
            shed=dict(self.shed),
            refused=self.refused(),
            stale=dict(self.stale),
            steps=self.steps,
            rejoined_at=self.rejoined_at,
            timing=self.timing.summary(),
        )

    # ------------------------------------------------------------------ publishing ---------------------------

    def publish(self, topic: str, msg: Message) -> None:
        """Put ``msg`` on ``topic``, stamped with its sequence number there (the recording's completeness check)."""
        self.published[topic] += 1
        msg.seq = self.published[topic]
        self._pubs[topic].put(encode(msg))

    def publish_all(self, outputs: dict[str, Message]) -> None:
        for topic, msg in outputs.items():
            self.publish(topic, msg)

    # ------------------------------------------------------------------ receiving ----------------------------

    def _take(self, timeout: float) -> bool:
        """Move one raw arrival (if any within ``timeout``) through decoding and the fault gate."""
        try:
            publisher, topic, payload, arrival = self._queue.get(timeout=timeout)
        except queue.Empty:
            return False
        try:
            msg = decode(publisher, topic, payload)
        except MessageError as exc:
            self._reject(topic, exc)
            return True
        gate = self.gates[topic]
        if self.lockstep:
            due = msg.tick + self._lag[topic]  # the step this message belongs to (feedback edges: the next one)
            if due > self._joining + JOIN_WINDOW:
                self.shed[topic] += 1  # far in the future: never joined, and would be held for ever
                return True
            if due < self._joining:
                self.stale[topic] += 1  # that step is done: it can no longer take it (module docstring)
                return True
            self.received[topic] += 1
            self._arrived[due].add(topic)
            releases = gate.release_ticks(msg.stamp, due, self.tick_s)
        else:
            self.received[topic] += 1
            releases = gate.release_times(arrival)
        for when in releases:
            if len(self._held) >= MAX_HELD:
                self.shed[topic] += 1
                continue
            heapq.heappush(self._held, (when, next(self._seq), topic, msg))
        return True

    def _reject(self, topic: str, exc: MessageError) -> None:
        self.rejected[topic] = self.rejected.get(topic, 0) + 1  # the clock is not an input: no key before
        self.rejected_from[f"{topic} from {exc.source}"] += 1
        if (topic, exc.source) not in self._logged_rejects:
            self._logged_rejects.add((topic, exc.source))
            log.warning(
                "%s: rejected (counted; further rejects from this sender are not logged): %s",
                self.ctx.service,
                exc,
            )

    def _release(self, upto: float) -> Inbox:
        inbox: Inbox = defaultdict(list)
        while self._held and self._held[0][0] <= upto:
            _, _, topic, msg = heapq.heappop(self._held)
            inbox[topic].append(msg)
        for msgs in inbox.values():
            msgs.sort(key=lambda m: (m.stamp, m.tick))
        return dict(inbox)

    def _required(self, k: int) -> set[str]:
        """The inputs step k joins: a feedback input has nothing to give before its first lagged tick (counted
        from this process's first tick: after a rejoin the previous tick's answers may have gone out unheard)."""
        return {t for t in self._inputs if k >= self._first + self._lag[t]}

    def missing(self, k: int) -> list[str]:
        """Inputs whose raw message for tick k has not arrived yet (for timeout messages)."""
        return sorted(self._required(k) - self._arrived.get(k, set()))

    def wait_tick(self, k: int, timeout: float | None = None) -> Inbox | None:
        """Lockstep join for tick k; None on timeout. Raises StopRequested on shutdown."""
        deadline = None if timeout is None else time.monotonic() + timeout
        self._joining = k
        required = self._required(k)
        while not required <= self._arrived.get(k, set()):
            if self.stop.is_set():
                raise StopRequested
            wait = 0.1 if deadline is None else min(0.1, deadline - time.monotonic())
            if wait <= 0:
                return None
            self._take(wait)
        self._arrived.pop(k, None)
        for old in [t for t in self._arrived if t < k]:
            del self._arrived[old]
        return self._release(k)

    def collect_until(self, deadline: float) -> Inbox:
        """Realtime: take arrivals until the wall-clock ``deadline`` and return what the gates released.

        A caller already past its deadline (a slow tick on a loaded machine) still gets everything that has
        arrived: otherwise a world that has fallen behind its schedule would never see a command again.
        """
        pending: Inbox = defaultdict(list)
        while not self.stop.is_set():
            now = time.monotonic()
            late = now >= deadline
            if late:
                while self._take(0.0):
                    pass
            else:
                self._take(deadline - now if not self._held else max(0.0, min(deadline, self._held[0][0]) - now))
            for topic, msgs in self._release(time.monotonic()).items():
                pending[topic].extend(msgs)
            if late:
                break
        return dict(pending)

    def drain(self, timeout: float = 0.1) -> None:
        """Receive (count, gate) without stepping: a finished world keeps its counters true to the wire."""
        self._take(timeout)

    def sim_now(self) -> float:
        """Realtime: the world's sim time now, extrapolated from its last clock message."""
        if self._clock is None:
            return 0.0
        stamp, arrival = self._clock
        return stamp + (time.monotonic() - arrival) * self.ctx.scenario.clock.rate

    # ------------------------------------------------------------------ service loops ------------------------

    def serve(self, step: Step) -> None:
        """Run a service: one step per tick (lockstep) or per released trigger message (realtime)."""
        self._stepper = step
        if self.lockstep:
            self._serve_lockstep(step)
        else:
            self._serve_realtime(step)

    def _serve_lockstep(self, step: Step) -> None:
        k = 0
        try:
            if self.ctx.rejoin:
                k = self._rejoin(step)
            while True:
                inbox = self.wait_tick(k)
                self._step(step, k, k * self.tick_s, inbox)
                k += 1
        except StopRequested:
            return

    def _rejoin(self, step: Step) -> int:
        """A restarted lockstep process: answer the tick the world holds without inputs; the next one to join."""
        k = self._world_tick()
        self._joining = k
        self._step(step, k, k * self.tick_s, {})
        self.rejoined_at, self._first = k, k + 1
        log.warning("%s: restarted; answered tick %d without inputs, joining tick %d", self.ctx.service, k, k + 1)
        return k + 1

    def _world_tick(self) -> int:
        """The tick the world (the clock's publisher) is at, from its stats queryable; waits until it answers."""
        world = self.ctx.graph.publisher_of("clock")
        while not self.stop.is_set():
            for reply in self.session.get(stats_key(self.ctx.run_id, world), timeout=1.0):
                if reply.ok is not None:
                    try:
                        return msgspec.msgpack.decode(reply.ok.payload.to_bytes(), type=NodeStats).tick
                    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
                        log.warning("%s: unreadable stats from %s: %s", self.ctx.service, world, exc)
            time.sleep(0.05)
        raise StopRequested

    def _serve_realtime(self, step: Step) -> None:
        trigger = self.spec.trigger.topic if self.spec.trigger else None
        pending: Inbox = defaultdict(list)
        while not self.stop.is_set():
            wait = 0.05
            if self._held:
                wait = max(0.0, min(wait, self._held[0][0] - time.monotonic()))
            self._take(wait)
            for topic, msgs in self._release(time.monotonic()).items():
                pending[topic].extend(msgs)
            if trigger in pending:
                tick = pending[trigger][-1].tick
                self._step(step, tick, self.sim_now(), dict(pending))
                pending = defaultdict(list)

    def _step(self, step: Step, tick: int, now: float, inbox: Inbox) -> None:
        started = self.timing.started()
        try:
            outputs = step(tick, now, inbox)
            if self.lockstep and set(outputs) != set(self.spec.publishes):
                raise RuntimeError(
                    f"{self.ctx.service} step for tick {tick} returned {sorted(outputs)}, "
                    f"but lockstep needs exactly one of each of {sorted(self.spec.publishes)}"
                )
        except Exception as exc:
            outputs = self._failed_step(step, tick, now, inbox, exc)
        t = time.perf_counter()
        self.publish_all(outputs)
        self.timing.published(time.perf_counter() - t)
        if callable(after := getattr(step, "after_publish", None)):
            after()
        self._last_outputs.update(outputs)
        self.last_tick = tick
        self.steps += 1
        self.timing.finished(started)

    def _failed_step(self, step, tick: int, now: float, inbox: Inbox, exc: Exception) -> dict[str, Message]:
        """Count and log a step that raised; what to publish instead (module docstring)."""
        self.count_failure(tick, inbox, exc)
        return substitute_outputs(step, tick, now, self._last_outputs, self.ctx.service)

    def count_failure(self, tick: int, inbox: Inbox, exc: Exception) -> None:
        """A step (or the world's applying of commands) raised on these inputs: count it, log once per kind."""
        senders = sorted({m.source for msgs in inbox.values() for m in msgs}) or ["?"]
        self.rejected["step"] = self.rejected.get("step", 0) + 1
        self.rejected_from[f"step from {','.join(senders)}"] += 1
        kind = type(exc).__name__
        if ("step", kind) not in self._logged_rejects:
            self._logged_rejects.add(("step", kind))
            log.error("%s: step for tick %d raised (counted; further %s are not logged): %s: %s",
                      self.ctx.service, tick, kind, kind, exc, exc_info=True)  # fmt: skip

    # ------------------------------------------------------------------ shutdown -----------------------------

    def close(self) -> None:
        """Undeclare and close the session: an unclosed zenoh session hangs the interpreter at exit."""
        try:
            self._token.undeclare()
        finally:
            self.session.close()


class StopEvent(threading.Event):
    """A threading.Event a signal handler may set: its lock is reentrant.

    Python runs signal handlers in the main thread between bytecodes, so a handler that sets a plain Event can
    interrupt the main thread while it holds that Event's (non-reentrant) lock, inside ``set`` or ``wait``, and
    then wait for that lock for ever. Two SIGTERMs close together did exactly that to services whose launcher had
    been killed (its own SIGTERM, then the parent-death SIGTERM): they hung in ``Event.set`` for good.
    """

    def __init__(self) -> None:
        super().__init__()
        self._cond = threading.Condition(threading.RLock())


def install_signal_handlers(stop: StopEvent) -> None:
    """SIGINT/SIGTERM ask the main loop to finish; the session is then closed in order."""

    def handler(signum, _frame):
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def substitute_outputs(step, tick: int, now: float, last: dict[str, Message], service: str) -> dict[str, Message]:
    """What a service publishes for a tick whose step raised: the step's ``fallback(tick, now)`` when it has one
    (the planner's stops the robot), else its previous outputs re-stamped to this tick (hold)."""
    fallback = getattr(step, "fallback", None)
    if callable(fallback):
        try:
            return fallback(tick, now)
        except Exception as again:
            log.error("%s: fallback for tick %d raised too: %s", service, tick, again)
    return {t: msgspec.structs.replace(m, tick=tick, stamp=now) for t, m in last.items()}


def run_service(ctx: RunContext, make_step: Callable[[RunContext], Step]) -> int:
    """The whole life of an ordinary service process: build the algorithm, serve, close."""
    step = make_step(ctx)
    node = Node(ctx)
    install_signal_handlers(node.stop)
    try:
        node.serve(step)
    finally:
        if callable(close := getattr(step, "close", None)):
            close()  # the step's own threads (the planner's solve worker)
        node.close()
    return 0
