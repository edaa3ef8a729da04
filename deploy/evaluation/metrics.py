"""Metrics of one episode against ground truth, computed from the recording (never inside a service).

Every figure is a function of message contents joined on ``tick`` (never of arrival order or wall time), so a
lockstep run with the same seed gives the same figures.

- perception: ``found_rate`` = found detections / frames; ``ground_rmse_m`` = RMS distance between a found
  detection's ground point and the object's true position at that frame's exposure tick; ``first_found_s`` the
  stamp of the first found detection (what the search cost: the oracle bound knows the object from t = 0);
  ``in_view_frames`` the frames whose truth shows the object in the image (``Truth.object_pixel``: some of its
  pixels in the render's segmentation mask, so not wholly hidden by the arm; its centre projected inside the
  image in model mode) and ``found_rate_in_view`` the found rate over those frames: a miss there is
  perception's, a miss elsewhere the camera's pointing. A partly occluded object counts as in view.
- estimator (over estimates whose status is tracking or coasting): ``pos_rmse_m`` position error at the
  estimate's stamp; ``pred1s_rmse_m`` error of the predicted path 1 s ahead (interpolated) against the truth 1 s
  later; ``nees_mean`` mean of e^T P^-1 e over the 5-state [x, y, heading, speed, turn_rate] (heading wrapped);
  ``nees_mean_free`` the same over the estimates of free motion only: no contact between the robot and the
  object (``Truth.object_contact``) within the last ``CONTACT_MEMORY_S``, the time a push takes to leave the
  track (a pushed object follows no motion model the filter has; ``contact_s`` says how long it was touched);
  ``counters`` the estimator's own totals at its last estimate (``gated_out``: measurements the NIS gate
  refused; ``filter_errors``, ``node_errors``: errors caught, each re-initiating the track; ``refused``: bad input).
- ``longest_stall_s``: the longest the object stayed within the arm's reach uncaught (:func:`longest_stall`).
- latency: exposure of the camera frame behind the applied wheel command to the sim time the world applied it,
  one sample per distinct command, in ms.
"""

from __future__ import annotations

import math

import numpy as np

from messages import Estimate, RobotState, Truth
from services.common.forecast import CONFIRMED_STATUSES, ObjectPath, TargetForecast
from services.common.geometry import RobotGeometry
from services.common.planar import wrap_scalar
from sim.object_motion import ScheduledPath


def _rms(errors: list[float]) -> float | None:
    return float(math.sqrt(np.mean(np.square(errors)))) if errors else None


def truth_by_tick(truth: list[Truth]) -> dict[int, Truth]:
    return {t.tick: t for t in truth}


def path_length(truth: list[Truth]) -> float:
    xy = np.array([[t.robot_x, t.robot_y] for t in sorted(truth, key=lambda t: t.tick)])
    if len(xy) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


def perception_metrics(detections, truth: dict[int, Truth]) -> dict:
    if not detections:
        return {"found_rate": None, "ground_rmse_m": None, "frames": 0, "first_found_s": None,
                "in_view_frames": 0, "found_rate_in_view": None}  # fmt: skip
    found = [d for d in detections if d.found and d.x is not None]
    errors = [math.hypot(d.x - truth[d.tick].object_x, d.y - truth[d.tick].object_y) for d in found if d.tick in truth]
    in_view = [d for d in detections if d.tick in truth and truth[d.tick].object_pixel is not None]
    found_in_view = sum(d.found and d.x is not None for d in in_view)
    return {
        "found_rate": len(found) / len(detections),
        "in_view_frames": len(in_view),
        "found_rate_in_view": found_in_view / len(in_view) if in_view else None,
        "ground_rmse_m": _rms(errors),
        "frames": len(detections),
        "first_found_s": min((d.stamp for d in found), default=None),
    }


CONTACT_MEMORY_S = 1.0  # s after a contact during which the track is still settling from the push


def free_motion_ticks(truth: dict[int, Truth], tick_s: float) -> set[int]:
    """Ticks with no robot-object contact in the last ``CONTACT_MEMORY_S`` (the object moved only by its motor)."""
    memory = round(CONTACT_MEMORY_S / tick_s)
    free, last_contact = set(), None
    for tick in sorted(truth):
        if truth[tick].object_contact or truth[tick].captured:
            last_contact = tick
        elif last_contact is None or tick - last_contact > memory:
            free.add(tick)
    return free


