"""The dataflow graph (deploy/graph.toml): which service publishes and subscribes to what.

Loaded and checked once (topics against ``messages.keys.TOPICS``, every edge against its publisher); the
launcher starts services from it and passes the same file to each of them, and the node runtime declares each
service's inputs and outputs from it, so the dataflow is written once.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from messages import TOPICS

GRAPH_FILE = Path(__file__).resolve().parents[2] / "deploy" / "graph.toml"


class GraphError(ValueError):
    pass


@dataclass(frozen=True)
class Input:
    """A subscription. ``lag`` = 1 marks a feedback edge: in lockstep, step k joins this input's tick k - 1
    (a one-tick delay, as a discrete-time system's state), so a cycle in the graph cannot deadlock."""

    publisher: str
    topic: str
    lag: int = 0

    @property
    def name(self) -> str:
        return f"{self.publisher}/{self.topic}"


@dataclass(frozen=True)
class RestartPolicy:
    """What the launcher does when the service's process dies (as ROS 2 launch ``respawn``, dora ``restart_policy``).

    ``never``: the run fails (exit 1, naming it). ``on-failure``: in realtime pacing it is started again after
    ``backoff_s`` (doubled for each restart already made within the last ``window_s``), at most ``max_restarts``
    times within ``window_s``; past that the run fails. Lockstep runs never restart: the inputs of the tick the
    world waits on were sent before the new process could hear them.
    """

    policy: str = "never"
    max_restarts: int = 3
    window_s: float = 60.0
    backoff_s: float = 0.5

    def __post_init__(self):
        if self.policy not in ("never", "on-failure"):
            raise ValueError(f"restart must be 'never' or 'on-failure', got {self.policy!r}")
        if not (isinstance(self.max_restarts, int) and 0 <= self.max_restarts <= 100):
            raise ValueError(f"max_restarts must be an integer in [0, 100], got {self.max_restarts!r}")
        for name, hi in (("window_s", 3600.0), ("backoff_s", 60.0)):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 <= v <= hi):
                raise ValueError(f"{name} must be a number in [0, {hi:g}], got {v!r}")


@dataclass(frozen=True)
class ServiceSpec:
    name: str
    module: str
    publishes: tuple[str, ...]
    subscribes: tuple[Input, ...]
    trigger: Input | None
    clock: Input | None = None  # realtime: where the service reads sim time (not joined in lockstep)
    restart: RestartPolicy = RestartPolicy()

    def input_named(self, topic: str) -> Input | None:
        return next((i for i in self.subscribes if i.topic == topic), None)


@dataclass(frozen=True)
class Graph:
    services: dict[str, ServiceSpec]
    path: Path = GRAPH_FILE  # the file it was read from: every service of a run reads the same one

    @property
    def publishers(self) -> dict[str, str]:
        """topic -> the one service that publishes it."""
        return {t: spec.name for spec in self.services.values() for t in spec.publishes}

    def publisher_of(self, topic: str) -> str:
        for spec in self.services.values():
            if topic in spec.publishes:
                return spec.name
        raise GraphError(f"no service publishes {topic!r}")

    def check_fault_key(self, key: str) -> str | None:
        """None when ``<receiver>/<topic>`` names a real subscription, else the reason it does not."""
        receiver, _, topic = key.partition("/")
        spec = self.services.get(receiver)
        if spec is None:
            return f"no service named {receiver!r} (services: {', '.join(self.services)})"
        if spec.input_named(topic) is None:
            subs = ", ".join(i.topic for i in spec.subscribes)
            return f"{receiver} does not subscribe to {topic!r} (it subscribes to: {subs})"
        return None


def load_graph(path: str | Path = GRAPH_FILE) -> Graph:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise GraphError(f"{path}: {exc}") from None
    services = {}
    for name, body in data.get("services", {}).items():
        services[name] = _service(path, name, body)
    if "world" not in services:
        raise GraphError(f"{path}: a graph needs the world service")
    _check_edges(path, services)
    return Graph(services, path.resolve())


def _check_edges(path: Path, services: dict[str, ServiceSpec]) -> None:
    """Each topic has one publisher, and every subscription names a service that publishes that topic."""
    publisher: dict[str, str] = {}
    for spec in services.values():
        for topic in spec.publishes:
            if topic in publisher:
                raise GraphError(f"{path}: services.{spec.name}.publishes: {topic} is also published by "
                                 f"{publisher[topic]}")  # fmt: skip
            publisher[topic] = spec.name
    for spec in services.values():
        for inp in (*spec.subscribes, *([spec.clock] if spec.clock else [])):
            if publisher.get(inp.topic) != inp.publisher:
                who = publisher.get(inp.topic)
                says = f"it is published by {who}" if who else "no service publishes it"
                raise GraphError(f"{path}: services.{spec.name}: {inp.name}: {inp.publisher} does not publish "
                                 f"{inp.topic} ({says})")  # fmt: skip


def _service(path: Path, name: str, body: dict) -> ServiceSpec:
    where = f"{path}: services.{name}"
    for key in ("module", "publishes", "subscribes"):
        if key not in body:
            raise GraphError(f"{where}.{key}: missing")
    for topic in body["publishes"]:
        if topic not in TOPICS:
            raise GraphError(f"{where}.publishes: {topic} is not in the message table")
    lagged = set(body.get("lagged", []))
    inputs = tuple(_input(where, s, lag=int(s in lagged)) for s in body["subscribes"])
    if unknown := lagged - set(body["subscribes"]):
        raise GraphError(f"{where}.lagged: {', '.join(sorted(unknown))} not among its subscriptions")
    trigger = next((i for i in inputs if i.name == body["trigger"]), None) if "trigger" in body else None
    if "trigger" in body and trigger is None:
        raise GraphError(f"{where}.trigger: {body['trigger']} is not one of its subscriptions")
    clock = _input(f"{where}.clock", body["clock"]) if "clock" in body else None
    try:
        restart = RestartPolicy(
            body.get("restart", "never"),
            body.get("max_restarts", 3),
            body.get("restart_window_s", 60.0),
            body.get("restart_backoff_s", 0.5),
        )
    except ValueError as exc:
        raise GraphError(f"{where}.restart: {exc}") from None
    return ServiceSpec(name, body["module"], tuple(body["publishes"]), inputs, trigger, clock, restart)


def _input(where: str, text: str, lag: int = 0) -> Input:
    publisher, _, topic = text.partition("/")
    if not publisher or topic not in TOPICS:
        raise GraphError(f"{where}: {text!r} is not <publisher>/<topic> of a topic in the message table")
    return Input(publisher, topic, lag)
