"""Three hosts on one machine: network namespaces joined by veth pairs, and one lockstep run across them.

    h1 (10.201.1.1, 10.201.2.1): the launcher, its zenoh router (a session in router mode) and the world
    h2 (10.201.1.2): perception and estimator           h3 (10.201.2.2): planner and capture

The addresses live only inside namespaces this script creates and deletes; nothing leaves the machine. With
``--delay-ms`` a userspace impairer (deploy/impairer.py) in h1 relays h2's and h3's connections to the router
with that delay (this kernel has no ``tc netem``; the netem line for machines that have it is in impairer.py).
Everything is torn down afterwards, whatever happens: the run's processes (by the launcher), the impairers (by
PID) and the namespaces (which takes their veth links with them).

    sudo .venv/bin/python -m deploy.multihost [--scenario FILE] --out runs/multihost [--delay-ms 20] [capture run flags]
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from contextlib import contextmanager
from pathlib import Path

PLACEMENT = {"world": 1, "perception": 2, "estimator": 2, "planner": 3, "capture": 3}
ROUTER_PORT = 7447
IMPAIRER_PORT = 7448


class NamespaceError(RuntimeError):
    pass


def namespaces_available() -> str | None:
    """None when this machine can build the namespaces, else why not (tests skip with this reason)."""
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"capprobe{uuid.uuid4().hex[:6]}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"cannot create a network namespace: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    proc = subprocess.run(["ip", *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise NamespaceError(f"ip {' '.join(args)}: {proc.stderr.strip()}")


@contextmanager
def three_hosts(tag: str | None = None):
    """Create h1..h3 (names returned) with veth links h1-h2 and h1-h3; delete them on exit."""
    tag = tag or uuid.uuid4().hex[:6]
    names = [f"cap{tag}h{i}" for i in (1, 2, 3)]
    try:
        for ns in names:
            _ip("netns", "add", ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        for i, ns in ((1, names[1]), (2, names[2])):
            a, b = f"c{tag}a{i}", f"c{tag}b{i}"
            _ip("link", "add", a, "type", "veth", "peer", "name", b)
            _ip("link", "set", a, "netns", names[0])
            _ip("link", "set", b, "netns", ns)
            _ip("-n", names[0], "addr", "add", f"10.201.{i}.1/24", "dev", a)
            _ip("-n", ns, "addr", "add", f"10.201.{i}.2/24", "dev", b)
            _ip("-n", names[0], "link", "set", a, "up")
            _ip("-n", ns, "link", "set", b, "up")
        yield names
    finally:
        for ns in names:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def router_endpoint(host: int, impaired: bool) -> str:
    """The endpoint a service on ``host`` connects to: h1's address on its link (via the impairer if asked)."""
    return f"tcp/10.201.{host - 1}.1:{IMPAIRER_PORT if impaired else ROUTER_PORT}"


def run_command(names: list[str], scenario: str | None, out: Path, impaired: bool, extra: list[str]) -> list[str]:
    cmd = ["ip", "netns", "exec", names[0], sys.executable, "-m", "deploy.cli", "run"]
    cmd += [scenario] if scenario else []
    cmd += ["--out", str(out), "--router-listen", f"tcp/0.0.0.0:{ROUTER_PORT}"]
    for service, host in PLACEMENT.items():
        if host != 1:
            cmd += ["--place", f"{service}={names[host - 1]}@{router_endpoint(host, impaired)}"]
    return cmd + extra


def _start_impairers(names: list[str], delay_ms: float, jitter_ms: float) -> list[subprocess.Popen]:
    procs = []
    for link in (1, 2):
        cmd = ["ip", "netns", "exec", names[0], sys.executable, "-m", "deploy.impairer",
               "--listen", f"10.201.{link}.1:{IMPAIRER_PORT}", "--target", f"127.0.0.1:{ROUTER_PORT}",
               "--delay-ms", str(delay_ms), "--jitter-ms", str(jitter_ms), "--seed", str(link)]  # fmt: skip
        procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL))
    time.sleep(0.5)
    return procs


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def run_multihost(scenario: str | None, out: Path, delay_ms: float = 0.0, jitter_ms: float = 0.0,
                  extra: list[str] | None = None) -> int:  # fmt: skip
    if (reason := namespaces_available()) is not None:
        print(f"multihost: cannot run: {reason}", file=sys.stderr)
        return 2
    impaired = delay_ms > 0 or jitter_ms > 0
    with three_hosts() as names:
        impairers = _start_impairers(names, delay_ms, jitter_ms) if impaired else []
        try:
            return subprocess.run(run_command(names, scenario, out, impaired, extra or [])).returncode
        finally:
            _stop(impairers)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.multihost", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", help="scenario file (default: the paper's case)")
    p.add_argument("--out", default="runs/multihost")
    p.add_argument("--delay-ms", type=float, default=0.0, help="impair h2/h3 <-> h1 links by this delay")
    p.add_argument("--jitter-ms", type=float, default=0.0)
    args, extra = p.parse_known_args(argv)
    return run_multihost(args.scenario, Path(args.out), args.delay_ms, args.jitter_ms, extra)


if __name__ == "__main__":
    raise SystemExit(main())