def truth_state(t: Truth) -> np.ndarray:
    """The object's true state [x, y, heading, speed, turn rate], the estimator's state vector (eq. 9-13)."""
    return np.array([t.object_x, t.object_y, t.object_heading, t.object_speed, t.object_turn_rate])


def _nees(e: Estimate, t: Truth) -> float | None:
    err = np.asarray(e.state) - truth_state(t)
    err[2] = wrap_scalar(err[2])
    cov = np.asarray(e.cov).reshape(5, 5)
    try:
        return float(err @ np.linalg.solve(cov, err))
    except np.linalg.LinAlgError:
        return None


def predicted_position(e: Estimate, when: float) -> np.ndarray:
    """Where the estimate says the object is at ``when``: the services' own forecast reader."""
    forecast = TargetForecast.from_estimate(e, CONFIRMED_STATUSES)
    return ObjectPath.from_forecast(forecast, when).at(when)[0]


def estimator_metrics(estimates: list[Estimate], truth: dict[int, Truth], tick_s: float) -> dict:
    pos, pred, nees, nees_free = [], [], [], []
    ahead = round(1.0 / tick_s)
    free = free_motion_ticks(truth, tick_s)
    for e in estimates:
        if e.status not in CONFIRMED_STATUSES or e.tick not in truth:
            continue
        t = truth[e.tick]
        pos.append(math.hypot(e.state[0] - t.object_x, e.state[1] - t.object_y))
        if (n := _nees(e, t)) is not None:
            nees.append(n)
            if e.tick in free:
                nees_free.append(n)
        later = truth.get(e.tick + ahead)
        if later is not None:
            p = predicted_position(e, later.stamp)
            pred.append(math.hypot(p[0] - later.object_x, p[1] - later.object_y))
    return {
        "pos_rmse_m": _rms(pos),
        "pred1s_rmse_m": _rms(pred),
        "nees_mean": float(np.mean(nees)) if nees else None,
        "nees_mean_free": float(np.mean(nees_free)) if nees_free else None,
        "contact_s": sum(t.object_contact for t in truth.values()) * tick_s,
        "tracked_ticks": len(pos),
        "counters": dict(max(estimates, key=lambda e: e.tick).counters) if estimates else {},
    }


def latency_ms(robot_states: list[RobotState]) -> dict:
    samples = {
        (r.cmd_exposure_stamp, r.cmd_received_stamp)
        for r in robot_states
        if r.cmd_exposure_stamp is not None and r.cmd_received_stamp is not None
    }
    ms = [1000.0 * (received - exposure) for exposure, received in samples]
    if not ms:
        return {"p50": None, "p99": None, "samples": 0}
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "samples": len(ms)}


HOPS = (("camera", "detection"), ("detection", "estimate"), ("estimate", "wheel_cmd"), ("camera", "wheel_cmd"))


def hop_latency_ms(by_topic: dict, walls: dict) -> dict:
    """Wall-clock latency of each hop of the chain, joined on tick, as the launcher saw the messages arrive.

    One clock (the launcher's) times every arrival, so hops are comparable even across hosts; in lockstep they
    measure compute and transport, in realtime also the waiting of each service for its trigger.
    """
    first_wall = {}
    for topic in {t for hop in HOPS for t in hop}:
        seen: dict[int, float] = {}
        for msg, wall in zip(by_topic.get(topic, []), walls.get(topic, []), strict=True):
            seen.setdefault(msg.tick, wall)
        first_wall[topic] = seen
    out = {}
    for a, b in HOPS:
        ms = [1000.0 * (wb - first_wall[a][k]) for k, wb in first_wall[b].items() if k in first_wall[a]]
        ms = [x for x in ms if x >= 0.0]
        out[f"{a}->{b}"] = (
            {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "samples": len(ms)}
            if ms
            else {"p50": None, "p99": None, "samples": 0}
        )
    return out


def min_base_gap(truth: list[Truth], geometry: RobotGeometry) -> float | None:
    """Closest the robot's base came to the object on this run, m (negative: it drove into it)."""
    if not truth:
        return None
    t = [m for m in truth if not m.captured]  # a held object rides in the gripper, by the base
    if not t:
        return None
    gaps = geometry.base_gap(
        np.array([m.robot_x for m in t]),
        np.array([m.robot_y for m in t]),
        np.array([m.robot_heading for m in t]),
        np.array([[m.object_x, m.object_y] for m in t]),
    )
    return float(np.min(gaps))


