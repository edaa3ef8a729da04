"""The computed optimum of an episode: the earliest capture found by minimum-time optimal control.

Pure: scenario numbers in (robot start pose, at rest or at the scenario's ``robot_twist``, the object's true legs,
the limits, the geometry, the capture service's parameters), an :class:`Optimum` out. Run after an episode, never
by a service.

Problem (SI units, radians; world frame x east, y north). State ``X = (x, y, theta, u_l, u_r)`` (axle midpoint,
heading, wheel speeds), control ``a = (a_l, a_r)`` (wheel accelerations)::

    v = (u_l + u_r) / 2,   omega = (u_r - u_l) / (2 b)                    (paper eq. 1-2, b = half-track)
    x' = v cos theta,  y' = v sin theta,  theta' = omega,  u_l' = a_l,  u_r' = a_r

    minimise T   subject to   |u_l|, |u_r| <= v_max,   |a_l|, |a_r| <= a_max,   X(0) = (pose0, u0)
                              G(X(T), o(T), o'(T)) holds                        (the arm can catch at T)

These are the limits ``services.common.wheels.limit`` applies per tick (wheel speeds in the box, each wheel's
change <= a_max dt; |v| <= v_max follows). The limiter holds each tick's wheel speeds u_k over the tick, with
|u_k - u_(k-1)| <= a_max dt from u_(-1) = u0 (0 at rest, else the wheel speeds of ``robot_twist``): the same
distance as the piecewise-linear u(t) through u((k + 1/2) dt) = u_k, which starts at |u(0) - u0| <= a_max dt / 2.
So the start is "at u0" in that sense, and the replay asks tick k for u((k + 1/2) dt). ``o(t)`` is the object's
true path: piecewise constant speed s_k and turn rate w_k from the leg starts (t_k, x_k, y_k, h_k),
``o(t) = (x_k, y_k) + (s_k / w_k)(sin(h_k + w_k tau) - sin h_k, cos h_k - cos(h_k + w_k tau))``, tau = t - t_k
(the straight line when w_k = 0).

Terminal condition G: :func:`services.capture.grasp.graspable` in symbolic form. With the object in the
base frame ``r = R(-theta)(o - p)`` and its velocity relative to the base ``u = R(-theta)(o' - v e_theta) -
omega (-r_y, r_x)`` (as ``closed_loop.is_capture``), G holds when there are arm joints ``q`` with

    FK(q) = r,  |q_i| <= joint_limit,  |wrist(q) - mount| <= l1 + l2 - margin,
    elbow, wrist and grasp point x >= keep_out_x,   r_x >= object_min_x,   |u| >= min_rel_speed,
    -u . e_phi >= cos(max_phi_error) |u|,   phi = q1 + q2 + q3          (fingers within max_phi_error against u)

which is exactly "the IK of r at some phi within max_phi_error of atan2(-u) is valid" that ``graspable``
searches on a 1 deg grid (``symbolic_graspable`` is tested against it). The joints are decision variables, so
both elbows are open to the solver. Each inequality is tightened by a small ``TIGHTEN`` so that the replay
below, which applies commands per tick, still meets it.

Gripper closing: the capture service starts closing T_c = (gripper_open - object_size) / gripper_speed = 0.25 s
*before* the object reaches the grasp point (controller.py, "grasp"), so the closing overlaps the object's entry
and the capture instant is the graspable instant; ``close_time`` (default 0) is added to the result for a
caller whose capture instant comes after a full close.

Transcription: multiple shooting, N intervals of h = T / N, piecewise-constant accelerations, RK4 with two
substeps per interval; CasADi builds it, IPOPT solves it from several starts: the run's own trajectory (if
given), and straight approaches timed at 1.2 and 1.6 times the oracle lower bound (from a spinning start, each
both the short way round and the way the spin makes quicker).

Check: every start's solution is replayed open loop through the project's own closed-loop simulator
(``deploy/evaluation/closed_loop.run_episode``: the per-tick wheel limiter ``services.common.wheels.limit``
behind ``stages.command.command``, the exact arc ``advance_arc``, and the capture test ``is_capture`` ->
``graspable`` at four substeps per tick). Only a replayed capture counts, and the earliest is ``time_s``. The
run's own recorded commands are replayed as a candidate too, so for a run of the same simulator
``time_s <= capture_time`` by construction.

What it guarantees: ``time_s`` is a *feasible* capture time (an upper bound on the true minimum). That nothing
earlier is feasible is not proven by IPOPT (a local solver); the proof of what is impossible is the oracle's
lower bound (deploy/evaluation/oracle.py), which is sound and lies below ``time_s`` (tested over random
scenarios); the gap between the two is the remaining uncertainty, and the multi-start spread (``starts``)
shows how local the winner is.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from deploy.evaluation.closed_loop import DT, Scenario, run_episode
from deploy.evaluation.oracle import lower_bound
from services.capture.controller import CaptureController
from services.common.capture_model import graspable, legs_path, relative_state, rk4, straight_drive, unicycle
from services.common.geometry import RobotGeometry, RobotLimits
from services.common.wheels import body_speeds, wheel_speeds
from services.planner.stages.command import command

N_INTERVALS = 60
RK4_SUBSTEPS = 2
TIGHTEN = {"angle": math.radians(0.5), "length": 0.002, "speed": 0.002}  # rad, m, m/s inside each limit
IPOPT = {"ipopt.print_level": 0, "print_time": 0, "ipopt.max_iter": 400, "ipopt.tol": 1e-6, "ipopt.sb": "yes"}


@dataclass(frozen=True)
class Start:
    """One initial guess: node times scaled to [0, T], states (N+1, 5), controls (N, 2), joints (3,)."""

    name: str
    T: float
    X: np.ndarray
    U: np.ndarray
    q: np.ndarray


@dataclass
class Optimum:
    """The result: ``time_s`` (None when no start replayed to a capture), the winner, and every start's fate."""

    time_s: float | None
    start: str | None
    close_time: float
    path: np.ndarray  # (K, 3) the winner's replayed robot poses per tick (t, x, y)
    starts: list[dict] = field(default_factory=list)  # name, solver status, T of the NLP, replayed time
    wall_s: float = 0.0


