"""What a stress sweep runs: its settings, the latency handling of each, and which runs they can share.

A *setting* is a set of receiver-side faults (docs/architecture.md, "Faults") applied together: one point of a
one-parameter sweep on a link (``wheel_cmd delay_ms=250``), a point of a grid over several links at once, or a
named combination from a TOML file. *Handling* says which latency compensation is on: the estimator's (late
detections applied at their exposure) and the commands' (the planner and the capture service acting for the moment
their command takes effect, docs/latency.md); ``all`` is the whole chain, ``none`` neither.

A setting can also impair a *wire*: the link of a multi-host run's host to the world's (deploy/multihost.py: h2
carries perception and the estimator, h3 the planner and the capture service), delayed by the userspace impairer
both ways. That is latency as it is on a network, in wall time, so it only means something in realtime; the
handling part that acts on it is the one whose inputs it makes late (the estimator's on h2, the commands' on h3).

Runs are shared wherever the result cannot differ: a handling part changes nothing on a setting that delays none
of the edges it handles (no delay or jitter there), so only the parts that *act* name a run; every setting without
faults is the one zero-fault baseline, run once. The same seeds run in every setting, so curves are paired and
differ only by the fault.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass
from pathlib import Path

#: a link the user names -> the receiving edges its faults go on
LINKS = {
    "detection": ("estimator/detection",),
    "estimate": ("planner/estimate", "capture/estimate"),
    "wheel_cmd": ("world/wheel_cmd",),
    "arm_cmd": ("world/arm_cmd",),
}
PARAMETERS = ("delay_ms", "jitter_ms", "drop")
#: a part of the latency handling -> (the edges whose lateness it compensates, the scenario switches that turn it on)
PARTS = {
    "estimator": (("estimator/detection",), ("estimator.delay_compensation",)),
    "commands": (
        ("world/wheel_cmd", "world/arm_cmd"),
        ("planner.command_compensation", "capture.command_compensation"),
    ),
}
#: a multi-host run's host -> the handling part that compensates a delay on its wire
WIRES = {"h2": "estimator", "h3": "commands"}
WIRE_PARAMETERS = ("delay_ms", "jitter_ms")  # a TCP relay cannot drop: a loss on TCP is a retransmission's delay
HANDLING = {"all": ("estimator", "commands"), "estimator": ("estimator",), "commands": ("commands",), "none": ()}

Faults = tuple[tuple[str, tuple[tuple[str, float], ...]], ...]  # ((edge, ((parameter, value), ...)), ...) sorted


@dataclass(frozen=True)
class Setting:
    name: str
    faults: Faults
    curve: tuple[str, str, float] | None = None  # (link, parameter, value) of a one-parameter sweep point
    wire: Faults = ()  # ((host, ((parameter, value), ...)), ...): the impairer on that host's link

    @property
    def zero(self) -> bool:
        return not self.faults and not self.wire  # _faults() keeps no zero value

    def acting(self, handling: str) -> tuple[str, ...]:
        """The handling parts that can change this setting's result: those compensating a delayed edge or wire."""
        return tuple(part for part in HANDLING[handling] if _acts(part, self.faults, self.wire))


@dataclass(frozen=True)
class Run:
    """One set of episodes: a fault set with the handling parts that act on it."""

    faults: Faults
    parts: tuple[str, ...]
    wire: Faults = ()

    @property
    def tag(self) -> str:
        if not self.faults and not self.wire:
            return "baseline"
        named = [(e.replace("/", "."), ps) for e, ps in self.faults] + [(f"wire.{h}", ps) for h, ps in self.wire]
        faults = "+".join(f"{e}-" + "-".join(f"{p}{v:g}" for p, v in ps) for e, ps in named)
        return f"{faults}--{'-'.join(self.parts) or 'none'}"

    def switches(self) -> dict[str, bool]:
        """The scenario's switches for this run: every part on or off (a part that does not act is left on)."""
        on = set(self.parts) | {p for p in PARTS if not _acts(p, self.faults, self.wire)}
        return {key: part in on for part, (_, keys) in PARTS.items() for key in keys}


