"""The minimum-time capture problem in symbolic form (CasADi): one home for the planner that solves it on line
(services/planner/moving) and the computed optimum that solves it offline (deploy/optimum.py).

State ``X = (x, y, theta, u_l, u_r)`` (axle midpoint, heading, wheel speeds), control ``a = (a_l, a_r)`` (wheel
accelerations)::

    v = (u_l + u_r) / 2,   omega = (u_r - u_l) / (2 b)                    (paper eq. 1-2, b = half-track)
    x' = v cos theta,  y' = v sin theta,  theta' = omega,  u_l' = a_l,  u_r' = a_r

Terminal set G (the capture service's ``graspable`` in symbolic form, numbers from capture_set.CaptureSet): with
the object in the base frame ``r = R(-theta)(o - p)`` and its velocity relative to the base
``u = R(-theta)(o' - v e_theta) - omega (-r_y, r_x)``, G holds when there are joints ``q`` with

    FK(q) = r,  |q_i| <= joint_limit,  |wrist(q) - mount| <= l1 + l2 - margin,
    elbow, wrist and grasp point x >= keep_out_x,   r_x >= object_min_x,   |u| >= min_rel_speed,
    -u . e_phi >= cos(max_phi_error) |u|,   phi = q1 + q2 + q3          (fingers within max_phi_error against u)

The object's path o(t) is a chain of legs of constant speed and turn rate (:func:`legs_path`): the true legs
for the optimum, legs fitted to the forecast (passed as parameters at solve time) for the planner.

This module imports CasADi: only the planner and deploy import it (the capture set's numbers are in
capture_set.py, which every process may import cheaply).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .capture_set import CaptureSet

NO_TIGHTENING = {"angle": 0.0, "length": 0.0, "speed": 0.0}


def unicycle(half_track: float) -> ca.Function:
    """f(X, a) = X' of the module doc."""
    X, a = ca.SX.sym("X", 5), ca.SX.sym("a", 2)
    v, w = (X[3] + X[4]) / 2, (X[4] - X[3]) / (2 * half_track)
    return ca.Function("f", [X, a], [ca.vertcat(v * ca.cos(X[2]), v * ca.sin(X[2]), w, a[0], a[1])])


def rk4(f: ca.Function, X, a, h, substeps: int):
    """X after h under constant a: ``substeps`` classical Runge-Kutta steps."""
    dt = h / substeps
    for _ in range(substeps):
        k1 = f(X, a)
        k2 = f(X + dt / 2 * k1, a)
        k3 = f(X + dt / 2 * k2, a)
        k4 = f(X + dt * k3, a)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def relative_state(X, o, o_dot, half_track: float):
    """The object in the base frame r and its velocity relative to the base u (module doc)."""
    x, y, th, ul, ur = (X[i] for i in range(5))
    v, w = (ul + ur) / 2, (ur - ul) / (2 * half_track)
    c, s = ca.cos(th), ca.sin(th)
    d = o - ca.vertcat(x, y)
    r = ca.vertcat(c * d[0] + s * d[1], -s * d[0] + c * d[1])
    dv = o_dot - v * ca.vertcat(c, s)
    u = ca.vertcat(c * dv[0] + s * dv[1], -s * dv[0] + c * dv[1]) - w * ca.vertcat(-r[1], r[0])
    return r, u


def graspable(r, u, q, cs: CaptureSet, tighten: dict | None = None):
    """G of the module doc as (equalities, inequalities >= 0) in r, u and the joints q (|q_i| <= limit: bounds).

    ``tighten`` moves each inequality inside its limit by an angle, a length and a speed, so that a solution
    applied per tick still meets it."""
    t = tighten or NO_TIGHTENING
    a1, a12, phi = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    elbow = ca.vertcat(cs.mount_x + cs.l1 * ca.cos(a1), cs.l1 * ca.sin(a1))
    wrist = elbow + cs.l2 * ca.vertcat(ca.cos(a12), ca.sin(a12))
    e_phi = ca.vertcat(ca.cos(phi), ca.sin(phi))
    grasp = wrist + cs.l3 * e_phi
    speed = ca.sqrt(ca.dot(u, u) + 1e-12)
    reach = cs.wrist_reach - t["length"]
    ineq = [
        speed - cs.min_rel_speed - t["speed"],
        r[0] - cs.object_min_x - t["length"],
        reach**2 - ((wrist[0] - cs.mount_x) ** 2 + wrist[1] ** 2),
        -ca.dot(u, e_phi) - math.cos(cs.max_phi_error - t["angle"]) * speed,
    ]
    ineq += [p[0] - cs.keep_out_x - t["length"] for p in (elbow, wrist, grasp)]
    return grasp - r, ca.vertcat(*ineq)