# ------------------------------------------------------------------ symbolic model -----------------------------
# The model has one home, services/common/capture_model.py, shared with the moving planner.


def object_path_sym(t, scenario: Scenario):
    """Symbolic o(t), o'(t) of the scenario's legs (the last leg goes on forever)."""
    t0, s0 = scenario._leg_starts()
    legs = scenario.legs
    return legs_path(t, list(t0), [tuple(float(a) for a in row) for row in s0], [leg.speed for leg in legs],
                     [leg.turn_rate for leg in legs])  # fmt: skip


def symbolic_graspable(r, u, q, controller: CaptureController, tighten: dict | None = None):
    """G of the module doc as (equalities, inequalities >= 0) for the capture service's own set."""
    return graspable(r, u, q, controller.capture_set, tighten)


# ------------------------------------------------------------------ the NLP ------------------------------------


def build_nlp(scenario: Scenario, limits: RobotLimits, controller: CaptureController, n: int = N_INTERVALS,
              t_min: float = 0.0, dt: float = DT):  # fmt: skip
    """The multiple-shooting NLP: decision vector w = (T, X_0..X_n, a_0..a_{n-1}, q), and its bounds."""
    T = ca.SX.sym("T")
    Xs = [ca.SX.sym(f"X{j}", 5) for j in range(n + 1)]
    As = [ca.SX.sym(f"a{j}", 2) for j in range(n)]
    q = ca.SX.sym("q", 3)
    f, h = unicycle(limits.half_track), T / n
    eq = [Xs[j + 1] - rk4(f, Xs[j], As[j], h, RK4_SUBSTEPS) for j in range(n)]
    o, o_dot = object_path_sym(T, scenario)
    r, u = relative_state(Xs[-1], o, o_dot, limits.half_track)
    g_eq, g_ineq = symbolic_graspable(r, u, q, controller, TIGHTEN)
    eq.append(g_eq)
    w = ca.vertcat(T, *Xs, *As, q)
    g = ca.vertcat(*eq, g_ineq)
    n_eq = sum(e.numel() for e in eq)
    lbg = np.r_[np.zeros(n_eq), np.zeros(g_ineq.numel())]
    ubg = np.r_[np.zeros(n_eq), np.full(g_ineq.numel(), np.inf)]
    x0, y0, th0 = scenario.robot_pose
    ul0, ur0 = start_wheels(scenario, limits)
    vm, am, jl = limits.v_max, limits.a_max, controller.geometry.joint_limit
    lbx = [max(t_min, DT)] + [-np.inf, -np.inf, -np.inf, -vm, -vm] * (n + 1) + [-am, -am] * n + [-jl] * 3
    ubx = [scenario.time_limit] + [np.inf, np.inf, np.inf, vm, vm] * (n + 1) + [am, am] * n + [jl] * 3
    # the run starts at u0; the limiter's first tick already moves each wheel by up to a_max dt (module doc)
    lbx[1:6] = [x0, y0, th0, ul0 - am * dt / 2, ur0 - am * dt / 2]
    ubx[1:6] = [x0, y0, th0, ul0 + am * dt / 2, ur0 + am * dt / 2]
    solver = ca.nlpsol("optimum", "ipopt", {"x": w, "f": T, "g": g}, IPOPT)
    return solver, {"lbx": np.array(lbx), "ubx": np.array(ubx), "lbg": lbg, "ubg": ubg}