def _acts(part: str, faults: Faults, wire: Faults = ()) -> bool:
    """Does ``part`` compensate an edge these faults make late (a delay or jitter; a drop alone is not late), or a
    host whose wire is delayed?"""
    late = {edge for edge, params in faults if any(p != "drop" and v > 0 for p, v in params)}
    return bool(late & set(PARTS[part][0])) or any(WIRES[host] == part for host, _ in wire)


def _faults(by_edge: dict[str, dict[str, float]]) -> Faults:
    clean = {e: {p: float(v) for p, v in ps.items() if float(v) != 0.0} for e, ps in by_edge.items()}
    return tuple(sorted((e, tuple(sorted(ps.items()))) for e, ps in clean.items() if ps))


def _split(where: str, by_link: dict[str, dict[str, float]]) -> tuple[Faults, Faults]:
    """Per-link parameters -> (runtime faults by edge, wire impairments by host); ValueError naming ``where``."""
    edges = {edge: ps for link, ps in by_link.items() if link not in WIRES for edge in LINKS[link]}
    wires = {host: ps for host, ps in by_link.items() if host in WIRES}
    for host, ps in wires.items():
        if any(float(v) for p, v in ps.items() if p not in WIRE_PARAMETERS):
            raise ValueError(f"{where}: wire {host}: only {WIRE_PARAMETERS} (a TCP relay cannot drop; a drop "
                             f"belongs on a runtime link: {', '.join(LINKS)})")  # fmt: skip
    return _faults(edges), _faults(
        {h: {p: v for p, v in ps.items() if p in WIRE_PARAMETERS} for h, ps in wires.items()}
    )


def sweep(links: list[str], values: dict[str, list[float]]) -> list[Setting]:
    """One-parameter sweeps: each link, each parameter, each value on its own."""
    out = []
    for link in links:
        for parameter in PARAMETERS:
            for v in values.get(parameter) or []:
                faults, wire = _split(f"--links {link}", {link: {parameter: v}})
                out.append(Setting(f"{link} {parameter}={v:g}", faults, (link, parameter, float(v)), wire))
    return out


def grid(links: list[str], values: dict[str, list[float]]) -> list[Setting]:
    """Every combination of the parameters' values, applied to all the links at once."""
    axes = [(p, values.get(p) or [0.0]) for p in PARAMETERS]
    out = []
    for combo in itertools.product(*(vs for _, vs in axes)):
        params = dict(zip((p for p, _ in axes), combo))
        faults, wire = _split(f"--grid {','.join(links)}", {link: dict(params) for link in links})
        name = f"{'+'.join(links)} " + " ".join(f"{p}={v:g}" for p, v in params.items() if v)
        out.append(Setting(name.strip(), faults, wire=wire))
    return out


def from_file(path: Path) -> list[Setting]:
    """Named combinations: ``[[setting]]`` tables with a ``name``, ``[setting.faults."<receiver>/<topic>"]`` and
    ``[setting.wire.<host>]`` (h2 or h3 of a multi-host run)."""
    data = tomllib.loads(Path(path).read_text())
    out = []
    for i, entry in enumerate(data.get("setting", [])):
        where = f"{path}: setting[{i}]"
        faults, wire = entry.get("faults", {}), entry.get("wire", {})
        for kind, table, allowed in (("faults", faults, PARAMETERS), ("wire", wire, WIRE_PARAMETERS)):
            for key, params in table.items():
                if unknown := set(params) - set(allowed):
                    raise ValueError(f"{where}.{kind}.{key}: unknown {sorted(unknown)}; parameters are {allowed}")
        if unknown := set(wire) - set(WIRES):
            raise ValueError(f"{where}.wire: unknown host {sorted(unknown)}; hosts are {', '.join(WIRES)}")
        out.append(Setting(str(entry.get("name", f"setting {i}")), _faults(faults), wire=_faults(wire)))
    return out


def plan(settings: list[Setting], handlings: list[str]) -> tuple[list[Run], dict[tuple[str, str], Run]]:
    """The distinct runs, and which run answers each (setting name, handling). The baseline always runs."""
    baseline = Run((), ())
    runs: dict[Run, None] = {baseline: None}
    answer: dict[tuple[str, str], Run] = {}
    for setting in settings:
        for handling in handlings:
            run = baseline if setting.zero else Run(setting.faults, setting.acting(handling), setting.wire)
            runs.setdefault(run, None)
            answer[(setting.name, handling)] = run
    return list(runs), answer
