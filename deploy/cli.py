"""The `capture` command line: run, service, echo (bench, bench-speed and stress: deploy/bench.py,
deploy/bench_speed.py, deploy/stress.py).

Bad input (scenario, flags, graph) is reported before anything starts, with exit status 2. A reader that closes
the output early (``capture replay ... | head``) ends the command quietly with the shell's status for a broken
pipe, 141. Every process the command starts runs the code it runs (:func:`pin_code_root`).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import math
import os
import re
import signal
import sys
import time
from pathlib import Path

from messages import message_type
from services.common.config import (
    PAPER_SCENARIO,
    PlannerSection,
    Scenario,
    ScenarioError,
    literal_choices,
    load_scenario,
    parse_assignments,
    with_overrides,
)
from services.runtime.graph import GRAPH_FILE, Graph, GraphError, load_graph
from services.runtime.session import TlsFiles, ZenohSettings

from .bench_speed import add_flags as add_bench_speed_flags
from .choices import REGISTRIES, check_choices, names
from .generator import GENERATORS

EXIT_BAD_INPUT = 2
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE  # what a shell reports for a command its reader stopped reading
FOXGLOVE_PORT = 8765  # Foxglove's default for a WebSocket connection

BENCH_DESCRIPTION = """\
Every planner runs every scenario: generated from seeds (--generator) or the *.toml files of --folder.

generators (deploy/generator.py):
  hard     (default) start 0.5-2.5 m away at any bearing, the start sector going round ahead, left, behind,
           right of the robot by seed; any heading; 3-8 legs of 2-10 s at 0-0.16 m/s, turning up to +-25 deg/s;
           120 s limit
  classic  the earlier generator: 0.8-2.0 m at any bearing, any heading, 2-5 legs of 3-10 s at 0.04-0.16 m/s,
           up to +-20 deg/s; 60 s limit
