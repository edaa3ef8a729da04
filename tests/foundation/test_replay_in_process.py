"""`capture replay --in-process`: the lockstep join as the node makes it (each input's tick, lagged edges a tick
late, replayed services feeding each other within the tick), what is compared, and the flags' checks."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from deploy import cli
from deploy.recorder import RECORDING
from deploy.replay import same_content
from deploy.replay_in_process import first_difference, replay_in_process, tick_order
from messages import Plan, encode
from services.common.config import load_scenario, with_overrides
from services.runtime.graph import load_graph

from . import replay_spy
from .replay_spy import GRAPH, TICKS, head, recorded_outputs, state, write_recording, write_run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def recorded(tmp_path):
    """A run folder: the spy graph, the paper scenario, a recording of TICKS ticks (capture's tick 3 altered)."""
    (tmp_path / "graph.toml").write_text(GRAPH)
    write_run(tmp_path, tampered=3)
    return tmp_path


def test_each_step_joins_its_inputs_as_the_lockstep_node_does(recorded):
    graph = load_graph(recorded / "graph.toml")
    result = replay_in_process(recorded / RECORDING, load_scenario(recorded / "scenario.json"), graph,
                               {"planner", "capture"})  # fmt: skip
    planner, capture = dict(replay_spy.SEEN["planner"]), dict(replay_spy.SEEN["capture"])
    assert sorted(planner) == sorted(capture) == list(range(TICKS))
    assert planner[0] == {"robot_state": 0}  # a lagged input has nothing to give at the first tick
    assert all(planner[k] == {"robot_state": k, "capture_status": k - 1} for k in range(1, TICKS))
    assert all(capture[k] == {"plan": k} for k in range(TICKS))  # the replayed planner's plan of the same tick
    assert result.errors == {"planner": 1}  # tick 6 raised; the node's substitute (tick 5 held) went on
    assert result.comparison.identical == {"planner/wheel_cmd": TICKS, "planner/plan": TICKS,
                                           "capture/arm_cmd": TICKS, "capture/capture_status": TICKS - 1}  # fmt: skip
    assert result.departures["capture/capture_status"].line("capture/capture_status") == (
        "capture/capture_status: first departs at tick 3, attempts: recorded 99, replayed 3"
    )
    assert result.stopped is None and len(result.step_ms["planner"]) == TICKS


def test_the_tick_order_follows_the_unlagged_edges():
    graph = load_graph()
    assert tick_order(graph, {"capture", "planner", "estimator"}) == ["estimator", "planner", "capture"]
    assert tick_order(graph, {"capture", "perception"}) == ["perception", "capture"]


def test_a_cut_recording_stops_the_replay_and_says_where(recorded, tmp_path):
    graph = load_graph(recorded / "graph.toml")
    cut = tmp_path / "cut.mcap"  # tick 2's state lost on the way
    write_recording(cut, [[*([] if k == 2 else [state(k)]), *recorded_outputs(k, None)] for k in range(4)])
    result = replay_in_process(cut, load_scenario(), graph, {"planner"})
    assert result.stopped == "tick 2: an input of planner is not in the recording"
    assert result.comparison.identical["planner/wheel_cmd"] == 2


def test_faults_on_a_replayed_input_are_refused():
    scenario = with_overrides(load_scenario(), **{"faults": {"planner/robot_state": {"delay_ms": 50.0}}})
    graph = load_graph()
    with pytest.raises(ValueError, match=r"faults\.planner/robot_state: an in-process replay applies no fault gates"):
        replay_in_process(None, scenario, graph, {"planner"})


def test_content_leaves_out_the_sequence_and_the_wall_clock():
    a = Plan(**head("planner", 1), mode="search", planner="x", v=0.0, omega=0.0, speed=0.0, curvature=0.0,
             compute_ms=1.0, seq=4)  # fmt: skip
    b = Plan(**head("planner", 1), mode="search", planner="x", v=0.0, omega=0.0, speed=0.0, curvature=0.0,
             compute_ms=9.0, seq=7)  # fmt: skip
    c = Plan(**head("planner", 1), mode="search", planner="x", v=0.1, omega=0.0, speed=0.0, curvature=0.0)
    assert a.content() == b.content() != c.content()
    assert same_content("planner/plan", encode(a), encode(b))
    assert not same_content("planner/plan", encode(a), encode(c))
    assert not same_content("planner/plan", encode(a), b"\x00")


def test_first_difference_names_the_leaf():
    assert first_difference({"a": 1, "b": [1, 2, 3]}, {"a": 1, "b": [1, 5, 3]}) == ("b[1]", 2, 5)
    assert first_difference({"a": [1]}, {"a": [1, 2]}) == ("a", [1], [1, 2])
    assert first_difference({"a": 1}, {"a": 1, "z": None, "y": 2}) == ("y", None, 2)


def test_the_command_line_checks_its_flags(recorded, capsys):
    rec = str(recorded / RECORDING)
    graph = ["--graph", str(recorded / "graph.toml")]
    assert cli.main(["replay", rec, "--services", "planner", "--in-process", "--trace", "plan.nope", *graph]) == 2
    assert "--trace plan.nope: not <topic>.<field> of a replayed service's output" in capsys.readouterr().err
    assert cli.main(["replay", rec, "--services", "planner", "--trace", "plan.mode", *graph]) == 2
    assert "--trace: only with --in-process" in capsys.readouterr().err
    assert cli.main(["replay", rec, "--services", "planner", "--in-process", "--set", "planner.name", *graph]) == 2
    assert "--set 'planner.name': expected KEY=VALUE" in capsys.readouterr().err
    assert cli.main(["replay", rec, "--services", "planner", "--in-process", "--set", "planner.nope=1", *graph]) == 2
    assert "planner.nope" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["replay", rec, "--services", "planner", "--in-process", "--window", "3", *graph])
    assert "expected T0:T1" in capsys.readouterr().err


