"""Per-hop zenoh latency on loopback between two of our nodes' sessions, through the run's router.

Same set-up as a single-host run: a router session (the launcher's) and two client sessions (two services).
A ping-pong of real encoded messages (a Detection, and a 160x120 CameraFrame) measures the round trip; a hop
is half of it. Prints p50 / p99 in microseconds.

    .venv/bin/python -m deploy.bench_zenoh [--n 2000]
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np

from messages import encode
from messages.types import CameraFrame, Detection
from services.runtime.session import ZenohSettings, free_tcp_port, open_session


def _payloads() -> dict[str, bytes]:
    det = Detection(tick=1, stamp=0.05, source="perception", found=True, detector="blocks", score=0.9, u=80.0,
                    v=60.0, x=0.2, y=1.5, cov=[1e-4, 0.0, 0.0, 1e-4])  # fmt: skip
    frame = CameraFrame(tick=1, stamp=0.05, source="world", mode="render", width=160, height=120,
                        encoding="rgb8", image=bytes(160 * 120 * 3), fx=104.0, fy=104.0, cx=79.5, cy=59.5,
                        pan=0.0, tilt=-0.3, cam_pos=[0.0, 0.0, 0.45], cam_rot=[1.0, 0, 0, 0, 1, 0, 0, 0, 1],
                        robot_pose=[0.0, 0.0, 0.0])  # fmt: skip
    return {"detection": encode(det), "camera 160x120": encode(frame)}


def ping_pong(n: int, payload: bytes) -> np.ndarray:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = open_session(ZenohSettings(mode="router", listen=(endpoint,)))
    a = open_session(ZenohSettings(mode="client", connect=(endpoint,)))
    b = open_session(ZenohSettings(mode="client", connect=(endpoint,)))
    got = threading.Event()
    try:
        pong = a.declare_publisher("bench/pong")
        b_pub = b.declare_publisher("bench/ping_reply")
        sub_b = b.declare_subscriber("bench/pong", lambda s: b_pub.put(s.payload.to_bytes()))
        sub_a = a.declare_subscriber("bench/ping_reply", lambda s: got.set())
        time.sleep(0.5)
        rtts = []
        for i in range(n + 50):
            got.clear()
            t0 = time.perf_counter()
            pong.put(payload)
            if not got.wait(2.0):
                raise RuntimeError("a ping was lost")
            if i >= 50:  # warm-up
                rtts.append(time.perf_counter() - t0)
        sub_a.undeclare()
        sub_b.undeclare()
        return np.array(rtts)
    finally:
        for s in (a, b, router):
            s.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=2000)
    args = p.parse_args(argv)
    for name, payload in _payloads().items():
        hop = ping_pong(args.n, payload) / 2 * 1e6
        p50, p99 = np.percentile(hop, [50, 99])
        print(f"{name:<16} {len(payload):>7} B  hop p50 {p50:7.0f} us  p99 {p99:7.0f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