def legs_path(t, leg_t0, leg_starts, speeds, turn_rates):
    """Symbolic o(t), o'(t) of legs of constant speed s_k and turn rate w_k starting at times ``leg_t0`` from
    states ``leg_starts`` (x_k, y_k, h_k); the last leg goes on forever::

        o(t) = (x_k, y_k) + s_k tau (sinc-arc) = (x_k, y_k) + (s_k / w_k)(sin(h_k + w_k tau) - sin h_k,
                                                                      cos h_k - cos(h_k + w_k tau)),  tau = t - t_k

    Numbers or CasADi symbols alike (a planner passes the legs as parameters); a turn rate that is a number
    and zero takes the straight line, a symbolic one the arc written so that w_k -> 0 stays finite.
    """
    pos = vel = None
    for k in reversed(range(len(speeds))):
        (x, y, h), tau, s, w = leg_starts[k], t - leg_t0[k], speeds[k], turn_rates[k]
        hk = h + w * tau
        if isinstance(w, (int, float)) and abs(w) < 1e-9:
            pk = ca.vertcat(x + s * tau * ca.cos(h), y + s * tau * ca.sin(h))
        elif isinstance(w, (int, float)):
            pk = ca.vertcat(x + s / w * (ca.sin(hk) - ca.sin(h)), y - s / w * (ca.cos(hk) - ca.cos(h)))
        else:
            # chord of the arc: 2 sin(w tau / 2) / w = tau sinc(w tau / 2), along the mean heading h + w tau / 2
            half = w * tau / 2
            small = ca.fabs(half) < 1e-4
            safe = ca.if_else(small, 1.0, half)  # both branches are evaluated: keep the unused one finite
            chord = s * tau * ca.if_else(small, 1 - half**2 / 6, ca.sin(safe) / safe)
            pk = ca.vertcat(x + chord * ca.cos(h + half), y + chord * ca.sin(h + half))
        vk = s * ca.vertcat(ca.cos(hk), ca.sin(hk))
        if pos is None:
            pos, vel = pk, vk
        else:
            before = t < leg_t0[k + 1]
            pos, vel = ca.if_else(before, pk, pos), ca.if_else(before, vk, vel)
    return pos, vel


def turn_time(angle: float, rate: float, rate_max: float, accel: float) -> float:
    """Least time to turn by ``angle`` (rad, signed) and stop, from yaw rate ``rate``, with |omega| <= rate_max
    and |omega'| <= accel: brake first if turning the other way (or if even braking now overshoots, then come
    back), else accelerate to min(peak, rate_max) and brake, peak = sqrt(accel d + omega_0^2 / 2)."""
    d, w0 = abs(angle), min(rate if angle >= 0 else -rate, rate_max)  # the rate along the turn
    if w0 < 0.0:  # turning the other way: stop first, which adds the angle turned meanwhile
        return -w0 / accel + turn_time(d + w0 * w0 / (2 * accel), 0.0, rate_max, accel)
    if w0 * w0 / (2 * accel) > d:  # overshoots even braking now: stop, then come back from rest
        return w0 / accel + turn_time(w0 * w0 / (2 * accel) - d, 0.0, rate_max, accel)
    peak = math.sqrt(accel * d + w0 * w0 / 2)
    if peak <= rate_max:
        return (2 * peak - w0) / accel
    cruise = d - (2 * rate_max * rate_max - w0 * w0) / (2 * accel)
    return (2 * rate_max - w0) / accel + cruise / rate_max


def fastest_turn(angle: float, rate: float, rate_max: float, accel: float) -> float:
    """Of the two turns to heading change ``angle`` (mod 2 pi), the one a robot turning at ``rate`` ends first
    (``turn_time``): the short way, unless the robot already spins the long way fast enough."""
    short = math.remainder(angle, 2 * math.pi)
    long = short - math.copysign(2 * math.pi, short)
    return min((short, long), key=lambda a: turn_time(a, rate, rate_max, accel))


def straight_drive(pose, target_xy, T: float, n: int, stand_off: float, spin=None) -> tuple[np.ndarray, np.ndarray]:
    """The solvers' first guess (state ``X`` (n + 1, 5), accelerations (n, 2)): turn to the bearing of
    ``target_xy`` over the first third and drive straight to ``stand_off`` short of it, evenly over [0, T].

    The turn is the short way, or with ``spin`` = (yaw rate, rate_max, accel) the one ``fastest_turn`` picks: a
    robot found spinning (a search) that turns back against its spin starts its guess, and so the solver's
    basin, seconds late (seed 1211: the object found behind, 0.4 m away)."""
    x0, y0, th0 = (float(p) for p in pose[:3])
    bearing = math.atan2(target_xy[1] - y0, target_xy[0] - x0)
    dist = max(math.hypot(target_xy[0] - x0, target_xy[1] - y0) - stand_off, 0.0)
    s = np.linspace(0.0, 1.0, n + 1)
    turn = math.remainder(bearing - th0, 2 * math.pi) if spin is None else fastest_turn(bearing - th0, *spin)
    heading = th0 + turn * np.minimum(3 * s, 1.0)
    speed = np.full(n + 1, dist / T)
    X = np.column_stack([x0 + s * dist * math.cos(bearing), y0 + s * dist * math.sin(bearing), heading, speed, speed])
    return X, np.diff(X[:, 3:5], axis=0) / (T / n)
