"""A userspace link impairer: a TCP relay that delays every chunk, for kernels without ``tc netem``.

Run it on the path between two hosts (network namespaces): clients connect to ``listen`` and their bytes reach
``target`` (and the replies come back) ``delay_ms`` later, plus a uniform jitter in [0, jitter_ms]. Order is
kept (a chunk is never released before the one ahead of it), as on a real TCP path. It cannot drop: on a TCP
stream a loss is a retransmission delay, which is what the delay models; message drops belong to the runtime's
receiver-side fault injection.

On a machine that has netem the equivalent impairment of a veth link is::

    ip netns exec h2 tc qdisc add dev veth-h2 root netem delay 50ms 10ms loss 1%

    python -m deploy.impairer --listen 10.201.1.1:7448 --target 127.0.0.1:7447 --delay-ms 50 --jitter-ms 10
"""

from __future__ import annotations

import argparse
import asyncio
import random
import signal
import time


async def _pump(reader, writer, delay_s: float, jitter_s: float, rng: random.Random) -> None:
    queue: asyncio.Queue = asyncio.Queue()

    async def release():
        while (item := await queue.get()) is not None:
            due, data = item
            await asyncio.sleep(max(0.0, due - time.monotonic()))
            writer.write(data)
            await writer.drain()
        writer.close()

    releaser = asyncio.create_task(release())
    last_due = 0.0
    try:
        while data := await reader.read(65536):
            last_due = max(last_due, time.monotonic() + delay_s + rng.uniform(0.0, jitter_s))
            queue.put_nowait((last_due, data))
    except ConnectionError:
        pass
    queue.put_nowait(None)
    await releaser


async def serve(listen: tuple[str, int], target: tuple[str, int], delay_ms: float, jitter_ms: float,
                seed: int = 0, stop: asyncio.Event | None = None) -> None:  # fmt: skip
    rng = random.Random(seed)
    delay_s, jitter_s = delay_ms / 1000.0, jitter_ms / 1000.0

    async def handle(client_r, client_w):
        try:
            server_r, server_w = await asyncio.open_connection(*target)
        except OSError:
            client_w.close()
            return
        await asyncio.gather(
            _pump(client_r, server_w, delay_s, jitter_s, rng), _pump(server_r, client_w, delay_s, jitter_s, rng)
        )

    server = await asyncio.start_server(handle, *listen)
    stop = stop or asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    async with server:
        await stop.wait()


def _addr(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.impairer", description=__doc__.split("\n")[0])
    p.add_argument("--listen", required=True, type=_addr, metavar="HOST:PORT")
    p.add_argument("--target", required=True, type=_addr, metavar="HOST:PORT")
    p.add_argument("--delay-ms", type=float, default=0.0)
    p.add_argument("--jitter-ms", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    asyncio.run(serve(a.listen, a.target, a.delay_ms, a.jitter_ms, a.seed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
