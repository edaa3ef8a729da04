"""What the live view costs a run: the same episode without ``--foxglove``, with it and nobody watching, and with a
client subscribed to every channel (what Foxglove does with every panel open).

    python -m deploy.bench_live_view [SCENARIO] --repeats 2 --camera-mode model
    python -m deploy.bench_live_view --recording runs/a/recording.mcap --repeats 3

Whole runs alternate (plain, served, watched, plain, ...) so drift in the machine's load hits each alike; each
prints its wall time (``wall_s`` of its report), the CPU seconds of all its processes, the recording's size, and
for watched runs the messages and bytes the client received. A whole run's wall time is noisy on a shared
machine, so ``--recording`` measures the part the live view adds directly: every message of a recording written
again through the recorder's sink (channels, scene, MCAP) in this process, without a live view, with one nobody
watches, and with a client (another process) subscribed to every channel; CPU seconds of this process (the sdk's
server threads included) per pass and per message. The client needs ``websockets`` (the ``test`` extra).
"""

from __future__ import annotations

import argparse
import io
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from services.runtime.session import free_tcp_port

from .recorder import RECORDING

SUBPROTOCOL = "foxglove.sdk.v1"


class Watcher(threading.Thread):
    """Connects once the server is up, subscribes to every channel advertised, counts what arrives."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.url = f"ws://127.0.0.1:{port}"
        self.messages = self.bytes = 0
        self.done = threading.Event()

    def run(self) -> None:
        from websockets.exceptions import ConnectionClosed
        from websockets.sync.client import connect

        ws = None
        while ws is None and not self.done.is_set():
            try:
                ws = connect(self.url, subprotocols=[SUBPROTOCOL], max_size=None)
            except OSError:
                time.sleep(0.1)
        if ws is None:
            return
        subscribed = 0
        with ws:
            while not self.done.is_set():
                try:
                    frame = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                except ConnectionClosed:
                    return
                if isinstance(frame, bytes):
                    self.messages, self.bytes = self.messages + 1, self.bytes + len(frame)
                    continue
                op = json.loads(frame)
                if op["op"] == "advertise":
                    subs = [{"id": subscribed + i, "channelId": c["id"]} for i, c in enumerate(op["channels"])]
                    subscribed += len(subs)
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))


def one_run(kind: str, args, out: Path) -> dict:
    cmd = [sys.executable, "-m", "deploy.cli", "run", *([args.scenario] if args.scenario else []), "--out", str(out),
           "--no-optimum", "--camera-mode", args.camera_mode, *(["--no-images"] if args.no_images else [])]  # fmt: skip
    watcher = None
    if kind != "plain":
        port = free_tcp_port()
        cmd += ["--foxglove", str(port)]
        if kind == "watched":
            watcher = Watcher(port)
            watcher.start()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if watcher is not None:
        watcher.done.set()
        watcher.join()
    if proc.returncode != 0:
        raise SystemExit(f"{kind} run failed ({proc.returncode}): {proc.stderr[-2000:]}")
    report = json.loads((out / "report.json").read_text())
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime  # the run's processes, all of them
    row = {"kind": kind, "wall_s": report["wall_s"], "cpu_s": cpu, "ticks": report["ticks"],
           "recording_mb": (out / RECORDING).stat().st_size / 1e6}  # fmt: skip
    if watcher is not None:
        row |= {"received": watcher.messages, "received_mb": watcher.bytes / 1e6}
    return row


def _watch_until_stdin_closes(port: int) -> int:
    """The watching client as its own process (so its CPU is not the measured process's)."""
    watcher = Watcher(port)
    watcher.start()
    sys.stdin.read()
    watcher.done.set()
    watcher.join()
    print(json.dumps({"received": watcher.messages, "received_mb": watcher.bytes / 1e6}))
    return 0


def sink_pass(recording: Path, kind: str) -> dict:
    """CPU seconds to write every message of ``recording`` again through the recorder's sink, with ``kind``
    plain | served | watched live view."""
    from messages import MessageError, decode, parse_key
    from services.common.config import load_scenario
    from services.runtime.graph import load_graph

    from .channels import Channels
    from .live_view import LiveView
    from .recorder import McapSink, read_recording

    scenario = load_scenario(recording.parent / "scenario.json")
    records = []
    for wall, key, payload in read_recording(recording):
        _, service, topic = parse_key(key)
        try:
            records.append((wall, key, payload, decode(service, topic, payload)))
        except MessageError:
            records.append((wall, key, payload, None))
    channels = Channels(scenario.geometry, load_graph().publishers)
    live = watcher = None
    if kind != "plain":
        live = LiveView("127.0.0.1", 0)
        live.advertise(channels.expected("r", images=True))
        if kind == "watched":
            cmd = [sys.executable, "-m", "deploy.bench_live_view", "--watch-port", str(live.port)]
            watcher = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
            time.sleep(2.0)  # connected and subscribed (it subscribes to what is advertised as it arrives)
    try:
        sink = McapSink(io.BytesIO(), "r", 0, channels=channels, live=live)
        t0 = time.process_time()
        for wall, key, payload, msg in records:
            sink.write(wall, key, payload, msg)
        sink.finish()
        cpu = time.process_time() - t0
    finally:
        if live is not None:
            time.sleep(0.5)  # let the server flush what it queued to the client
            live.close()
    row = {"kind": kind, "messages": len(records), "cpu_s": cpu, "us_per_message": cpu / len(records) * 1e6}
    if watcher is not None:
        out, _ = watcher.communicate("", timeout=30)
        row |= json.loads(out)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", help="scenario TOML (default: the paper's Fig. 5 case)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--camera-mode", choices=("render", "model"), default="model")
    parser.add_argument("--no-images", action="store_true", help="record camera frames without their images")
    parser.add_argument("--recording", type=Path, help="measure the sink on this recording instead of whole runs")
    parser.add_argument("--watch-port", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.watch_port is not None:
        return _watch_until_stdin_closes(args.watch_port)
    rows = []
    measures = ("cpu_s",) if args.recording else ("wall_s", "cpu_s")
    with tempfile.TemporaryDirectory(prefix="capture-live-bench-") as tmp:
        for r in range(args.repeats):
            for kind in ("plain", "served", "watched"):
                if args.recording:
                    row = sink_pass(args.recording, kind)
                else:
                    row = one_run(kind, args, Path(tmp) / f"{kind}{r}")
                rows.append(row)
                print(json.dumps(row), flush=True)
    for kind in ("plain", "served", "watched"):
        for measure in measures:
            values = [row[measure] for row in rows if row["kind"] == kind]
            runs = ", ".join(f"{w:.2f}" for w in values)
            print(f"{kind:8s} {measure} median {statistics.median(values):.2f} (runs: {runs})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
