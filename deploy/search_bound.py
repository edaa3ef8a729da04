"""How much of an episode's optimality ratio the search alone costs: the optimum from the moment it was found.

    .venv/bin/python -m deploy.search_bound runs/bench [--jobs 2] [--json out.json] [--closed-loop]

The episode's optimum (deploy/optimum.py) knows the object from t = 0. A system that must first find it cannot
start before ``t_found`` (the report's ``perception.first_found_s``). The *search bound* of an episode is

    (t_found + T_found) / optimum_s

with ``T_found`` the optimum of the problem that starts at ``t_found``: the robot where it truly was then and moving
as it was (most often spinning in its search: a robot that must first stop a spin pays for it), the object at its
scheduled state then, on the rest of its legs; the run's own path from then on is one of the optimum's starts and
candidates, so where the simulator replays it to a capture the bound is no later than the run. A planner that played
perfectly from the first detection would score this. The rest of the ratio,
``capture_time_s / (t_found + T_found)``, is what the planning after the search lost, including what no causal
planner can know (the object's later legs, which the optimum does).

With ``--closed-loop`` the same problem from ``t_found`` is also driven by the bench's planner in the small
closed-loop simulator (deploy/evaluation/closed_loop.py: commands applied exactly, no camera, no estimator),
once with each of its forecasts, which splits that rest further:

- ``legs``: the true future legs, known for certain: ``(t_found + T_legs) / optimum_s`` is what the planner
  itself loses after a perfect search;
- ``model``: the true state at every tick, extrapolated at constant speed and turn rate (an exact estimator of
  the paper's model): ``(t_found + T_model) / optimum_s`` adds what not knowing the later legs costs. No causal
  system reads more than this forecast does; what the whole system loses beyond it is the estimator's error,
  the camera's and the physics'.

Reads each episode folder's report.json, scenario.json and recording.mcap (truth only); prints the bound's and
the actual ratio's median and p90 and the episodes with the largest actual ratio.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from deploy.evaluation.closed_loop import FORECASTS, run_episode
from deploy.evaluation.closed_loop import Scenario as LoopScenario
from deploy.evaluation.metrics import run_path
from deploy.recorder import Recording
from services.common.config import ObjectLeg, Scenario, load_scenario
from services.planner.registry import make_planner

CLOSED_LOOP = tuple(FORECASTS)  # the forecasts --closed-loop drives the planner with (legs, model)


def legs_from(legs: tuple[ObjectLeg, ...], t: float) -> tuple[ObjectLeg, ...]:
    """The legs still to run at time ``t``: the current one cut to what is left of it; past the last leg, the
    last leg goes on (as the scenario's object does)."""
    rest, start = [], 0.0
    for leg in legs:
        end = start + leg.duration
        if end > t:
            rest.append(ObjectLeg(end - max(start, t), leg.speed, leg.turn_rate))
        start = end
    return tuple(rest) or (legs[-1],)


def found_start(scenario: Scenario, robot_pose: tuple[float, float, float], t_found: float,
                robot_twist: tuple[float, float] = (0.0, 0.0)) -> LoopScenario:  # fmt: skip
    """The problem from ``t_found`` on (module doc), on a clock that starts there, the robot at ``robot_pose``
    moving at ``robot_twist`` (v, omega)."""
    whole = LoopScenario(scenario.robot_pose, scenario.object_pose, tuple(scenario.object_legs))
    xy, heading, _, _ = whole.object_state([t_found])
    object_pose = (float(xy[0, 0]), float(xy[0, 1]), float(heading[0]))
    return LoopScenario(robot_pose, object_pose, legs_from(tuple(scenario.object_legs), t_found),
                        time_limit=max(scenario.time_limit_s - t_found, 10.0), robot_twist=robot_twist)  # fmt: skip


def episode_bound(folder: Path, closed_loop: bool = False) -> dict | None:
    """One episode's search bound and its parts (with ``closed_loop``, the planner's own time from the detection
    under each forecast, None where it did not catch); None for an episode not caught, without a detection or an
    optimum, or whose problem from the detection on has no optimum."""
    from deploy.optimum import optimum  # CasADi: only in the workers

    report = json.loads((folder / "report.json").read_text())
    t_found, opt = (report.get("perception") or {}).get("first_found_s"), report.get("optimum_s")
    if t_found is None or not opt or not report.get("captured"):
        return None
    scenario = load_scenario(folder / "scenario.json")
    truth = Recording(folder / "recording.mcap", skip=("camera",))["truth"]
    at = min(truth, key=lambda m: abs(m.stamp - t_found))
    problem = found_start(scenario, (at.robot_x, at.robot_y, at.robot_heading), t_found, (at.robot_v, at.robot_omega))
    run = run_path(sorted((t for t in truth if t.tick >= at.tick), key=lambda t: t.tick))  # a start and a candidate
    t_rest = optimum(problem, scenario.limits, scenario.geometry, run=run, dt=scenario.clock.tick_s).time_s
    if t_rest is None:
        return None
    row = {"episode": folder.name, "t_found": t_found, "t_from_found": t_rest, "optimum_s": opt,
           "capture_time_s": report["capture_time_s"], "optimality_ratio": report["optimality_ratio"],
           "search_bound": (t_found + t_rest) / opt}  # fmt: skip
    if closed_loop:
        for forecast in CLOSED_LOOP:
            t, gap = _closed_loop(scenario, problem, forecast)
            row[f"{forecast}_ratio"] = None if t is None else (t_found + t) / opt
            row[f"{forecast}_min_base_gap_m"] = gap
    return row


def _closed_loop(scenario: Scenario, problem: LoopScenario, forecast: str) -> tuple[float | None, float]:
    """The scenario's planner, fresh, in the closed-loop simulator on ``problem``: its capture time (None if it
    did not catch) and the base's closest approach to the object."""
    planner = make_planner(scenario.planner.name, scenario.limits, scenario.geometry)
    ep = run_episode(planner, problem, scenario.geometry, scenario.limits, dt=scenario.clock.tick_s,
                     forecast=forecast)  # fmt: skip
    return (ep.capture_time if ep.captured else None), ep.min_gap


LOOP_LABELS = {"legs": "+ planner", "model": "+ legs unknown"}  # the --closed-loop rows (module doc)


def summary(rows: list[dict]) -> str:
    bound = np.array([r["search_bound"] for r in rows])
    actual = np.array([r["optimality_ratio"] for r in rows])
    parts, gaps = [("search bound", bound)], []
    for forecast in CLOSED_LOOP:
        if f"{forecast}_ratio" in rows[0]:
            ratios = [r[f"{forecast}_ratio"] for r in rows]
            missed = sum(x is None for x in ratios)
            label = LOOP_LABELS[forecast] + (f" ({missed} missed)" if missed else "")
            parts.append((label, np.array([x for x in ratios if x is not None])))
            gaps.append(f"{forecast} {min(r[f'{forecast}_min_base_gap_m'] for r in rows):.3f} m")
    parts += [("actual ratio", actual), ("actual / bound", actual / bound)]
    lines = [f"{len(rows)} captured episodes with an optimum", " " * 22 + "p50     p90     max"]
    for name, x in parts:
        lines.append(f"{name:22s}" + (f"{np.median(x):5.3f} {np.percentile(x, 90):7.3f} {x.max():7.2f}" if len(x)
                                     else "  -"))  # fmt: skip
    if gaps:
        lines.append("closed loop, closest base gap: " + ", ".join(gaps))
    lines.append("largest actual ratios: episode  ratio  bound  t_found  T_from_found  optimum  capture")
    for r in sorted(rows, key=lambda r: -r["optimality_ratio"])[:15]:
        lines.append(f"  {r['episode']:12s} {r['optimality_ratio']:5.2f} {r['search_bound']:6.2f} {r['t_found']:7.2f}"
                     f" {r['t_from_found']:10.2f} {r['optimum_s']:9.2f} {r['capture_time_s']:8.2f}")  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deploy.search_bound", description=__doc__.split("\n\n")[0])
    ap.add_argument("bench", type=Path, help="a capture bench output folder (its episodes/<planner>/<name>)")
    ap.add_argument("--planner", default="moving", help="which planner's episodes (default moving)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path, help="also write every episode's figures here")
    ap.add_argument(
        "--closed-loop",
        action="store_true",
        help="also drive the planner from the detection with a perfect and an exact-state forecast",
    )
    args = ap.parse_args(argv)
    folders = sorted(p for p in (args.bench / "episodes" / args.planner).glob("*") if (p / "report.json").is_file())
    if not folders:
        ap.error(f"{args.bench}: no episodes under episodes/{args.planner}/")
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = [r for r in pool.map(episode_bound, folders, [args.closed_loop] * len(folders)) if r is not None]
    if not rows:
        ap.error(f"{args.bench}: no captured episode with a detection and an optimum")
    print(summary(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
