"""Three hosts on one machine: network namespaces joined by veth pairs, and one lockstep run across them.

    h1 (10.201.1.1, 10.201.2.1): the launcher, its zenoh router (a session in router mode) and the world
    h2 (10.201.1.2): perception and estimator           h3 (10.201.2.2): planner and capture

The addresses live only inside namespaces this script creates and deletes; nothing leaves the machine. With
``--delay-ms`` a userspace impairer (deploy/impairer.py) in h1 relays h2's and h3's connections to the router
with that delay, both ways (this kernel has no ``tc netem``; the netem line for machines that have it is in
impairer.py); ``--impair h3=50~10`` impairs one host's wire alone (50 ms, jitter up to 10 ms).
Everything is torn down afterwards, whatever happens: the run's processes (by the launcher), the impairers (by
PID) and the namespaces (which takes their veth links with them).

    sudo .venv/bin/python -m deploy.multihost [--scenario FILE] --out runs/multihost [--delay-ms 20 | --impair h3=50]
        [capture run flags]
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
HOSTS = ("h2", "h3")  # the hosts on a wire to h1 (link 1 and link 2)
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


Impairment = dict[int, tuple[float, float]]  # host number -> (delay_ms, jitter_ms) on its wire


def parse_impair(text: str) -> tuple[int, tuple[float, float]]:
    """``h3=50`` or ``h3=50~10`` -> (3, (50.0, 10.0)); ValueError naming the flag and the reason."""
    host, _, value = text.partition("=")
    delay, _, jitter = value.partition("~")
    try:
        if host not in HOSTS:
            raise ValueError(f"unknown host {host!r}; hosts on a wire are {', '.join(HOSTS)}")
        parsed = float(delay), float(jitter or 0.0)
    except ValueError as exc:
        raise ValueError(f"--impair {text!r}: {exc} (form: HOST=DELAY_MS[~JITTER_MS])") from None
    if min(parsed) < 0:
        raise ValueError(f"--impair {text!r}: delay and jitter are >= 0 ms")
    return int(host[1:]), parsed


def impair_flags(wire) -> tuple[str, ...]:
    """A stress run's wire impairments (((host, ((parameter, value), ...)), ...)) as this script's flags."""
    out: list[str] = []
    for host, params in wire:
        p = dict(params)
        out += ["--impair", f"{host}={p.get('delay_ms', 0.0):g}~{p.get('jitter_ms', 0.0):g}"]
    return tuple(out)


def router_endpoint(host: int, impaired: bool) -> str:
    """The endpoint a service on ``host`` connects to: h1's address on its link (via the impairer if asked)."""
    return f"tcp/10.201.{host - 1}.1:{IMPAIRER_PORT if impaired else ROUTER_PORT}"


def run_command(names: list[str], scenario: str | None, out: Path, impaired: set[int], extra: list[str]) -> list[str]:
    """The launcher in h1, each service placed on its host, reaching the router through the impairer if its
    host's wire is impaired (``impaired``: those host numbers)."""
    cmd = ["ip", "netns", "exec", names[0], sys.executable, "-m", "deploy.cli", "run"]
    cmd += [scenario] if scenario else []
    cmd += ["--out", str(out), "--router-listen", f"tcp/0.0.0.0:{ROUTER_PORT}"]
    for service, host in PLACEMENT.items():
        if host != 1:
            cmd += ["--place", f"{service}={names[host - 1]}@{router_endpoint(host, host in impaired)}"]
    return cmd + extra


def _start_impairers(names: list[str], impairment: Impairment) -> list[subprocess.Popen]:
    procs = []
    for host, (delay_ms, jitter_ms) in sorted(impairment.items()):
        link = host - 1
        cmd = ["ip", "netns", "exec", names[0], sys.executable, "-m", "deploy.impairer",
               "--listen", f"10.201.{link}.1:{IMPAIRER_PORT}", "--target", f"127.0.0.1:{ROUTER_PORT}",
               "--delay-ms", str(delay_ms), "--jitter-ms", str(jitter_ms), "--seed", str(link)]  # fmt: skip
        procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL))
    if procs:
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


def run_multihost(scenario: str | None, out: Path, impairment: Impairment | None = None,
                  extra: list[str] | None = None) -> int:  # fmt: skip
    """One run across the three hosts; ``impairment`` delays the wires of the hosts it names."""
    if (reason := namespaces_available()) is not None:
        print(f"multihost: cannot run: {reason}", file=sys.stderr)
        return 2
    impairment = {h: dj for h, dj in (impairment or {}).items() if max(dj) > 0}
    with three_hosts() as names:
        impairers = _start_impairers(names, impairment)
        try:
            return subprocess.run(run_command(names, scenario, out, set(impairment), extra or [])).returncode
        finally:
            _stop(impairers)


def _terminated(signum, frame):
    raise SystemExit(128 + signum)  # so the finally blocks stop the impairers and delete the namespaces


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m deploy.multihost", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", help="scenario file (default: the paper's case)")
    p.add_argument("--out", default="runs/multihost")
    p.add_argument("--delay-ms", type=float, default=0.0, help="impair both wires (h2's and h3's) by this delay")
    p.add_argument("--jitter-ms", type=float, default=0.0)
    p.add_argument("--impair", action="append", default=[], metavar="HOST=MS[~JITTER]",
                   help="one host's wire (h2: perception, estimator; h3: planner, capture); repeatable")  # fmt: skip
    args, extra = p.parse_known_args(argv)
    impairment = {host: (args.delay_ms, args.jitter_ms) for host in (2, 3)}
    try:
        impairment |= dict(parse_impair(text) for text in args.impair)
    except ValueError as exc:
        p.error(str(exc))
    signal.signal(signal.SIGTERM, _terminated)
    return run_multihost(args.scenario, Path(args.out), impairment, extra)


if __name__ == "__main__":
    raise SystemExit(main())
