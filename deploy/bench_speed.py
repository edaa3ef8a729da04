"""Bench the whole system against its world: lockstep realtime factors side by side, in one run.

    capture bench-speed [--ticks N] [--frames N] [--repeat N] [--out DIR] [--scenario FILE]
    python -m deploy.bench_speed ...

Prints, on this machine and in this one run:

- the world alone (deploy/bench_world's measurement): physics steps per second / physics rate for the model
  camera, the lockstep tick (step + observe with a rendered 160x120 frame) for the rendered camera;
- the whole system: the paper scenario (or ``--scenario``'s, which must be lockstep) with its planner and
  settings, an ordinary ``capture run`` per camera, its realtime factor = sim time / episode wall time;
- their ratio (the issue-16 target is >= 40 %), and per service where the tick goes: compute (its step with
  publishing) and wait (for its inputs) per tick, p50 / p99 in ms, from the report's ``timing_ms``, and its
  process's CPU per tick; the sum with the launcher's (the report's ``cpu``) and what it allows on this
  machine's cores: tick x cores / CPU per tick is the fastest any overlap of the same work can run.

``--repeat`` rounds of both, interleaved, the fastest of each kept (the machine's other load only ever slows a
measurement, so the fastest is the least disturbed).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from services.common.config import PAPER_SCENARIO, load_scenario

from .batch import Episode, run_episode_process

CAMERAS = ("model", "render")


def world_alone(ticks: int, frames: int) -> dict[str, float]:
    """The world's own realtime factor per camera mode (bench_world: model = physics only, render = 160x120)."""
    from .bench_world import bench_camera, bench_physics  # pybullet: not at the command line's start-up

    physics_hz = load_scenario().clock.physics_hz
    _, stepped = bench_physics(ticks)
    _, rendered = bench_camera(160, 120, frames)
    return {"model": stepped / physics_hz, "render": rendered}


def whole_system(camera: str, out: Path, scenario: Path = PAPER_SCENARIO) -> dict:
    """One lockstep run of ``scenario`` with this camera (an ordinary ``capture run``): its report."""
    ep = Episode(Path(scenario), out / camera, ("--camera-mode", camera, "--no-optimum"))
    report = run_episode_process(ep, Path(scenario).read_text())
    if report.get("exit_status") != 0:
        raise RuntimeError(f"the {camera} run failed: {report.get('stderr_tail', '')}")
    return report


def measure(
    ticks: int, frames: int, repeat: int, out: Path, scenario: Path = PAPER_SCENARIO
) -> tuple[dict[str, float], dict[str, dict]]:
    """World alone and whole system, interleaved ``repeat`` times; the best of each is kept.

    Other load on the machine only ever slows a measurement, so the fastest is the least disturbed, and
    interleaving exposes both sides to the same spells of load.
    """
    alone: dict[str, float] = {}
    runs: dict[str, dict] = {}
    for i in range(repeat):
        for camera, factor in world_alone(ticks, frames).items():
            alone[camera] = max(alone.get(camera, 0.0), factor)
        for camera in CAMERAS:
            report = whole_system(camera, out / f"run{i}", scenario)
            if (report.get("realtime_factor") or 0.0) > (runs.get(camera, {}).get("realtime_factor") or 0.0):
                runs[camera] = report
    return alone, runs


def _row(name: str, t: dict, cpu_ms: float | None) -> str:
    cells = [f"{t.get(f'{k}_{q}', float('nan')):7.2f}" for k in ("compute", "wait") for q in ("p50", "p99")]
    return f"  {name:<11} {'  '.join(cells)}  {'-' if cpu_ms is None else f'{cpu_ms:7.2f}':>7}"


def _cpu_bound(cpu: dict | None, alone: float) -> str:
    """The line saying what the tick's CPU allows on this machine's cores (deploy/report.py cpu_per_tick)."""
    if not cpu or not cpu.get("realtime_factor_bound"):
        return "  cpu: not reported"
    bound, launcher = cpu["realtime_factor_bound"], cpu["per_tick_ms"].get("launcher", 0.0)
    return (f"  cpu per tick {cpu['total_per_tick_ms']:.1f} ms (launcher {launcher:.1f}) "
            f"on {cpu['cores']} cores: at most {bound:.1f}x real time however it overlaps, "
            f"{bound / alone:.0%} of the world alone")  # fmt: skip


def print_results(alone: dict[str, float], runs: dict[str, dict], scenario: str = "paper scenario") -> None:
    print(f"lockstep, {scenario}, its planner; world alone as deploy/bench_world measures it")
    print(f"{'camera':<8} {'world alone':>12} {'whole system':>13} {'ratio':>7} {'capture_time_s':>15}")
    for camera in CAMERAS:
        r = runs[camera]
        rtf = r.get("realtime_factor") or 0.0
        caught = r.get("capture_time_s")
        print(f"{camera:<8} {alone[camera]:11.1f}x {rtf:12.1f}x {rtf / alone[camera]:6.0%} "
              f"{'-' if caught is None else f'{caught:.2f}':>15}")  # fmt: skip
    for camera in CAMERAS:
        print(f"per tick, {camera} camera (ms)  compute p50  p99     wait p50  p99   cpu/tick")
        cpu = runs[camera].get("cpu") or {}
        for name, t in (runs[camera].get("timing_ms") or {}).items():
            print(_row(name, t, (cpu.get("per_tick_ms") or {}).get(name)))
        print(_cpu_bound(cpu, alone[camera]))
        hops = runs[camera].get("latency_wall_ms") or {}
        chain = ", ".join(f"{h} {v['p50']:.1f}/{v['p99']:.1f}" for h, v in hops.items() if v.get("p50") is not None)
        print(f"  hops p50/p99 (ms): {chain}")


def add_flags(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--ticks", type=int, default=400, help="control ticks for the world's physics figure")
    ap.add_argument("--frames", type=int, default=200, help="rendered frames for the world's camera figure")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of world alone + whole system (best kept)")
    ap.add_argument("--out", type=Path, help="keep the run folders here (default: a temporary folder)")
    ap.add_argument("--scenario", type=Path, default=PAPER_SCENARIO,
                    help="the lockstep scenario the whole system runs (default: the paper's Fig. 5 case)")  # fmt: skip


def bench_speed(args: argparse.Namespace) -> int:
    if min(args.ticks, args.frames, args.repeat) < 1:
        raise ValueError("--ticks, --frames and --repeat must be at least 1")
    scenario = load_scenario(args.scenario)  # a bad file is named before anything runs (ScenarioError)
    if scenario.clock.mode != "lockstep":
        raise ValueError(f"{args.scenario}: clock.mode is {scenario.clock.mode!r}; bench-speed measures lockstep")
    with tempfile.TemporaryDirectory(prefix="capture-bench-speed-") as tmp:
        alone, runs = measure(args.ticks, args.frames, args.repeat, args.out or Path(tmp), args.scenario)
    label = "paper scenario" if Path(args.scenario) == Path(PAPER_SCENARIO) else f"scenario {scenario.name}"
    print_results(alone, runs, label)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_flags(ap)
    args = ap.parse_args(argv)
    try:
        return bench_speed(args)
    except ValueError as exc:
        ap.error(str(exc))


if __name__ == "__main__":
    raise SystemExit(main())
