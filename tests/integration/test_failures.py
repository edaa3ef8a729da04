"""A dying service fails the run cleanly; a malformed message is counted and survived."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
import uuid
from pathlib import Path

import msgpack
import pytest

from deploy.launcher import decode_stats
from messages import alive_pattern, stats_key, topic_key
from services.runtime.session import ZenohSettings, free_tcp_port, open_session

from ..foundation.test_user_credentials import Authority
from .conftest import ROOT, capture_cmd, ignore_sigint, processes_with, scenario_file, wait_for

pytestmark = [pytest.mark.slow, pytest.mark.alone]


def _service_pid(marker: str, name: str) -> int | None:
    for pid in processes_with(marker):
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"service" in cmdline and name.encode() in cmdline:
            return pid
    return None


def _interrupt_running(tmp_path, interrupt, replace: dict | None = None) -> tuple[int, str, Path]:
    """Start a whole run, let it get going, call ``interrupt(out, proc)``, and return (status, stderr, out)."""
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"', **(replace or {})})
    out = tmp_path / "run"
    cmd = capture_cmd("run", str(path), "--out", str(out), "--no-images")
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=ignore_sigint)  # fmt: skip
    try:
        recording = out / "recording.mcap"
        wait_for(lambda: recording.exists() and recording.stat().st_size > 50_000, 60, "the run to be going")
        interrupt(out, proc)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not processes_with(str(out))
    return proc.returncode, stderr, out


def test_killed_world_ends_the_run_with_status_1_and_its_name(tmp_path):
    """The world never restarts (graph.toml: it owns sim time and the physics)."""

    def kill_world(out, _proc):
        victim = _service_pid(str(out), "world")
        assert victim is not None
        os.kill(victim, signal.SIGKILL)

    status, stderr, _ = _interrupt_running(tmp_path, kill_world)
    assert status == 1
    assert "world" in stderr and "exited" in stderr


def test_lockstep_services_killed_in_turn_rejoin_and_the_episode_still_captures(tmp_path):
    """kill -9 of perception and planner, then of estimator and capture, in a lockstep episode: the world holds
    its tick, each new process answers it without inputs and joins the next (its log says which), and the episode
    still ends in a capture; the report counts the restarts, the time lost and the rejoin tick. (Two at a time:
    every service is restarted once, at half the wall time of four rounds.)

    Secured, on the user's own certificates (``--tls-dir``, no run CA made): the new processes connect with them
    and the router's policy lets them ask the world its tick."""
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'})
    out = tmp_path / "run"
    tls = Authority("user CA").folder(tmp_path / "my-tls")
    cmd = capture_cmd("run", str(path), "--out", str(out), "--no-images", "--no-optimum", "--tls-dir", str(tls))
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    victims = ("perception", "estimator", "planner", "capture")
    pairs = (("perception", "planner"), ("estimator", "capture"))
    try:
        recording = out / "recording.mcap"
        wait_for(lambda: recording.exists() and recording.stat().st_size > 20_000, 60, "the episode to be going")
        for pair in pairs:
            for name in pair:
                os.kill(_service_pid(str(out), name), signal.SIGKILL)
            for name in pair:
                log = out / "logs" / f"{name}.log"
                wait_for(lambda log=log: "joining tick" in log.read_text(), 30, f"{name} to rejoin")
        _, stderr = proc.communicate(timeout=150)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    report = json.loads((out / "report.json").read_text())
    assert report["captured"], report["why_not_captured"]
    assert report["secure"] and not (out / "tls").exists()
    assert {n: r["count"] for n, r in report["restarts"].items()} == dict.fromkeys(victims, 1)
    assert all(0 < r["lost_s"] < 30 for r in report["restarts"].values())
    first, second = ([report["restarts"][n]["rejoined_at_tick"] for n in pair] for pair in pairs)
    # the pairs killed in turn, mid-episode (within a pair, which rejoins first is a race)
    assert min(first) > 0 and max(first) <= min(second) and max(second) < report["ticks"], (first, second)
    assert not processes_with(str(out))