def _pack(s: Start) -> np.ndarray:
    return np.r_[s.T, s.X.ravel(), s.U.ravel(), s.q]


def _unpack(w: np.ndarray, n: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    T, X = float(w[0]), w[1 : 1 + 5 * (n + 1)].reshape(n + 1, 5)
    U = w[1 + 5 * (n + 1) : 1 + 5 * (n + 1) + 2 * n].reshape(n, 2)
    return T, X, U, w[-3:]


# ------------------------------------------------------------------ starts -------------------------------------


def start_from_path(name: str, t, pose, wheels, n: int, half_track: float) -> Start:
    """A start from a trajectory sampled at times t: poses (K, 3) and wheel speeds (K, 2), resampled to n nodes."""
    t = np.asarray(t, dtype=float)
    tn = np.linspace(t[0], t[-1], n + 1)
    cols = [np.interp(tn, t, c) for c in (*np.asarray(pose, float).T, *np.asarray(wheels, float).T)]
    X = np.column_stack(cols)
    X[:, 2] = np.interp(tn, t, np.unwrap(np.asarray(pose, float)[:, 2]))
    U = np.diff(X[:, 3:5], axis=0) / ((t[-1] - t[0]) / n)
    return Start(name, float(t[-1] - t[0]), X, U, np.array([0.5, 1.0, 0.5]))


def start_wheels(scenario: Scenario, limits: RobotLimits) -> tuple[float, float]:
    """The wheel speeds (left, right) of the scenario's start twist (eq. 5)."""
    return wheel_speeds(*scenario.robot_twist, limits.half_track)


def straight_start(name: str, scenario: Scenario, limits: RobotLimits, T: float, n: int, stand_off: float = 0.4,
                   spin: bool = False) -> Start:  # fmt: skip
    """Turn to the bearing of o(T) and drive straight to ``stand_off`` short of it, evenly over [0, T]; the turn
    the short way, or with ``spin`` the way that ends first from the start's yaw rate (``fastest_turn``)."""
    rates = (scenario.robot_twist[1], limits.turn_rate_max, limits.turn_accel_max) if spin else None
    X, _ = straight_drive(scenario.robot_pose, scenario.object_state(T)[0][0], T, n, stand_off, spin=rates)
    X[0, 3:] = start_wheels(scenario, limits)  # from the start's wheel speeds (at rest: 0)
    return Start(name, T, X, np.diff(X[:, 3:5], axis=0) / (T / n), np.array([0.5, 1.0, 0.5]))


# ------------------------------------------------------------------ replay -------------------------------------


class WheelSchedule:
    """A planner that replays wheel speeds u(t) (piecewise linear through the nodes, then held) through the
    project's limiter: each tick asks for the schedule's mean over the tick, u((k + 1/2) dt)."""

    def __init__(self, t, wheels, limits: RobotLimits):
        self.t, self.wheels, self.limits = np.asarray(t, float), np.asarray(wheels, float), limits

    def plan(self, now, dt, robot, target):
        tm = now + dt / 2
        left, right = (float(np.interp(tm, self.t, self.wheels[:, i])) for i in (0, 1))
        v, omega = body_speeds(left, right, self.limits.half_track)
        return command("capture", v, omega, robot, self.limits, dt)


def replay(scenario: Scenario, t, wheels, limits: RobotLimits, geometry: RobotGeometry, dt: float = DT,
           slack: float = 2.0):  # fmt: skip
    """The schedule run open loop in closed_loop's simulator up to its end plus ``slack`` s: the Episode."""
    horizon = replace(scenario, time_limit=min(scenario.time_limit, float(t[-1]) + slack))
    return run_episode(WheelSchedule(t, wheels, limits), horizon, geometry, limits, dt=dt, record=True)


# ------------------------------------------------------------------ the optimum --------------------------------


def optimum(scenario: Scenario, limits: RobotLimits, geometry: RobotGeometry, run: dict | None = None,
            n: int = N_INTERVALS, close_time: float = 0.0, dt: float = DT) -> Optimum:  # fmt: skip
    """The earliest replay-verified capture over the starts (module doc).

    ``run``: the episode's own trajectory, ``{"t": (K,), "pose": (K, 3), "wheels": (K, 2)}`` (the wheel speeds
    applied over each tick), used as a start and replayed as a candidate itself.
    """
    wall = time.perf_counter()
    controller = CaptureController(geometry)
    tt = np.arange(0.0, scenario.time_limit + dt / 2, dt)
    xy, heading, _, _ = scenario.object_state(tt)
    # the oracle's wheel distance from the fastest wheel's speed: never less than the robot can cover (a bound)
    v0 = max(abs(u) for u in start_wheels(scenario, limits))
    lb = lower_bound(tt, xy, heading, scenario.robot_pose, v0, limits, geometry) or dt
    solver, bounds = build_nlp(scenario, limits, controller, n, t_min=lb, dt=dt)
    spins = (False, True) if scenario.robot_twist[1] != 0.0 else (False,)  # a spinning start: both ways round
    starts = [straight_start(f"straight x{f:g}{' spin' if spin else ''}", scenario, limits,
                             min(f * lb, scenario.time_limit), n, spin=spin)
              for spin in spins for f in (1.2, 1.6)]  # fmt: skip
    candidates: list[tuple[str, np.ndarray, np.ndarray]] = []  # name, node times, wheel speeds
    rows = []
    if run is not None and len(run["t"]) > 1:
        starts.insert(0, start_from_path("run", run["t"], run["pose"], run["wheels"], n, limits.half_track))
        tk = np.asarray(run["t"], float)
        candidates.append(("run (replayed)", tk - tk[0] + dt / 2, np.asarray(run["wheels"], float)))
    for s in starts:
        sol = solver(x0=_pack(s), **bounds)
        status = solver.stats()["return_status"]
        T, X, _, _ = _unpack(np.asarray(sol["x"]).ravel(), n)
        rows.append({"name": s.name, "status": status, "T_nlp": T})
        if solver.stats()["success"] or status == "Solved_To_Acceptable_Level":
            candidates.append((s.name, np.linspace(0.0, T, n + 1), X[:, 3:5]))
    best = None
    for name, t_nodes, wheels in candidates:
        ep = replay(scenario, t_nodes, wheels, limits, geometry, dt)
        t_cap = ep.capture_time if ep.captured else None
        row = next((r for r in rows if r["name"] == name), None)
        if row is None:
            rows.append(row := {"name": name})
        row["replay_s"] = t_cap
        if t_cap is not None and (best is None or t_cap < best[0]):
            best = (t_cap, name, np.array([p[:3] for p in ep.robot_path]))
    return Optimum(
        time_s=None if best is None else best[0] + close_time,
        start=None if best is None else best[1],
        close_time=close_time,
        path=np.zeros((0, 3)) if best is None else best[2],
        starts=rows,
        wall_s=time.perf_counter() - wall,
    )
