"""`capture run`: start the five services as OS processes, supervise one episode, stop every one of them.

The launcher's own zenoh session is the run's router (loopback, a free port); every service connects to it as a
client. It records every message, waits for every liveliness token, watches for the world's ``end`` or
``failure`` event and for children that die, then asks each service for its counters, stops the children by
their PIDs (SIGTERM, then SIGKILL after a grace period) and writes the report.

Exit status: 0 the episode ran to its end (captured or not), 1 the system failed (a service died, a tick timed
out, start-up timed out, the output could not be written), 2 bad input (handled before this module runs);
interrupted: 130 for SIGINT, 143 for SIGTERM, both with the partial report.
"""

from __future__ import annotations

import contextlib
import json
import logging
import signal
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from messages import NodeStats, alive_pattern, decode, stats_key
from services.common.config import Scenario, dump_scenario
from services.runtime.graph import Graph
from services.runtime.session import ZenohSettings, free_tcp_port, open_session

from .channels import Channels
from .recorder import RECORDING, Recorder
from .security import Credentials, access_control, as_tls, make_credentials, san_hosts
from .supervision import RestartBudget, die_with_parent

log = logging.getLogger("capture.launcher")

STARTUP_TIMEOUT_S = 60.0
STOP_GRACE_S = 5.0


@dataclass(frozen=True)
class Placement:
    """Where a service runs: inside network namespace ``netns`` (a host), reaching the router at ``connect``."""

    netns: str
    connect: str

    @classmethod
    def parse(cls, text: str) -> tuple[str, Placement]:
        """``SERVICE=NETNS@ENDPOINT``, e.g. ``perception=cap-h2@tcp/10.201.1.1:7447``."""
        service, sep, rest = text.partition("=")
        netns, sep2, connect = rest.partition("@")
        if not (sep and sep2 and service and netns and "/" in connect):
            raise ValueError(
                f"--place {text!r}: expected SERVICE=NETNS@ENDPOINT (e.g. perception=h2@tcp/10.0.0.1:7447)"
            )
        return service, cls(netns, connect)


@dataclass
class RunOptions:
    out: Path
    gui: bool = False
    record_images: bool = True
    wall_timeout_s: float | None = None  # None: derived from the scenario's time limit
    router_listen: tuple[str, ...] = ()  # extra router endpoints (multi-host); loopback is always there
    placement: dict[str, Placement] = field(default_factory=dict)  # services started in other namespaces
    secure: bool = False  # mutual TLS on every link and the graph's access control at the router
    credentials: Credentials | None = None  # secured with the user's certificates (--tls-dir), already checked
    live: object | None = None  # a deploy.live_view.LiveView fed every recorded channel message (--foxglove)
    run_id: str | None = None  # None: a fresh one (new_run_id)


@dataclass
class RunResult:
    status: int
    reason: str
    run_id: str
    out: Path
    stats: dict[str, NodeStats] = field(default_factory=dict)
    wall_s: float = 0.0
    episode_wall_s: float = 0.0
    publishers: dict[str, str] = field(default_factory=dict)  # topic -> its service (the graph's): the report's
    secure: bool = False
    restarts: dict[str, dict] = field(default_factory=dict)  # service -> {"count", "lost_s"} (realtime restarts)
    launcher_cpu_s: float | None = None  # this process's CPU (router, recorder) from the first clock to the last
    clocks: int = 0  # clock messages seen (the ticks the launcher's CPU is spread over)


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the children are stopped and the partial report written."""


def raise_terminated(signum, _frame) -> None:
    raise Terminated


def handle_stop_signals() -> None:
    """Ctrl-C (SIGINT) and SIGTERM both stop the children and write the partial report (130 and 143).

    SIGINT is set explicitly: a process started from a script's background job (``capture run ... &``, nohup,
    most CI runners) inherits SIGINT as ignored, and Python then leaves it so; a supervisor asked to stop by
    ``kill -INT <pid>`` must stop all the same."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, raise_terminated)