def test_malformed_message_on_a_live_topic_is_counted_and_survived(tmp_path):
    run_id = "t" + uuid.uuid4().hex[:10]
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"', "time_limit_s = 90.0": "time_limit_s = 600.0"})
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    session = open_session(ZenohSettings(mode="router", listen=(endpoint,)))
    procs = []
    try:
        for name in ("world", "perception", "estimator", "planner", "capture"):
            cmd = capture_cmd(
                "service",
                name,
                "--run-id",
                run_id,
                "--scenario",
                str(path),
                "--mode",
                "client",
                "--connect",
                endpoint,
            )
            with (tmp_path / f"{name}.log").open("wb") as log:
                procs.append(subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT))

        def alive():
            replies = session.liveliness().get(alive_pattern(run_id), timeout=1.0)
            return len([r for r in replies if r.ok is not None]) == 5

        wait_for(alive, 60, "all five liveliness tokens")

        def perception_stats():
            replies = list(session.get(stats_key(run_id, "perception"), timeout=2.0))
            return decode_stats(replies[0].ok.payload.to_bytes()) if replies and replies[0].ok else None

        before = wait_for(lambda: (s := perception_stats()) and s.tick > 5 and s, 60, "ticks to run")
        camera = topic_key(run_id, "world", "camera")
        for payload in (b"\xc1garbage", msgpack.packb({"tick": "seven", "source": "intruder"}), b""):
            session.put(camera, payload)
        after = wait_for(lambda: (s := perception_stats()) and s.rejected["camera"] >= 3 and s, 30, "rejections")
        later = wait_for(lambda: (s := perception_stats()) and s.tick > after.tick + 10 and s, 60, "more ticks")
        assert later.rejected["camera"] == 3 and before.rejected["camera"] == 0
        assert all(p.poll() is None for p in procs), "a service died of a malformed message"
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        codes = []
        for p in procs:
            try:
                codes.append(p.wait(timeout=15))
            except subprocess.TimeoutExpired:
                p.kill()
                codes.append(p.wait())
        session.close()
    logs = (tmp_path / "perception.log").read_text()
    assert logs.count("rejected") == 2, logs  # logged once per sender (unknown '?' and 'intruder'), counted thrice
    assert codes == [0] * 5, codes
    assert not processes_with(run_id)


def test_ctrl_c_ends_the_run_cleanly(tmp_path):
    # SIGINT to the launcher alone: it must stop its children itself
    status, stderr, out = _interrupt_running(tmp_path, lambda _out, proc: proc.send_signal(signal.SIGINT))
    assert status == 130, stderr
    assert "interrupted" in stderr
    assert (out / "report.json").exists()


def test_a_hung_service_times_the_tick_out_and_is_named(tmp_path):
    def stop_planner(out, _proc):
        os.kill(_service_pid(str(out), "planner"), signal.SIGSTOP)  # alive but silent: only the timeout notices

    timeout = {"tick_s = 0.05": "tick_s = 0.05\ntick_timeout_s = 3.0"}
    status, stderr, _ = _interrupt_running(tmp_path, stop_planner, timeout)
    assert status == 1
    assert "timed out" in stderr and "wheel_cmd from planner" in stderr


def test_sigterm_ends_the_run_like_ctrl_c_with_a_partial_report(tmp_path):
    status, stderr, out = _interrupt_running(tmp_path, lambda _out, proc: proc.send_signal(signal.SIGTERM))
    assert status == 143, stderr
    assert "terminated (SIGTERM)" in stderr and "Traceback" not in stderr
    assert (out / "report.json").exists()


def test_a_full_disk_ends_the_run_with_status_1_in_one_line_within_seconds(tmp_path):
    """A 256 KB tmpfs (private mount namespace) as the output: the recording fills it within a second or two."""
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'})
    disk = tmp_path / "disk"
    disk.mkdir()
    out = disk / "run"
    run = " ".join(capture_cmd("run", str(path), "--out", str(out), "--no-images"))
    script = f"mount -t tmpfs -o size=256k tmpfs {disk} && cd {ROOT} && exec {run}"
    start = time.monotonic()
    proc = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    took = time.monotonic() - start
    if proc.returncode != 1 and "mount" in proc.stderr:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    assert proc.returncode == 1, proc.stderr
    failed = [line for line in proc.stderr.splitlines() if "run failed" in line]
    assert len(failed) == 1 and "No space left on device" in failed[0], proc.stderr
    assert "Traceback" not in proc.stderr
    # a hang detector, not a speed figure: it hung for the whole wall budget (450 s) before the fix; an idle machine
    # takes ~10 s with start-up, one at load 18 took 54 s (a 40 s bound failed there)
    assert took < 200, took
    assert not processes_with(str(out))


def test_realtime_services_killed_are_restarted_and_the_episode_still_captures(tmp_path):
    """kill -9 of perception, estimator, planner and capture in a realtime episode: each is restarted (graph.toml
    restart = on-failure), rebuilds its state from the bus, and the run still captures; the report counts it."""
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"', 'mode = "lockstep"': 'mode = "realtime"'})
    out = tmp_path / "run"
    proc = subprocess.Popen(capture_cmd("run", str(path), "--out", str(out), "--no-images"), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        recording = out / "recording.mcap"
        wait_for(lambda: recording.exists() and recording.stat().st_size > 20_000, 60, "the episode to be going")
        victims = {name: _service_pid(str(out), name) for name in ("perception", "estimator", "planner", "capture")}
        for pid in victims.values():
            os.kill(pid, signal.SIGKILL)
        for name, pid in victims.items():
            wait_for(lambda n=name, p=pid: _service_pid(str(out), n) not in (None, p), 30, f"{name} restarted")
        _, stderr = proc.communicate(timeout=150)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    report = json.loads((out / "report.json").read_text())
    assert report["captured"], report["why_not_captured"]
    assert {n: r["count"] for n, r in report["restarts"].items()} == dict.fromkeys(victims, 1)
    assert all(0 < r["lost_s"] < 30 for r in report["restarts"].values())
    assert not processes_with(str(out))
