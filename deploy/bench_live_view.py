"""What the live view costs a run: the same episode without ``--foxglove``, with it and nobody watching, and with a
client subscribed to every channel (what Foxglove does with every panel open).

    python -m deploy.bench_live_view [SCENARIO] --repeats 2 --camera-mode model

Runs alternate (plain, served, watched, plain, ...) so drift in the machine's load hits each alike. Prints each
run's wall time (``wall_s`` of its report), the recording's size, and for watched runs the messages and bytes the
client received. The client needs ``websockets`` (the ``test`` extra).
"""

from __future__ import annotations

import argparse
import json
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
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if watcher is not None:
        watcher.done.set()
        watcher.join()
    if proc.returncode != 0:
        raise SystemExit(f"{kind} run failed ({proc.returncode}): {proc.stderr[-2000:]}")
    report = json.loads((out / "report.json").read_text())
    row = {"kind": kind, "wall_s": report["wall_s"], "ticks": report["ticks"],
           "recording_mb": (out / RECORDING).stat().st_size / 1e6}  # fmt: skip
    if watcher is not None:
        row |= {"received": watcher.messages, "received_mb": watcher.bytes / 1e6}
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", help="scenario TOML (default: the paper's Fig. 5 case)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--camera-mode", choices=("render", "model"), default="model")
    parser.add_argument("--no-images", action="store_true", help="record camera frames without their images")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="capture-live-bench-") as tmp:
        for r in range(args.repeats):
            for kind in ("plain", "served", "watched"):
                row = one_run(kind, args, Path(tmp) / f"{kind}{r}")
                rows.append(row)
                print(json.dumps(row), flush=True)
    for kind in ("plain", "served", "watched"):
        walls = [row["wall_s"] for row in rows if row["kind"] == kind]
        runs = ", ".join(f"{w:.2f}" for w in walls)
        print(f"{kind:8s} wall_s median {statistics.median(walls):.2f} (runs: {runs})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
