"""The world process: binds :class:`sim.world.World` to the bus and owns the clock.

Lockstep: publish tick k (clock, robot_state, truth, camera, events), wait until the wheel, arm and pan/tilt
commands of tick k have arrived (the join of the node runtime, with receiver-side faults applied), apply them,
step, publish k+1. A tick whose commands do not come within ``clock.tick_timeout_s`` fails the run: the world
publishes a ``failure`` event naming the missing topics and their publishers and exits with status 1.

Realtime: tick k is published at wall time t0 + k * tick_s / rate, and each of its physics substeps runs at its
own wall time: the wheel, arm and pan/tilt commands that arrived before a substep are applied from that substep
on (received at its sim time), as a motor controller would, so the exposure-to-actuation latency is what the
chain really takes, rounded up to a physics step; a wheel watchdog stops the robot when commands stop coming.

Before tick 0 the world waits for every service's liveliness token, so nobody misses the start. In lockstep a
service that dies is restarted by the launcher and rejoins at the tick the world holds (services/runtime/node.py):
the world just waits, up to ``clock.tick_timeout_s``, as for any late command.
"""

from __future__ import annotations

import logging
import time

from messages import Clock, Event, alive_pattern
from services.runtime.node import Inbox, Node, RunContext, StopRequested, install_signal_handlers

from .world import World

log = logging.getLogger("capture.world")


def main(ctx: RunContext) -> int:
    world = World(ctx.scenario, gui=ctx.gui, source=ctx.service)
    node = Node(ctx)
    install_signal_handlers(node.stop)
    try:
        if ctx.artifacts is not None:  # ~0.2 s of rendering, off the episode's clock
            world.save_overview(ctx.artifacts / "overview_start.png")
        if not _wait_for_services(node, ctx):
            return 0
        runner = _lockstep if node.lockstep else _realtime
        status = runner(ctx, node, world)
        if status == 0:
            _idle(node)  # keep answering stats until the launcher stops us
        return status
    except StopRequested:
        return 0
    finally:
        world.close()
        node.close()


def _wait_for_services(node: Node, ctx: RunContext) -> bool:
    wanted = set(ctx.graph.services) - {ctx.service}
    while not node.stop.is_set():
        alive = {str(r.ok.key_expr).rsplit("/", 1)[-1] for r in _liveliness(node, ctx) if r.ok is not None}
        if wanted <= alive:
            return True
        time.sleep(0.05)
    return False


def _liveliness(node: Node, ctx: RunContext):
    return node.session.liveliness().get(alive_pattern(ctx.run_id), timeout=1.0)


def _publish_tick(ctx: RunContext, node: Node, world: World) -> bool:
    """Publish the current tick's outputs; True when the episode has ended.

    The camera frame goes first and the robot state next: they start the tick's chain (perception, then the
    planner and the capture service); the clock and the truth are for the recording and realtime pacing.
    """
    node.last_tick = world.tick  # first: a restarted service that reads it will hear everything of this tick
    robot, frame, truth = world.observe()
    sc = ctx.scenario
    t = time.perf_counter()
    node.publish("camera", frame)
    node.publish("robot_state", robot)
    node.publish(
        "clock",
        Clock(
            tick=world.tick,
            stamp=world.now,
            source=ctx.service,
            tick_s=sc.clock.tick_s,
            mode=sc.clock.mode,
            time_limit_s=sc.time_limit_s,
        ),
    )
    node.publish("truth", truth)
    for event in world.events():
        node.publish("event", event)
        _save_overview(ctx, world, event)
    node.timing.published(time.perf_counter() - t)
    return world.done


def _save_overview(ctx: RunContext, world: World, event: Event) -> None:
    """The capture's overview image (the start's is drawn while the services start up: see main)."""
    if ctx.artifacts is not None and event.kind == "capture":
        world.save_overview(ctx.artifacts / f"overview_{event.kind}.png")


