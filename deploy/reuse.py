"""`capture bench --reuse PREV --changed SERVICES`: episodes a change cannot alter are taken from a previous bench.

Lockstep is deterministic: an episode whose services, given the recorded inputs, give every recorded output
(the in-process replay, deploy/replay_in_process.py) would run exactly as it ran before. So for each episode of
the new bench whose effective scenario (its file with the planner the bench gives it) is the one a previous
bench ran, with a report, and whose recording the ``changed`` services replay without a departure, the previous
episode folder is copied instead of run; the rest run as usual. The summary is then the same as a full bench's
would be, but for the wall-clock figures of the copied episodes, which are the old run's (``reused_from`` in
each copied result names its source). What the replay cannot see is the user's to name: a change to the world,
to perception (recordings without images) or to a service left out of ``changed`` needs a full bench.
"""

from __future__ import annotations

import shutil
import time
import uuid
from pathlib import Path

from services.common.config import ScenarioError, load_scenario, with_overrides
from services.runtime.graph import Graph

from .batch import Episode, batch_fields, read_report, replace_folder
from .replay_in_process import replay_episodes


def previous_episode(ep: Episode, prev: Path) -> Path:
    """Where a previous bench kept the same episode: episodes/<planner>/<scenario>/."""
    return prev / "episodes" / Path(ep.out).parent.name / Path(ep.out).name


def same_run(ep: Episode, before: Path) -> bool:
    """Whether ``before`` (a run folder) ran the episode's effective scenario, to a report, with an optimum if
    the bench computes one."""
    report = read_report(before / "report.json")
    if not report or not (before / "recording.mcap").is_file():
        return False
    if "--no-optimum" not in ep.flags and report.get("optimum") is None:
        return False
    try:
        now = load_scenario(ep.scenario)
        if "--planner" in ep.flags:
            now = with_overrides(now, **{"planner.name": ep.flags[ep.flags.index("--planner") + 1]})
        return now.source == load_scenario(before / "scenario.json").source
    except ScenarioError:
        return False


def reusable(episodes: list[Episode], prev: Path, graph: Graph, changed: set[str], jobs: int) -> dict[int, Path]:
    """Index -> previous run folder of each episode that may be copied (module doc); ``jobs`` replays at once."""
    befores = [previous_episode(ep, prev) for ep in episodes]
    same = [i for i, (ep, before) in enumerate(zip(episodes, befores, strict=True)) if same_run(ep, before)]
    replays = replay_episodes([befores[i] / "recording.mcap" for i in same], graph, changed, {}, jobs)
    return {i: befores[i] for i, r in zip(same, replays, strict=True) if r.error is None and r.first is None}


def copy_episode(ep: Episode, before: Path) -> dict:
    """The previous run folder copied to the episode's (replaced whole, as a run replaces it), and its result."""
    t0 = time.monotonic()
    out = Path(ep.out).resolve()
    part = out.with_name(f".{out.name}.part-{uuid.uuid4().hex[:8]}")
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copytree(before, part)
    replace_folder(part, out)
    report = read_report(out / "report.json")
    fields = batch_fields(Episode(ep.scenario, out, ep.flags, ep.label), 0, "", time.monotonic() - t0)
    return report | fields | {"reused_from": str(before)}