Feasible objects are slower than the robot (0.16 against 0.20 m/s), so pursuit closes in on them well inside
the limit; --infeasible-fraction adds objects faster than the robot running straight away."""


CODE_ROOT = Path(__file__).resolve().parents[1]  # the checkout whose code this command runs


class BadInput(Exception):
    pass


def pin_code_root(environ=os.environ) -> None:
    """Make every ``python -m deploy...`` this command starts (the episodes of a bench, a run's services)
    import the code it imports itself: CODE_ROOT first on their PYTHONPATH, and no working directory put before
    it (PYTHONSAFEPATH). Without it a child puts its working directory first, so with two checkouts sharing one
    environment, ``capture bench --reuse`` run in one checked its episodes with the installed checkout's code and
    ran them with the other's."""
    paths = [p for p in environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != str(CODE_ROOT)]
    environ["PYTHONPATH"] = os.pathsep.join([str(CODE_ROOT), *paths])
    environ["PYTHONSAFEPATH"] = "1"


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    pin_code_root()
    try:
        return args.func(args)
    except BadInput as exc:
        print(f"capture: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # the reader is gone: point stdout at /dev/null so the interpreter's last flush does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


# ---------------------------------------------------------------- shared flag handling -------------------------


def _scenario(args, choices=tuple(REGISTRIES)) -> Scenario:
    """The scenario with the flags' overrides, its named ``choices`` checked against their registries."""
    try:
        scenario = load_scenario(args.scenario)
        overrides = {
            "seed": getattr(args, "seed", None),
            "planner.name": getattr(args, "planner", None),
            "camera.mode": getattr(args, "camera_mode", None),
            "clock.mode": getattr(args, "clock_mode", None),
            "perception.detector": getattr(args, "detector", None),
            "estimator.filter": getattr(args, "filter", None),
            "time_limit_s": getattr(args, "time_limit", None),
        }
        overrides = {k: v for k, v in overrides.items() if v is not None}
        scenario = with_overrides(scenario, **overrides) if overrides else scenario
        check_choices(scenario, str(args.scenario or PAPER_SCENARIO), choices)
        return scenario
    except ScenarioError as exc:
        raise BadInput(str(exc)) from None


def _graph(args, scenario: Scenario) -> Graph:
    try:
        graph = load_graph(args.graph)
    except GraphError as exc:
        raise BadInput(str(exc)) from None
    for key in scenario.faults:
        if (reason := graph.check_fault_key(key)) is not None:
            raise BadInput(f"{args.scenario or 'paper scenario'}: faults.{key}: {reason}")
    return graph


def _zenoh(args, name: str | None = None) -> ZenohSettings:
    """Session flags; TLS files (``--tls-dir`` or the three ``--tls-*``) checked at the edge: the certificate
    ``name`` (a service's) must carry as its common name, none for ``echo`` (deploy/user_credentials.py)."""
    from .user_credentials import check_files, files_in

    tls_files = (args.tls_ca, args.tls_cert, args.tls_key)
    if any(tls_files) and not all(tls_files):
        raise BadInput("--tls-ca, --tls-cert and --tls-key come together")
    tls = TlsFiles(*tls_files) if all(tls_files) else None
    if getattr(args, "tls_dir", None):
        if tls is not None:
            raise BadInput("--tls-dir or --tls-ca/--tls-cert/--tls-key, not both")
        tls = files_in(Path(args.tls_dir), name)
    try:
        if tls is not None:
            check_files(tls, name, [])
        return ZenohSettings(
            mode=args.mode, connect=tuple(args.connect), listen=tuple(args.listen), multicast=args.multicast, tls=tls
        )  # fmt: skip
    except ValueError as exc:  # CredentialError among them
        raise BadInput(str(exc)) from None


def _add_zenoh_flags(p: argparse.ArgumentParser, default_mode: str) -> None:
    p.add_argument("--mode", default=default_mode, choices=["peer", "client", "router"], help="zenoh mode")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="e.g. tcp/10.0.0.1:7447")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="e.g. tcp/0.0.0.0:7447")
    p.add_argument("--multicast", action="store_true", help="turn zenoh multicast scouting on (off by default)")
    p.add_argument("--tls-ca", metavar="PEM", help="mutual TLS: the run CA (with --tls-cert and --tls-key)")
    p.add_argument("--tls-cert", metavar="PEM", help="mutual TLS: this session's certificate")
    p.add_argument("--tls-key", metavar="PEM", help="mutual TLS: this session's private key")


def _add_registry_flag(p: argparse.ArgumentParser, flag: str, key: str, **kwargs) -> None:
    """A flag taking a registry's names (deploy/choices.py), listed in its help. The metavar is what keeps the
    registries unimported while the parser is built (argparse would list ``choices`` for the usage line): every
    service process parses these flags, and the registries pull in every service's libraries."""
    p.add_argument(flag, choices=names(key), metavar="NAME", help="one of %(choices)s", **kwargs)


def _add_scenario_flags(p: argparse.ArgumentParser) -> None:
    _add_registry_flag(p, "--planner", "planner.name")
    p.add_argument("--seed", type=int)
    p.add_argument("--camera-mode", choices=literal_choices("camera.mode"))
    p.add_argument("--clock-mode", choices=literal_choices("clock.mode"))
    _add_registry_flag(p, "--detector", "perception.detector")
    _add_registry_flag(p, "--filter", "estimator.filter")
    p.add_argument("--time-limit", type=float, metavar="S")
    p.add_argument("--graph", default=str(GRAPH_FILE), help="dataflow graph file")


# ---------------------------------------------------------------- verbs ----------------------------------------


RUNS_ROOT = Path("runs")
#: what a run writes into its folder: a reused --out is cleared of these (and nothing else) before the run
RUN_OUTPUTS = ("report.json", "recording.mcap", "recording.msgpack", "scenario.json", "trajectory.png",
               "overview_*.png", "logs/*.log", "tls/*.pem", "tls/*.key")  # fmt: skip


