"""The leader of one episode's process group (deploy/batch.py): ``python -m deploy.episode_guard [--grace S] -- CMD``.

It runs CMD (`capture run`) in its own group and passes its exit status on. Told to stop (SIGTERM), which is also
what it gets when its parent dies (``PR_SET_PDEATHSIG``, set by the batch: a bench killed, a Dask worker lost, so
no ``finally`` of theirs runs), it stops the whole group: SIGTERM (the launcher stops its services and writes its
partial report), then after the grace SIGKILL to whatever is left, itself last. So an episode never outlives
whoever started it, even one whose launcher hangs. Standard library only: it starts in a few milliseconds.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.episode_guard")
    p.add_argument("--grace", type=float, default=10.0, help="seconds between SIGTERM and SIGKILL to the group")
    p.add_argument("command", nargs=argparse.REMAINDER)
    args = p.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        p.error("no command after --")
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    child = subprocess.Popen(command)
    while not stop:
        try:
            code = child.wait(timeout=0.2)
        except subprocess.TimeoutExpired:
            continue
        return code if code >= 0 else 128 - code  # killed by signal N: 128 + N, as a shell says
    _stop_group(child, args.grace)
    return 143


def _stop_group(child: subprocess.Popen, grace: float) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the group's SIGTERM reaches this process too
    os.killpg(0, signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        child.wait(timeout=grace)
    sys.stderr.flush()
    os.killpg(0, signal.SIGKILL)  # stragglers, and this process with them: nothing of the episode is left


if __name__ == "__main__":
    raise SystemExit(main())
