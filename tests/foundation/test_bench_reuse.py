"""`capture bench --reuse PREV --changed SERVICES` (deploy/reuse.py): an episode is copied from the earlier bench
only when it ran the same effective scenario to a report and its recording replays without a departure."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from deploy.batch import Episode
from deploy.bench import _reusable
from deploy.reuse import copy_episode, reusable, same_run
from services.common.config import dump_scenario, load_scenario, with_overrides
from services.runtime.graph import load_graph

from .replay_spy import GRAPH, write_run

REPORT = {"captured": True, "capture_time_s": 0.45, "optimum": {"start": "run"}}


def _scenario(tmp_path, name: str, **overrides):
    """A bench's scenario file (JSON here: load_scenario reads either form), with overrides."""
    path = tmp_path / "scenarios" / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    return dump_scenario(with_overrides(load_scenario(), **overrides) if overrides else load_scenario(), path)


def _episode(tmp_path, name: str, planner: str = "moving", flags: tuple = ()) -> Episode:
    return Episode(tmp_path / "scenarios" / f"{name}.json", tmp_path / "new" / "episodes" / planner / name,
                   ("--planner", planner, *flags), {"planner": planner})  # fmt: skip


@pytest.fixture
def prev(tmp_path):
    """An earlier bench: episodes a (replays exactly), b (its capture status departs at tick 3), c (no report)."""
    (tmp_path / "graph.toml").write_text(GRAPH)
    for name in "abc":
        _scenario(tmp_path, name)
    planned = with_overrides(load_scenario(), **{"planner.name": "moving"})
    write_run(tmp_path / "prev" / "episodes" / "moving" / "a", None, planned, REPORT)
    write_run(tmp_path / "prev" / "episodes" / "moving" / "b", 3, planned, REPORT)
    write_run(tmp_path / "prev" / "episodes" / "moving" / "c", None, planned, None)
    return tmp_path


def test_only_the_same_run_with_a_report_counts(prev):
    before = prev / "prev" / "episodes" / "moving"
    assert same_run(_episode(prev, "a"), before / "a")
    assert not same_run(_episode(prev, "c"), before / "c")  # no report: it did not finish
    _scenario(prev, "a", seed=99)
    assert not same_run(_episode(prev, "a"), before / "a")  # another scenario
    _scenario(prev, "a")
    assert not same_run(_episode(prev, "a", planner="intercept"), before / "a")  # another planner
    (before / "a" / "report.json").write_text(json.dumps(REPORT | {"optimum": None}))
    assert not same_run(_episode(prev, "a"), before / "a")  # the bench wants an optimum the run did not compute
    assert same_run(_episode(prev, "a", flags=("--no-optimum",)), before / "a")


@pytest.mark.parametrize("jobs", [1, 2])
def test_an_episode_is_reused_only_where_its_replay_gives_every_output(prev, jobs):
    graph = load_graph(prev / "graph.toml")
    episodes = [_episode(prev, n) for n in "abc"]
    found = reusable(episodes, prev / "prev", graph, {"planner", "capture"}, jobs)
    assert found == {0: prev / "prev" / "episodes" / "moving" / "a"}
    # b's altered output is the capture service's: with the planner alone named, b is reused too
    assert reusable(episodes, prev / "prev", graph, {"planner"}, jobs) == found | {1: found[0].with_name("b")}


def test_a_copied_episode_is_the_earlier_folder_with_the_batch_fields(prev):
    ep = _episode(prev, "a")
    result = copy_episode(ep, prev / "prev" / "episodes" / "moving" / "a")
    out = prev / "new" / "episodes" / "moving" / "a"
    assert sorted(p.name for p in out.iterdir()) == ["recording.mcap", "report.json", "scenario.json"]
    assert sorted(p.name for p in out.parent.iterdir()) == ["a"]  # no attempt left beside it
    assert result["capture_time_s"] == 0.45 and result["exit_status"] == 0 and result["label"] == {"planner": "moving"}
    assert result["episode_dir"] == str(out) and result["reused_from"].endswith("prev/episodes/moving/a")


def test_the_flags_are_checked_by_name(tmp_path):
    args = SimpleNamespace(reuse=str(tmp_path), changed="planner", jobs=1)
    with pytest.raises(ValueError, match="not a bench output folder"):
        _reusable(args, [])
    (tmp_path / "episodes").mkdir()
    cases = (("world", "--changed: world: not a service the replay can run live"), ("", "--changed: \\(none\\)"),
             ("planer", "--changed: planer: not a service"))  # fmt: skip
    for changed, says in cases:
        with pytest.raises(ValueError, match=says):
            _reusable(SimpleNamespace(reuse=str(tmp_path), changed=changed, jobs=1), [])
    assert _reusable(SimpleNamespace(reuse=None, changed="planner", jobs=1), []) == {}