def run_folder(out: str | None, name: str, root: Path = RUNS_ROOT) -> Path:
    """``--out`` as given, or ``runs/<name>-<time>`` with the name made a single safe path component, so a
    scenario name such as ``../../../tmp/x`` cannot put the run outside the output root."""
    if out:
        return Path(out)
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name).lstrip(".") or "run"
    folder = root / f"{safe}-{time.strftime('%Y%m%d-%H%M%S')}"
    if not folder.resolve().is_relative_to(root.resolve()):  # cannot happen with one safe component; be sure
        raise BadInput(f"scenario name {name!r} would put the run outside {root}/")
    return folder


def prepare_out(out: Path) -> list[str]:
    """Create ``out`` (exit 2 naming the reason when it cannot be a writable folder) and clear it of a previous
    run's outputs, so no old report survives a failed run; what was cleared is returned, for the user."""
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out {out}: is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".capture-write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise BadInput(f"--out {out}: not a writable folder: {exc.strerror or exc}") from None
    cleared = []
    for pattern in RUN_OUTPUTS:
        for old in sorted(out.glob(pattern)):
            try:
                old.unlink()
            except OSError as exc:
                raise BadInput(f"--out {out}: cannot clear the previous run's {old.name}: {exc.strerror}") from None
            cleared.append(str(old.relative_to(out)))
    return cleared


def cmd_run(args) -> int:
    from .launcher import Placement, RunOptions, handle_stop_signals, new_run_id, run_episode
    from .report import finish_run

    scenario = _scenario(args)
    graph = _graph(args, scenario)
    out = run_folder(args.out, scenario.name)
    placement = {}
    for text in args.place:
        try:
            service, place = Placement.parse(text)
        except ValueError as exc:
            raise BadInput(str(exc)) from None
        if service not in graph.services:
            raise BadInput(f"--place {text!r}: unknown service {service!r}")
        placement[service] = place
    secure = args.secure if args.secure is not None else bool(placement or args.router_listen or args.tls_dir)
    credentials = _user_credentials(args, graph, out, placement) if args.tls_dir else None
    opts = RunOptions(out=out, gui=args.gui, record_images=not args.no_images, run_id=new_run_id(),
                      router_listen=tuple(args.router_listen), placement=placement, secure=secure,
                      credentials=credentials)  # fmt: skip
    if cleared := prepare_out(out):
        print(f"capture: {out} held a previous run; cleared its {len(cleared)} outputs", file=sys.stderr)
    opts.live = _live_view(args, scenario, graph, opts)
    handle_stop_signals()
    try:
        result = run_episode(scenario, graph, opts)
    finally:
        if opts.live is not None:
            opts.live.close()
    report = finish_run(scenario, result, optimum=not args.no_optimum)
    _print_summary(report, result)
    return result.status


def _user_credentials(args, graph: Graph, out: Path, placement: dict):
    """``--tls-dir``: the user's CA and certificates for the run, checked before anything starts; the router's
    must name every address a service dials (loopback and the hosts of --router-listen and --place)."""
    from .security import san_hosts
    from .user_credentials import CredentialError, load_run_credentials

    if args.secure is False:
        raise BadInput("--tls-dir: certificates are for secured mode, but --no-secure was given")
    folder = Path(args.tls_dir)
    if folder.resolve() == (out / "tls").resolve():
        raise BadInput(f"--tls-dir {folder}: is the run's own tls/ folder, which a run clears; keep them elsewhere")
    dialled = [*args.router_listen, *(p.connect for p in placement.values())]
    hosts = [h for h in san_hosts(dialled) if h != "localhost"]  # loopback is dialled by address
    try:
        return load_run_credentials(folder, list(graph.services), hosts)
    except CredentialError as exc:
        raise BadInput(str(exc)) from None