def _apply(node: Node, world: World, inbox: Inbox, stamp: float) -> None:
    """Apply the newest released command of each kind, received at sim time ``stamp``; without one the previous
    command stays.

    A command the world cannot apply (it raised) is counted by the node as a failed step and the previous command
    of that kind stays: no message stops the world.
    """
    for topic in ("wheel_cmd", "arm_cmd", "pan_tilt_cmd"):
        if msgs := inbox.get(topic):
            try:
                _APPLY[topic](world, msgs[-1], stamp)
            except Exception as exc:
                node.count_failure(world.tick, {topic: msgs[-1:]}, exc)


def _apply_wheels(world: World, cmd, stamp: float) -> None:
    world.command_wheels(cmd.left, cmd.right, exposure_stamp=cmd.exposure_stamp, received_stamp=stamp,
                         stamp=cmd.stamp)  # fmt: skip


_APPLY = {
    "wheel_cmd": _apply_wheels,
    "arm_cmd": lambda world, cmd, stamp: world.command_arm(
        list(cmd.joints), cmd.gripper, stamp=cmd.stamp, received_stamp=stamp
    ),
    "pan_tilt_cmd": lambda world, cmd, stamp: world.command_pan_tilt(cmd.pan, cmd.tilt),
}


def _lockstep(ctx: RunContext, node: Node, world: World) -> int:
    timeout = ctx.scenario.clock.tick_timeout_s
    started = node.timing.started()  # compute: apply, step, observe and publish; wait: the services' commands
    while not _publish_tick(ctx, node, world):
        node.timing.finished(started)
        inbox = node.wait_tick(world.tick, timeout=timeout)
        if inbox is None:
            return _fail(ctx, node, world)
        started = node.timing.started()
        _apply(node, world, inbox, world.now)
        world.step()
    node.timing.finished(started)
    return 0


def _fail(ctx: RunContext, node: Node, world: World) -> int:
    missing = node.missing(world.tick)
    who = ", ".join(f"{t} from {ctx.graph.publisher_of(t)}" for t in missing)
    reason = f"tick {world.tick} timed out after {ctx.scenario.clock.tick_timeout_s:g} s waiting for {who}"
    log.error(reason)
    node.publish("event", Event(tick=world.tick, stamp=world.now, source=ctx.service, kind="failure", reason=reason))
    return 1


def _realtime(ctx: RunContext, node: Node, world: World) -> int:
    """Tick k is published at t0 + k * period; its physics substeps run at their own wall times, each after
    applying what arrived before it (a motor controller acts within a physics step, not at the next tick)."""
    period = ctx.scenario.clock.tick_s / ctx.scenario.clock.rate
    watchdog = ctx.scenario.clock.watchdog_s
    t0 = time.monotonic()
    last_wheel, waited = 0.0, 0.0

    def arrivals(deadline: float, stamp: float) -> None:
        nonlocal last_wheel, waited
        began = time.perf_counter()
        inbox = node.collect_until(deadline)
        waited += time.perf_counter() - began
        if node.stop.is_set():
            raise StopRequested
        _apply(node, world, inbox, stamp)
        if "wheel_cmd" in inbox:
            last_wheel = stamp

    began = time.perf_counter()
    substep = period / world.substeps
    while not _publish_tick(ctx, node, world):
        start = t0 + world.tick * period
        world.step(lambda i, stamp, start=start: arrivals(start + i * substep, stamp))
        if world.now - last_wheel > watchdog:
            world.command_wheels(0.0, 0.0)
        world.observe()  # the next tick's observation (render included) before its time comes, not after
        arrivals(start + period, world.now)  # these take effect at the next tick's first substep
        now = time.perf_counter()
        node.timing.record(now - began - waited, waited)
        began, waited = now, 0.0
    return 0


def _idle(node: Node) -> None:
    """After the end: keep counting what still arrives (the last commands) and answering stats until stopped."""
    while not node.stop.is_set():
        node.drain(0.1)