def test_the_command_line_prints_the_comparison_and_the_trace(recorded, capsys):
    args = ["replay", str(recorded / RECORDING), "--services", "planner,capture", "--in-process",
            "--graph", str(recorded / "graph.toml"), "--trace", "capture_status.attempts,wheel_cmd.left",
            "--window", "0.1:0.2"]  # fmt: skip
    assert cli.main(args) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[:3] == [
        "    0.10  capture_status.attempts 2 | 2   wheel_cmd.left 2 | 2",
        "    0.15  capture_status.attempts 99 | 3 *   wheel_cmd.left 3 | 3",
        "    0.20  capture_status.attempts 4 | 4   wheel_cmd.left 4 | 4",
    ]
    assert "capture/capture_status: 9/10 identical to the recording (10 received)" in out
    assert any(line.startswith("planner: 10 steps,") and line.endswith("1 raised") for line in out)


def _bench(tmp_path):
    """A bench-like folder: two episodes of the spy graph (the first with capture's tick 3 altered), and one whose
    scenario is realtime."""
    (tmp_path / "graph.toml").write_text(GRAPH)
    realtime = with_overrides(load_scenario(), **{"clock.mode": "realtime"})
    for name, tampered, scenario in (("a", 3, None), ("b", None, None), ("c", None, realtime)):
        write_run(tmp_path / "episodes" / "spy" / name, tampered, scenario)
    return tmp_path


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_folder_replays_every_episode_and_sums_up(tmp_path, capsys, jobs):
    folder = _bench(tmp_path)
    args = ["replay", str(folder), "--services", "planner,capture", "--in-process", "--jobs", jobs,
            "--graph", str(folder / "graph.toml")]  # fmt: skip
    assert cli.main(args) == 0
    assert capsys.readouterr().out.splitlines() == [
        "a: 10 ticks, departs at tick 3 (0.15 s) on capture/capture_status (attempts); capture/capture_status differ",
        "b: 10 ticks, every output identical",
        f"c: not replayed: {folder / 'episodes' / 'spy' / 'c' / 'scenario.json'}: clock.mode: replay needs a "
        "lockstep recording, got 'realtime'",
        "3 episodes: 1 reproduce every output, 1 depart (first departure p10 / p50 / p90 0.15 / 0.15 / 0.15 s), "
        "1 not replayed",
    ]


def test_a_folder_is_refused_where_it_cannot_be_replayed(tmp_path, capsys):
    folder = _bench(tmp_path)
    graph = ["--graph", str(folder / "graph.toml")]
    assert cli.main(["replay", str(folder), "--services", "planner", *graph]) == 2
    assert "a folder of recordings is replayed --in-process only" in capsys.readouterr().err
    assert cli.main(["replay", str(folder), "--services", "planner", "--in-process", "--trace", "plan.mode",
                     *graph]) == 2  # fmt: skip
    assert "--trace: with one recording, not a folder" in capsys.readouterr().err
    assert cli.main(["replay", str(folder), "--services", "world", "--in-process", *graph]) == 2
    assert "--services: world: not a service the replay can run live (choose from planner, capture)" in (
        capsys.readouterr().err
    )
    (tmp_path / "empty").mkdir()
    assert cli.main(["replay", str(tmp_path / "empty"), "--services", "planner", "--in-process"]) == 2
    assert "no recording.mcap with a scenario.json beside it under it" in capsys.readouterr().err


def test_a_reader_that_stops_early_ends_the_command_quietly(tmp_path):
    """``capture replay ... | head -1``: the reader closes the pipe after one line; the command ends with the
    shell's broken-pipe status and no traceback. 3000 ticks of trace (about 90 kB) overfill the pipe's buffer,
    so the command is still writing when the reader goes, however its output is buffered."""
    (tmp_path / "graph.toml").write_text(GRAPH)
    write_run(tmp_path, ticks=3000)
    code = "import sys; from deploy import cli; sys.exit(cli.main(sys.argv[1:]))"
    args = [sys.executable, "-c", code, "replay", str(tmp_path / RECORDING), "--services", "planner,capture",
            "--in-process", "--graph", str(tmp_path / "graph.toml"), "--trace", "wheel_cmd.left"]  # fmt: skip
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    try:
        assert proc.stdout.readline()  # one line read, then the reader is gone
        proc.stdout.close()
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == cli.EXIT_BROKEN_PIPE == 141
    assert b"Traceback" not in stderr, stderr.decode()