class _Watch:
    """What the launcher learns from the bus while it supervises (filled from zenoh threads)."""

    def __init__(self, publishers: dict[str, str]):
        self.publishers = publishers  # topic -> its service: only the world's clock and events count
        self.alive: set[str] = set()
        self.ended = threading.Event()
        self.end_kind = ""
        self.end_reason = ""
        self.first_clock_wall: float | None = None
        self.last_clock_wall: float | None = None
        self.first_clock_cpu = self.last_clock_cpu = 0.0  # this process's CPU time then (the router, the recorder)
        self.clocks = 0

    def on_message(self, wall: float, service: str, topic: str, payload: bytes) -> None:
        if self.publishers.get(topic) != service:
            return
        if topic == "clock":
            self.last_clock_cpu = time.process_time()
            if self.first_clock_wall is None:
                self.first_clock_wall, self.first_clock_cpu = wall, self.last_clock_cpu
            self.last_clock_wall = wall
            self.clocks += 1
        elif topic == "event":
            try:
                event = decode(service, topic, payload)
            except ValueError:
                return
            if event.kind in ("end", "failure"):
                self.end_kind, self.end_reason = event.kind, event.reason
                self.ended.set()

    def on_alive(self, sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if str(sample.kind).endswith("PUT"):
            self.alive.add(name)
        else:
            self.alive.discard(name)


def new_run_id() -> str:
    return "r" + uuid.uuid4().hex[:12]


def records_images(scenario: Scenario, opts: RunOptions) -> bool:
    """Whether the recording holds camera pixels (and so an image channel)."""
    return opts.record_images and scenario.camera.mode == "render"


def run_episode(scenario: Scenario, graph: Graph, opts: RunOptions) -> RunResult:
    run_id = opts.run_id or new_run_id()
    out = opts.out
    try:
        (out / "logs").mkdir(parents=True, exist_ok=True)
        scenario_path = dump_scenario(scenario, out / "scenario.json")
    except OSError as exc:
        return RunResult(1, f"cannot write the run folder {out}: {exc.strerror or exc}", run_id, out)
    try:
        router, credentials = _router_settings(graph, run_id, opts)
    except OSError as exc:
        return RunResult(1, f"cannot write the run's certificates into {out}: {exc.strerror or exc}", run_id, out)
    endpoint = router.listen[0]
    session = open_session(router)
    watch = _Watch(graph.publishers)
    channels = Channels(scenario.geometry, graph.publishers)
    recorder = Recorder(session, run_id, out / RECORDING, opts.record_images, watch.on_message, channels, opts.live)
    alive_sub = session.liveliness().declare_subscriber(alive_pattern(run_id), watch.on_alive, history=True)
    t0 = time.monotonic()
    procs: dict[str, subprocess.Popen] = {}
    result = RunResult(1, "", run_id, out, publishers=graph.publishers, secure=opts.secure)
    try:
        start = _start(graph, run_id, scenario_path, endpoint, out, opts, credentials, procs)
        restarts = _Restarts(graph, start)
        result.restarts = restarts.report
        result.status, result.reason = _supervise(graph, scenario, procs, watch, opts, t0, recorder, restarts)
        if result.status == 0:
            lockstep = scenario.clock.mode == "lockstep"
            result.stats = _collect_stats(session, run_id, graph, lockstep, skip=restarts.restarted)
        else:
            result.stats = _query(session, run_id, graph)
        restarts.note_rejoins(result.stats)
    except Terminated:
        result.status, result.reason = 143, "terminated (SIGTERM)"
    except KeyboardInterrupt:
        result.status, result.reason = 130, "interrupted (Ctrl-C)"
    except OSError as exc:  # a log file could not be opened: the output is unwritable
        result.status, result.reason = 1, f"cannot write the run folder {out}: {exc.strerror or exc}"
    finally:
        _stop(procs)
        alive_sub.undeclare()
        recorder.close()
        session.close()
    if recorder.failure and result.status in (0, 1):
        result.status, result.reason = 1, recorder.failure
    result.wall_s = time.monotonic() - t0
    if watch.first_clock_wall is not None and watch.last_clock_wall is not None:
        result.episode_wall_s = watch.last_clock_wall - watch.first_clock_wall
        result.launcher_cpu_s, result.clocks = watch.last_clock_cpu - watch.first_clock_cpu, watch.clocks
    return result


def _router_settings(graph: Graph, run_id: str, opts: RunOptions) -> tuple[ZenohSettings, Credentials | None]:
    """The run's router: loopback on a free port plus the extra endpoints; secured: TLS only, with the run's
    credentials (SANs for every address a service dials) and the graph's access control (deploy/security.py)."""
    port = free_tcp_port()
    if not opts.secure:
        return ZenohSettings(mode="router", listen=(f"tcp/127.0.0.1:{port}", *opts.router_listen)), None
    dialled = [*opts.router_listen, *(p.connect for p in opts.placement.values())]
    credentials = opts.credentials or make_credentials(opts.out / "tls", list(graph.services), san_hosts(dialled))
    listen = (f"tls/127.0.0.1:{port}", *(as_tls(e) for e in opts.router_listen))
    policy = json.dumps(access_control(graph, run_id))
    return ZenohSettings(mode="router", listen=listen, tls=credentials.router, access_control=policy), credentials


def _start(graph: Graph, run_id: str, scenario_path: Path, endpoint: str, out: Path, opts: RunOptions,
           credentials: Credentials | None, procs: dict[str, subprocess.Popen], names=None):  # fmt: skip
    """Start every service (or those ``names``) into ``procs``, each as soon as it runs, so a signal during the
    start-up still finds the ones already started to stop; returns the function that starts one again
    (restarts)."""

    def start(name: str, rejoin: bool = False) -> subprocess.Popen:
        place = opts.placement.get(name)
        prefix = ["ip", "netns", "exec", place.netns] if place else []  # exec keeps the PID: we stop it by PID
        connect = place.connect if place else endpoint
        cmd = [
            *prefix, sys.executable, "-m", "deploy.cli", "service", name,
            "--run-id", run_id, "--scenario", str(scenario_path),
            "--mode", "client", "--connect", as_tls(connect) if credentials else connect, "--artifacts", str(out),
            "--graph", str(graph.path),
        ]  # fmt: skip
        if credentials is not None:
            tls = credentials.services[name]
            cmd += ["--tls-ca", tls.ca, "--tls-cert", tls.cert, "--tls-key", tls.key]
        if opts.gui and name == "world":
            cmd.append("--gui")
        if rejoin:  # a restart: in lockstep it answers the tick the world holds, then joins the next
            cmd.append("--rejoin")
        with (out / "logs" / f"{name}.log").open("ab") as logf:  # a restarted service's log goes on
            return subprocess.Popen(
                cmd, stdout=logf, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, preexec_fn=die_with_parent
            )

    for name in graph.services if names is None else names:
        procs[name] = start(name)
    return start


def _dead(procs: dict[str, subprocess.Popen], skip=()) -> tuple[str, str] | None:
    """(name, reason) of a service whose process has exited (those in ``skip`` are being restarted)."""
    for name, p in procs.items():
        code = p.poll()
        if code is not None and name not in skip:
            return name, f"service {name} exited with status {code} (see logs/{name}.log)"
    return None


class _Restarts:
    """The graph's restart policies at work: restart budgets, pending starts, the time lost.

    Both pacings: in realtime the new process steps on its next trigger; in lockstep the world holds its tick
    (up to ``clock.tick_timeout_s``) and the new process rejoins at it (``--rejoin``, services/runtime/node.py).
    """

    def __init__(self, graph: Graph, start):
        self.start = start
        self.budgets = {n: RestartBudget(s.restart) for n, s in graph.services.items()}
        self.pending: dict[str, float] = {}  # name -> monotonic time to start it again
        self.down: dict[str, float] = {}  # name -> when it was found dead (until its token is back)
        self.report: dict[str, dict] = {}  # name -> {"count", "lost_s"}

    @property
    def restarted(self) -> set[str]:
        return set(self.report)

    def died(self, name: str, now: float, watch: _Watch) -> bool:
        """True when the dead service will be restarted (after its backoff)."""
        budget = self.budgets.get(name)
        backoff = budget.grant(now) if budget is not None else None
        if backoff is None:
            return False
        log.warning("service %s died; restarting it in %.1f s (restart %d)", name, backoff, budget.count)
        watch.alive.discard(name)
        self.pending[name], self.down[name] = now + backoff, now
        row = self.report.setdefault(name, {"count": 0, "lost_s": 0.0})
        row["count"] += 1
        return True

    def note_rejoins(self, stats: dict[str, NodeStats]) -> None:
        """Lockstep: the tick the last new process of each restarted service answered without inputs."""
        for name, row in self.report.items():
            if name in stats and stats[name].rejoined_at >= 0:
                row["rejoined_at_tick"] = stats[name].rejoined_at

    def tick(self, now: float, procs: dict, watch: _Watch) -> None:
        for name, due in list(self.pending.items()):
            if now >= due:
                procs[name] = self.start(name, rejoin=True)
                del self.pending[name]
        for name, since in list(self.down.items()):
            if name not in self.pending and name in watch.alive:  # its new token: it hears again
                self.report[name]["lost_s"] += now - since
                del self.down[name]


def _supervise(graph, scenario, procs, watch: _Watch, opts: RunOptions, t0: float, recorder,
               restarts: _Restarts) -> tuple[int, str]:  # fmt: skip
    deadline = t0 + STARTUP_TIMEOUT_S
    while not set(graph.services) <= watch.alive:
        if recorder.failure:
            return 1, recorder.failure
        if died := _dead(procs):
            return 1, died[1]
        if time.monotonic() > deadline:
            missing = ", ".join(sorted(set(graph.services) - watch.alive))
            return 1, f"start-up timed out after {STARTUP_TIMEOUT_S:g} s: no liveliness token from {missing}"
        time.sleep(0.05)
    limit = opts.wall_timeout_s or _wall_budget(scenario)
    deadline = time.monotonic() + limit
    while not watch.ended.wait(0.05):
        if recorder.failure:
            return 1, recorder.failure
        now = time.monotonic()
        restarts.tick(now, procs, watch)
        if (died := _dead(procs, skip=restarts.pending)) and not restarts.died(died[0], now, watch):
            if watch.ended.wait(0.5):  # the world may have published its failure just before exiting
                break
            made = restarts.report.get(died[0], {}).get("count", 0)
            return 1, died[1] + (f" after {made} restarts" if made else "")
        if time.monotonic() > deadline:
            return 1, f"the episode did not end within {limit:g} s of wall time"
    if watch.end_kind == "failure":
        return 1, f"world: {watch.end_reason}"
    return 0, watch.end_reason


def _wall_budget(scenario: Scenario) -> float:
    """A generous wall-clock cap: realtime needs the time limit / rate; lockstep is normally faster."""
    c = scenario.clock
    pace = scenario.time_limit_s / c.rate if c.mode == "realtime" else scenario.time_limit_s * 4
    return pace + c.tick_timeout_s + 60.0


def _settled(graph: Graph, stats: dict[str, NodeStats], lockstep: bool = True, skip=frozenset()) -> bool:
    """Every message published on an edge has reached its receiver (the counters can no longer change).

    In lockstep also: every service has stepped every tick the world published. After a capture the episode
    ends on a tick the services still answer; without this the counters could be read before or after those
    answers, and two same-seed runs would differ by them.
    """
    if set(stats) != set(graph.services):
        return False
    clock_from = graph.publisher_of("clock")
    ticks = stats[clock_from].published.get("clock", 0)
    stepped = {n: st.tick + 1 if n in skip else st.steps for n, st in stats.items()}  # a restart: its last tick
    if lockstep and any(stepped[name] < ticks for name in stats if name != clock_from):
        return False
    for name, spec in graph.services.items():
        for inp in spec.subscribes:
            if name in skip or inp.publisher in skip:  # a restarted process counts only since its restart
                continue
            st = stats[name]
            got = sum(c.get(inp.topic, 0) for c in (st.received, st.rejected, st.shed, st.stale))
            if got < stats[inp.publisher].published.get(inp.topic, 0):  # >=: strangers may publish too
                return False
    return True


def _collect_stats(session, run_id: str, graph: Graph, lockstep: bool, timeout: float = 10.0,
                   skip=frozenset()) -> dict[str, NodeStats]:  # fmt: skip
    """Counters once the last messages of the episode have landed, so same-seed runs report the same numbers:
    settled (``_settled``) and unchanged since the previous query, since a stranger's messages also count towards
    "received at least what was published" while the episode's own last ones may still be on their way.
    A restarted service (``skip``) counts only since its restart: its edges are not waited for."""
    deadline = time.monotonic() + timeout
    previous = None
    while True:
        stats = _query(session, run_id, graph)
        done = stats == previous and _settled(graph, stats, lockstep, skip)
        if done or time.monotonic() > deadline:
            if not done:
                log.warning("message counters did not settle within %g s", timeout)
            return stats
        previous = stats
        time.sleep(0.05)


def _query(session, run_id: str, graph: Graph) -> dict[str, NodeStats]:
    stats = {}
    for name in graph.services:
        for reply in session.get(stats_key(run_id, name), timeout=2.0):
            if reply.ok is not None:
                with contextlib.suppress(ValueError):
                    stats[name] = decode_stats(reply.ok.payload.to_bytes())
    return stats


def decode_stats(payload: bytes) -> NodeStats:
    return msgspec.msgpack.decode(payload, type=NodeStats)


def _stop(procs: dict[str, subprocess.Popen]) -> None:
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    for name, p in procs.items():
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            log.warning("service %s (pid %d) ignored SIGTERM; killing it", name, p.pid)
            p.kill()
            p.wait()


def write_json(path: Path, data) -> None:
    Path(path).write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