def _live_view(args, scenario: Scenario, graph: Graph, opts):
    """The --foxglove server, started before anything else (a taken port is bad input, exit 2), with every
    channel the run will fill advertised at once."""
    if args.foxglove is None:
        return None
    from .channels import Channels
    from .launcher import records_images
    from .live_view import LiveView, LiveViewError

    try:
        live = LiveView(args.foxglove_host, args.foxglove)
    except LiveViewError as exc:
        raise BadInput(str(exc)) from None
    live.advertise(Channels(scenario.geometry, graph.publishers).expected(opts.run_id, records_images(scenario, opts)))
    print(f"capture: live view on ws://{args.foxglove_host}:{live.port} (Foxglove: Open connection)", file=sys.stderr)
    return live


def _port(text: str) -> int:
    port = int(text)
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a TCP port (0-65535; 0: any free port)")
    return port


def _print_summary(report: dict, result) -> None:
    if result.status != 0:
        print(f"capture: run failed: {result.reason}", file=sys.stderr)
    ct = report.get("capture_time_s")
    verdict = f"captured at {ct:.2f} s" if report.get("captured") else "not captured"
    ratio = report.get("time_ratio")
    ratio_s = f", time ratio {ratio:.3f}" if ratio else ""
    if report.get("optimality_ratio"):
        ratio_s += f", optimality ratio {report['optimality_ratio']:.3f} (optimum {report['optimum_s']:.2f} s)"
    print(f"{report['scenario']} [{report['planner']}]: {verdict}{ratio_s}; {report.get('end_reason', '')}")
    if report.get("why_not_captured"):
        print(f"why: {report['why_not_captured']}")
    if (result.out / "report.json").exists():
        print(f"report: {result.out / 'report.json'}")


def cmd_service(args) -> int:
    from services.runtime.node import RunContext

    # one service checks only the choice it owns, in the section named after it (it imports that registry anyway;
    # the world owns none): the launcher has checked them all before starting anything
    scenario = _scenario(args, tuple(k for k in REGISTRIES if k.split(".")[0] == args.name))
    graph = _graph(args, scenario)
    if args.name not in graph.services:
        raise BadInput(f"unknown service {args.name!r}; the graph has {', '.join(graph.services)}")
    ctx = RunContext(
        run_id=args.run_id,
        service=args.name,
        scenario=scenario,
        zenoh=_zenoh(args, args.name),
        graph=graph,
        artifacts=Path(args.artifacts) if args.artifacts else None,
        gui=args.gui,
        rejoin=args.rejoin,
    )
    logging.basicConfig(
        level=logging.INFO, format=f"%(asctime)s {args.name} %(levelname)s %(message)s", stream=sys.stderr
    )
    module = importlib.import_module(graph.services[args.name].module)
    return module.main(ctx)


def cmd_echo(args) -> int:
    from .echo import echo

    return echo(args.key, _zenoh(args), args.count)


def cmd_replay(args) -> int:
    from .replay import recorded_scenario, replay, replayable

    recording = Path(args.recording)
    if recording.is_dir():
        return _replay_folder(args, recording)
    try:
        scenario = recorded_scenario(recording, parse_assignments(args.set))
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    graph = _graph(args, scenario)
    try:
        live = replayable(graph, args.services)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    if args.in_process:
        return _replay_in_process(args, recording, scenario, graph, live)
    if args.trace:
        raise BadInput("--trace: only with --in-process")
    out = run_folder(args.out, f"replay-{scenario.name}")
    prepare_out(out)
    result = replay(recording, scenario, graph, live, out)
    for line in result.comparison.lines():
        print(line)
    if result.status != 0:
        print(f"capture: replay failed: {result.reason}", file=sys.stderr)
    print(f"recording: {out / 'recording.mcap'}")
    return result.status


