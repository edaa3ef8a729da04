"""The world process: binds :class:`sim.world.World` to the bus and owns the clock.

Lockstep: publish tick k (clock, robot_state, truth, camera, events), wait until the wheel, arm and pan/tilt
commands of tick k have arrived (the join of the node runtime, with receiver-side faults applied), apply them,
step, publish k+1. A tick whose commands do not come within ``clock.tick_timeout_s`` fails the run: the world
publishes a ``failure`` event naming the missing topics and their publishers and exits with status 1.

Realtime: tick k is published at wall time t0 + k * tick_s / rate; the commands that arrive during tick k's
interval are applied from tick k+1 on (a fixed-rate controller cannot act on a command before it has it, so the
exposure-to-actuation latency is at least one tick); a wheel watchdog stops the robot when commands stop coming.

Before tick 0 the world waits for every service's liveliness token, so nobody misses the start.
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
    """Publish the current tick's outputs; True when the episode has ended."""
    robot, frame, truth = world.observe()
    sc = ctx.scenario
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
    node.publish("robot_state", robot)
    node.publish("truth", truth)
    node.publish("camera", frame)
    for event in world.events():
        node.publish("event", event)
        _save_overview(ctx, world, event)
    node.last_tick = world.tick
    return world.done


def _save_overview(ctx: RunContext, world: World, event: Event) -> None:
    if ctx.artifacts is not None and event.kind in ("start", "capture"):
        world.save_overview(ctx.artifacts / f"overview_{event.kind}.png")


def _apply(node: Node, world: World, inbox: Inbox) -> None:
    """Apply the newest released command of each kind; without one the previous command stays.

    A command the world cannot apply (it raised) is counted by the node as a failed step and the previous command
    of that kind stays: no message stops the world.
    """
    for topic in ("wheel_cmd", "arm_cmd", "pan_tilt_cmd"):
        if msgs := inbox.get(topic):
            try:
                _APPLY[topic](world, msgs[-1])
            except Exception as exc:
                node.count_failure(world.tick, {topic: msgs[-1:]}, exc)


def _apply_wheels(world: World, cmd) -> None:
    world.command_wheels(cmd.left, cmd.right, exposure_stamp=cmd.exposure_stamp, received_stamp=world.now,
                         stamp=cmd.stamp)  # fmt: skip


_APPLY = {
    "wheel_cmd": _apply_wheels,
    "arm_cmd": lambda world, cmd: world.command_arm(
        list(cmd.joints), cmd.gripper, stamp=cmd.stamp, received_stamp=world.now
    ),
    "pan_tilt_cmd": lambda world, cmd: world.command_pan_tilt(cmd.pan, cmd.tilt),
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
        _apply(node, world, inbox)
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
    period = ctx.scenario.clock.tick_s / ctx.scenario.clock.rate
    watchdog = ctx.scenario.clock.watchdog_s
    t0 = time.monotonic()
    last_wheel = 0.0
    while not _publish_tick(ctx, node, world):
        inbox = node.collect_until(t0 + (world.tick + 1) * period)
        if node.stop.is_set():
            raise StopRequested
        # The commands arrived during this tick's interval, after it had begun with the previous ones: like a
        # fixed-rate motor controller, the world steps first and actuates them from the next tick on.
        world.step()
        _apply(node, world, inbox)
        if "wheel_cmd" in inbox:
            last_wheel = world.now
        elif world.now - last_wheel > watchdog:
            world.command_wheels(0.0, 0.0)
    return 0


def _idle(node: Node) -> None:
    """After the end: keep counting what still arrives (the last commands) and answering stats until stopped."""
    while not node.stop.is_set():
        node.drain(0.1)