def longest_stall(truth: list[Truth], geometry: RobotGeometry, tick_s: float) -> float:
    """The longest the object stayed within the arm's reach of the axle (``reach_max``) uncaught, s.

    A capture takes about a second from the object coming within reach; longer is a stall (the capture issue's
    criterion: none over 5 s): a finger against its flank, the robot driving beside it. The planners' progress
    rule watches the same distance (services/planner/moving/planner.py, NEAR_STALL). Each tick within reach
    counts ``tick_s``; the stretch ends when the object leaves reach or is caught.
    """
    longest = run = 0
    for m in sorted(truth, key=lambda m: m.tick):
        near = not m.captured and math.hypot(m.object_x - m.robot_x, m.object_y - m.robot_y) <= geometry.reach_max
        run = run + 1 if near else 0
        longest = max(longest, run)
    return longest * tick_s


def scheduled_object(scenario, times) -> tuple[np.ndarray, np.ndarray]:
    """The undisturbed object at ``times``: positions (n, 2) and headings on the scenario's scheduled path."""
    path = ScheduledPath(scenario.object_pose, scenario.object_legs)
    states = [path.state(t) for t in times]
    return np.array([[s.x, s.y] for s in states]).reshape(-1, 2), np.array([s.heading for s in states])


def lower_bound_s(scenario, truth: list[Truth]) -> float | None:
    """The oracle lower bound on the capture time (docs/architecture.md) on the scenario's *scheduled* object path.

    The object is a body a robot can push (sim/object_motion.py); the bound is on the undisturbed object, the
    scenario's schedule sampled at the run's ticks, so nothing the robot does to the object moves the bound.
    From the truth it takes only the ticks' times and the robot's start.

    The heading term is switched off (``heading_allowance = pi``): the robot as built catches with a 3R arm
    whose wrist turns the open fingers against the object's motion at any base heading (a tail chase included),
    so the arm can take up the whole heading change and only the reach term is admissible for it.
    """
    from deploy.evaluation.oracle import lower_bound

    ordered = sorted(truth, key=lambda t: t.tick)
    if len(ordered) < 2:
        return None
    start = ordered[0]
    times = [t.stamp for t in ordered]
    xy, heading = scheduled_object(scenario, times)
    return lower_bound(
        times,
        xy,
        heading,
        (start.robot_x, start.robot_y, start.robot_heading),
        abs(start.robot_v),
        scenario.limits,
        scenario.geometry,
        heading_allowance=math.pi,
    )


def run_path(ordered: list[Truth]) -> dict:
    """The robot's path over these truth messages (in tick order), in ``deploy.optimum.optimum``'s ``run`` form:
    times from the first one, poses, and the wheel speeds applied over each tick."""
    t0 = ordered[0].stamp
    return {
        "t": np.array([t.stamp - t0 for t in ordered]),
        "pose": np.array([[t.robot_x, t.robot_y, t.robot_heading] for t in ordered]),
        "wheels": np.array([[t.wheel_left, t.wheel_right] for t in ordered]),
    }


def optimum_of_run(scenario, truth: list[Truth]):
    """The computed optimum (deploy/optimum.py) for this run: the earliest replay-verified minimum-time capture
    from the run's true start, knowing the object's true legs, with the run's own path as one start.

    Runs after the episode in the run's own process (so a bench's episodes stay parallel): 1.2 s of CPU per
    episode median, 2.5 s at most on 20 random scenarios (three IPOPT solves of the N = 60 multiple-shooting
    problem and four replays); a 60 s uncaught run's own path makes the longest replays.
    """
    from deploy.evaluation.closed_loop import Scenario as LoopScenario
    from deploy.optimum import optimum

    ordered = sorted(truth, key=lambda t: t.tick)
    if len(ordered) < 2:
        return None
    start, t0 = ordered[0], ordered[0].stamp
    loop = LoopScenario((start.robot_x, start.robot_y, start.robot_heading), scenario.object_pose,
                        tuple(scenario.object_legs), time_limit=scenario.time_limit_s)  # fmt: skip
    result = optimum(loop, scenario.limits, scenario.geometry, run=run_path(ordered), dt=scenario.clock.tick_s)
    if result.time_s is not None:
        result.time_s += t0  # on the run's clock, like capture_time_s
    return result