def _replay_in_process(args, recording: Path, scenario: Scenario, graph: Graph, live: set[str]) -> int:
    from .replay_in_process import replay_in_process

    trace = tuple(t.strip() for t in (args.trace or "").split(",") if t.strip())
    published = {t for name in live for t in graph.services[name].publishes}
    for item in trace:
        topic, dot, attr = item.partition(".")
        if not dot or topic not in published or attr not in message_type(topic).__struct_fields__:
            raise BadInput(f"--trace {item}: not <topic>.<field> of a replayed service's output "
                           f"({', '.join(sorted(published))})")  # fmt: skip
    try:
        result = replay_in_process(recording, scenario, graph, live, trace, args.window)
    except ValueError as exc:
        raise BadInput(f"{recording.parent / 'scenario.json'}: {exc}") from None
    for line in result.lines():
        print(line)
    return 1 if result.stopped else 0


def _replay_folder(args, folder: Path) -> int:
    """``--in-process`` over every run recording under a folder (a bench's episodes): one line each, a summary."""
    from .replay import replayable
    from .replay_in_process import episode_recordings, replay_episodes, summary

    if not args.in_process:
        raise BadInput(f"{folder}: a folder of recordings is replayed --in-process only")
    if args.trace:
        raise BadInput("--trace: with one recording, not a folder")
    recordings = episode_recordings(folder)
    if not recordings:
        raise BadInput(f"{folder}: no recording.mcap with a scenario.json beside it under it")
    try:
        graph = load_graph(args.graph)
        overrides = parse_assignments(args.set)
    except (GraphError, ValueError) as exc:
        raise BadInput(str(exc)) from None
    try:
        live = replayable(graph, args.services)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    done = []
    for r in replay_episodes(recordings, graph, live, overrides, args.jobs):
        done.append(r)
        print(r.line(), flush=True)
    print(summary(done))
    return 0


def _window(text: str) -> tuple[float, float]:
    """``T0:T1`` sim seconds (either side may be empty)."""
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return (float(lo) if lo else -math.inf, float(hi) if hi else math.inf)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T0:T1 in sim seconds, got {text!r}") from None


def cmd_bench(args) -> int:
    from .bench import bench

    return _batch(bench, args)


def cmd_bench_speed(args) -> int:
    from .bench_speed import bench_speed

    try:
        return bench_speed(args)
    except ValueError as exc:
        raise BadInput(str(exc)) from None


def cmd_stress(args) -> int:
    from .stress import stress

    return _batch(stress, args)


def _batch(verb, args) -> int:
    """A bench or stress: bad flags exit 2; Ctrl-C or SIGTERM stop the running episodes (each in its own process
    group, out of the terminal's reach) and exit 130 or 143."""
    from .launcher import Terminated, handle_stop_signals

    handle_stop_signals()
    try:
        return verb(args)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    except KeyboardInterrupt as exc:
        where = "; on the cluster the running ones end on their workers" if getattr(args, "scheduler", None) else ""
        print(f"capture {args.verb}: interrupted; its local episodes were stopped{where}", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130


DEFAULT_PLANNER = PlannerSection().name  # the scenario's default, so the benches measure what a run runs


def _add_batch_flags(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument("--episodes", type=int, default=20, help="seeded scenarios (each run by every planner)")
    p.add_argument("--seed", type=int, default=1, help="first seed")
    p.add_argument("--time-limit", type=float, metavar="S", help="episode time limit (default: the generator's)")
    p.add_argument("--camera-mode", choices=literal_choices("camera.mode"), default="render")
    p.add_argument("--jobs", type=int, help="episodes in parallel here (default: one per two cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the episodes on a Dask cluster, e.g. tcp://HOST:8786 (the cluster extra)")  # fmt: skip
    p.add_argument("--out", default=default_out)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-optimum", action="store_true", help="skip each episode's computed optimum (~1 s each)")


def _add_generator_flags(p: argparse.ArgumentParser) -> None:
    """The scenario generator and its range overrides (deploy/generator.py ranges_of), for bench and stress."""
    p.add_argument(
        "--generator", choices=list(GENERATORS), default="hard",
        help="scenario generator (default: hard); the flags below override its ranges",
    )  # fmt: skip
    p.add_argument("--distance", type=float, nargs=2, metavar=("MIN", "MAX"), help="object start distance, m")
    p.add_argument("--speed", type=float, nargs=2, metavar=("MIN", "MAX"),
                   help="feasible objects' leg speeds, m/s (MAX below the robot's v_max)")  # fmt: skip
    p.add_argument("--turn-rate", type=float, metavar="DEG_S", help="max |turn rate| of a leg")
    p.add_argument(
        "--infeasible-fraction", type=float, default=0.0,
        help="share of episodes with an object faster than the robot running away (default 0)",
    )  # fmt: skip


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="capture", description=__doc__)
    sub = parser.add_subparsers(dest="verb", required=True)

    run = sub.add_parser("run", help="run the whole system for one episode")
    run.add_argument("scenario", nargs="?", help="scenario TOML (default: the paper's Fig. 5 case)")
    run.add_argument("--out", help="output folder (default runs/<scenario>-<time>)")
    run.add_argument("--gui", action="store_true", help="open the PyBullet window")
    run.add_argument("--no-images", action="store_true", help="record camera frames without their images")
    run.add_argument("--no-optimum", action="store_true", help="skip the computed optimum (~1 s) in the report")
    run.add_argument(
        "--secure",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="mutual TLS on every link and per-topic access control from the graph (default: on when services "
        "run on other hosts, --place or --router-listen; off on one host)",
    )
    run.add_argument(
        "--router-listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="extra endpoint for the run's router (multi-host), e.g. tcp/0.0.0.0:7447",
    )
    run.add_argument(
        "--place",
        action="append",
        default=[],
        metavar="SERVICE=NETNS@ENDPOINT",
        help="start SERVICE inside network namespace NETNS, connecting to the router at ENDPOINT",
    )
    run.add_argument(
        "--tls-dir",
        metavar="DIR",
        help="secured mode with your certificates: DIR/ca.pem and <name>.pem/.key for capture-router and every "
        "service (common name = the service; checked before the run)",
    )
    run.add_argument(
        "--foxglove",
        nargs="?",
        type=_port,
        const=FOXGLOVE_PORT,
        metavar="PORT",
        help=f"serve the run live over the Foxglove WebSocket protocol (port {FOXGLOVE_PORT}; 0: any free one)",
    )
    run.add_argument(
        "--foxglove-host",
        default="127.0.0.1",
        metavar="ADDR",
        help="address the --foxglove server binds (default 127.0.0.1; 0.0.0.0: every interface)",
    )
    _add_scenario_flags(run)
    run.set_defaults(func=cmd_run)

    svc = sub.add_parser("service", help="run one service alone (multi-host runs)")
    svc.add_argument("name")
    svc.add_argument("--run-id", required=True)
    svc.add_argument("--scenario", help="scenario file (.toml or a run folder's scenario.json)")
    svc.add_argument("--artifacts", help="folder for the service's files (world: overview images)")
    svc.add_argument("--gui", action="store_true")
    svc.add_argument(
        "--rejoin", action="store_true",
        help="a restart into a running lockstep episode: answer the world's current tick, then join the next",
    )  # fmt: skip
    _add_scenario_flags(svc)
    _add_zenoh_flags(svc, default_mode="peer")
    svc.add_argument("--tls-dir", metavar="DIR", help="mutual TLS from DIR/ca.pem, DIR/NAME.pem and DIR/NAME.key")
    svc.set_defaults(func=cmd_service)

    echo = sub.add_parser("echo", help="decode and print live messages")
    echo.add_argument("key", help="a key expression, e.g. capture/<run_id>/estimator/estimate or capture/**")
    echo.add_argument("--count", type=int, default=0, help="stop after N messages (0: until Ctrl-C)")
    _add_zenoh_flags(echo, default_mode="peer")
    echo.set_defaults(func=cmd_echo)

    rep = sub.add_parser("replay", help="replay a recorded run, the named services live")
    rep.add_argument(
        "recording",
        help="a run folder's recording.mcap (its scenario.json beside it); with "
        "--in-process also a folder: every recording under it (a bench's episodes)",
    )
    rep.add_argument("--services", required=True, help="comma-separated services to run live, e.g. estimator")
    rep.add_argument("--out", help="output folder (default runs/replay-<scenario>-<time>)")
    rep.add_argument("--graph", default=str(GRAPH_FILE), help="dataflow graph file")
    rep.add_argument(
        "--in-process",
        action="store_true",
        help="step the named services here on the recorded inputs: no bus, no processes, seconds",
    )
    rep.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scenario key for the replayed services, e.g. planner.name='\"intercept\"'",
    )
    rep.add_argument(
        "--trace",
        metavar="TOPIC.FIELD,...",
        help="with --in-process: print these output fields per tick, recorded | replayed",
    )
    rep.add_argument("--jobs", type=int, default=1, help="with a folder: episodes replayed at once (processes)")
    rep.add_argument(
        "--window",
        type=_window,
        default=(-math.inf, math.inf),
        metavar="T0:T1",
        help="the sim seconds --trace prints (default all)",
    )
    rep.set_defaults(func=cmd_replay)

    bench = sub.add_parser(
        "bench", help="many seeded episodes, several planners, summary with CIs", description=BENCH_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    _add_batch_flags(bench, "runs/bench")
    bench.add_argument("--planners", default=f"{DEFAULT_PLANNER},intercept,paper",
                       help=f"comma-separated planner names (default: {DEFAULT_PLANNER},intercept,paper)")  # fmt: skip
    bench.add_argument("--folder", help="run these scenario files instead of generated ones")
    bench.add_argument("--reuse", metavar="PREV",
                       help="copy from this earlier bench the episodes a change cannot alter")  # fmt: skip
    bench.add_argument("--changed", default="estimator,planner,capture", metavar="SERVICES",
                       help="with --reuse: the services whose code changed (default estimator,planner,capture); "
                       "an episode they replay exactly is copied")  # fmt: skip
    _add_generator_flags(bench)
    bench.set_defaults(func=cmd_bench)

    speed = sub.add_parser("bench-speed", help="lockstep realtime factor of the whole system vs the world alone")
    add_bench_speed_flags(speed)
    speed.set_defaults(func=cmd_bench_speed)

    stress = sub.add_parser(
        "stress", help="capture rate and time ratio vs injected latency, jitter, drops",
        description="The same seeded scenarios in every setting, generated as for capture bench (--generator).",
    )  # fmt: skip
    _add_batch_flags(stress, "runs/stress")
    _add_generator_flags(stress)
    _add_registry_flag(stress, "--planner", "planner.name", default=DEFAULT_PLANNER)
    stress.add_argument(
        "--links",
        type=lambda t: t.split(","),
        help="comma-separated: detection, estimate, wheel_cmd, arm_cmd, and with --multihost the wires h2, h3 "
        "(default detection, unless only --settings)",
    )
    stress.add_argument(
        "--delays", type=_floats, help="delay_ms values (default 0,100,200,300,500, unless only --settings)"
    )
    stress.add_argument("--jitters", type=_floats, default=[], help="jitter_ms values")
    stress.add_argument("--drops", type=_floats, default=[], help="drop probabilities")
    stress.add_argument("--grid", action="store_true", help="every combination of the values, on all the links at once")
    stress.add_argument(
        "--settings", metavar="TOML", help='named combinations: [[setting]] name, [setting.faults."r/t"]'
    )
    stress.add_argument(
        "--handling",
        type=lambda t: t.split(","),
        default=["all", "none"],
        help="latency handling per setting: all (the whole chain), estimator, commands, none; comma-separated",
    )
    stress.add_argument("--clock-mode", choices=literal_choices("clock.mode"), default="lockstep")
    stress.add_argument(
        "--multihost", action="store_true",
        help="every episode across three network-namespace hosts (deploy/multihost.py; root); enables wire settings",
    )  # fmt: skip
    stress.set_defaults(func=cmd_stress)
    return parser


if __name__ == "__main__":
    sys.exit(main())
