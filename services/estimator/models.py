"""Motion models of the moving object (paper section 3.1, eq. 9-13), SI units and radians.

The paper's state is x = [x, y, heading, speed, turn_rate] (m, m, rad, m/s, rad/s): the object moves along
its heading at ``speed`` while the heading changes at ``turn_rate`` (eq. 9-11), and speed and turn rate change
only by the random variations xi_v, xi_w (eq. 12-13). Integrated exactly over a step dt this is the constant
turn rate and velocity (CTRV) motion, an arc of radius speed / turn_rate:

    dx = v dt cos(heading + w dt/2) sinc(w dt/2)
    dy = v dt sin(heading + w dt/2) sinc(w dt/2)          sinc(u) = sin(u) / u
    d heading = w dt

(the chord of the arc, written so that the straight-line limit w -> 0 is built in, sinc(0) = 1: there is no
separate straight-line case and no v / w that blows up for small turn rates). The paper's eq. 9-10 are the
second-order Taylor expansion of these in dt; ``paper_predict`` implements them literally so tests can show how
close they are (the error is v w^2 dt^3 / 6, a few micrometres per 0.1 s step).

The process noise models xi_v and xi_w as white accelerations of spectral densities ``q_speed`` (m^2/s^3, the
speed random walk) and ``q_turn_rate`` (rad^2/s^3, the turn-rate random walk); ``ctrv_process_noise`` is the
exact discretisation of that noise through the model linearised at the step's start.

The constant-velocity (CV) model, state [x, y, vx, vy], is the baseline: it is what the turn-rate model buys
over. ``polar_state`` maps it (and any position/velocity estimate) to the paper's five states.

Every function taking ``dt`` accepts a float (one step; evaluated with ``math`` for speed, the filter's hot
path) or an array of step lengths from the same state (a predicted path; evaluated with numpy), and returns
one result per step length.
"""

from __future__ import annotations

import math

import numpy as np

X, Y, HEADING, SPEED, TURN_RATE = range(5)
STATE_DIM = 5
CV_DIM = 4
# Below this |w dt / 2| the derivative of sinc is taken from its series: the closed form cancels badly there.
_SMALL_HALF_TURN = 1e-4
HEADING_VAR_MAX = math.pi**2 / 3.0  # rad^2, the variance of a heading uniform on the circle


def _ops(dt):
    """(dt, math) for one step (math is several times faster on floats), (dt, numpy) for an array of them."""
    if isinstance(dt, np.ndarray) and dt.ndim:
        return dt, np
    return float(dt), math


def _sinc(u, xp):
    if xp is math:
        return math.sin(u) / u if u != 0.0 else 1.0
    return np.sinc(u / np.pi)


def _dsinc(u, xp):
    """d sinc(u) / du; series -u/3 + u^3/30 near 0, where (cos u - sinc u) / u loses all its digits."""
    if xp is math:
        return -u / 3.0 + u**3 / 30.0 if abs(u) < _SMALL_HALF_TURN else (math.cos(u) - math.sin(u) / u) / u
    series = -u / 3.0 + u**3 / 30.0
    small = np.abs(u) < _SMALL_HALF_TURN
    safe = np.where(small, 1.0, u)
    return np.where(small, series, (np.cos(safe) - np.sin(safe) / safe) / safe)


_BASES = {
    (dim, identity): np.eye(dim) if identity else np.zeros((dim, dim))
    for dim in (CV_DIM, STATE_DIM)
    for identity in (True, False)
}
_BASE_LISTS = {key: base.ravel().tolist() for key, base in _BASES.items()}


def _matrix(dt, entries, dim=STATE_DIM, identity=True, symmetric=False):
    """Assemble a (dim, dim) matrix, or (N, dim, dim) for N step lengths, from {(row, col): value} entries.

    ``symmetric``: the entries are one triangle, mirrored into the other.
    """
    if not isinstance(dt, np.ndarray):
        # one step: fill a Python list and convert once (numpy's per-element writes cost more than the maths)
        flat = _BASE_LISTS[dim, identity].copy()
        for (i, j), value in entries.items():
            flat[i * dim + j] = value
            if symmetric:
                flat[j * dim + i] = value
        m = np.array(flat)
        m.shape = (dim, dim)
        return m
    m = np.repeat(_BASES[dim, identity][None], len(dt), axis=0)
    view = m.transpose(1, 2, 0)  # view[i, j] is entry (i, j) of every step
    for (i, j), value in entries.items():
        view[i, j] = value
        if symmetric:
            view[j, i] = value
    return m


def _unpack(x):
    """State as five Python floats (math on numpy scalars is several times slower)."""
    if isinstance(x, np.ndarray) and x.shape == (STATE_DIM,) and x.dtype == np.float64:
        return x.tolist()  # the filters' own states: skip the conversions
    return np.asarray(x, dtype=float).reshape(STATE_DIM).tolist()


def ctrv_predict(x, dt):
    """Exact CTRV prediction of state ``x`` (5,) over ``dt`` (eq. 9-13 integrated in closed form).

    Returns (5,) for a float dt, (N, 5) for an array of N step lengths. Heading is not wrapped: it stays
    continuous so that filter residuals and sigma-point means never see a 2 pi jump.
    """
    px, py, heading, v, w = _unpack(x)
    dt, xp = _ops(dt)
    half, s, c, sn = _arc_terms(heading, v, w, dt, xp)
    chord = v * dt * s
    dx, dy = chord * c, chord * sn
    if xp is math:
        return np.array([px + dx, py + dy, heading + 2.0 * half, v, w])
    out = np.tile([px, py, heading, v, w], (len(dt), 1))
    out[:, X] += dx
    out[:, Y] += dy
    out[:, HEADING] += 2.0 * half
    return out


def _arc_terms(heading, v, w, dt, xp):
    """The quantities ctrv_predict and ctrv_jacobian share: half turn, sinc, and the midpoint direction."""
    half = 0.5 * w * dt
    s = _sinc(half, xp)
    return half, s, xp.cos(heading + half), xp.sin(heading + half)


def _jacobian_entries(v, dt, half, s, c, sn, xp):
    """The entries of ``ctrv_jacobian`` that differ from the identity."""
    ds = _dsinc(half, xp)
    return {
        (X, HEADING): -v * dt * sn * s,
        (Y, HEADING): v * dt * c * s,
        (X, SPEED): dt * c * s,
        (Y, SPEED): dt * sn * s,
        # chain rule through both the midpoint heading (d/dw = dt/2) and sinc(w dt/2)
        (X, TURN_RATE): 0.5 * v * dt * dt * (c * ds - sn * s),
        (Y, TURN_RATE): 0.5 * v * dt * dt * (sn * ds + c * s),
        (HEADING, TURN_RATE): dt,
    }


def ctrv_jacobian(x, dt):
    """Analytic Jacobian d ctrv_predict / dx at ``x`` (the EKF's Phi_k of eq. 14, 17): (5, 5) or (N, 5, 5)."""
    _, _, heading, v, w = _unpack(x)
    dt, xp = _ops(dt)
    half, s, c, sn = _arc_terms(heading, v, w, dt, xp)
    return _matrix(dt, _jacobian_entries(v, dt, half, s, c, sn, xp))


def ctrv_process_noise(x, dt, q_speed: float, q_turn_rate: float):
    """Process noise Q(dt) of eq. 18 for the random walks xi_v, xi_w of eq. 12-13: (5, 5) or (N, 5, 5).

    Speed v and turn rate w are driven by white noise of spectral densities ``q_speed`` (m^2/s^3) and
    ``q_turn_rate`` (rad^2/s^3). Over a step, the speed noise integrates once more into the along-track
    position; the turn-rate noise integrates into heading and, through heading, into the cross-track position
    (scaled by speed). Each chain is the exact discrete covariance of an integrated random walk:

        speed chain [along, v]:            q_v * [[dt^3/3, dt^2/2], [dt^2/2, dt]]
        turn chain  [cross/v, heading, w]: q_w * [[dt^5/20, dt^4/8, dt^3/6], [., dt^3/3, dt^2/2], [., ., dt]]

    rotated into x-y by the step's start heading (the first-order linearisation, w dt << 1).
    """
    _, _, heading, v, _ = _unpack(x)
    dt, xp = _ops(dt)
    return _matrix(dt, _noise_entries(heading, v, dt, q_speed, q_turn_rate, xp), identity=False, symmetric=True)


def _noise_entries(heading, v, dt, q_speed, q_turn_rate, xp):
    """Upper triangle of ``ctrv_process_noise``."""
    ca, sa = xp.cos(heading), xp.sin(heading)  # along-track unit vector; cross-track is (-sa, ca)
    d2, d3, d4, d5 = dt**2, dt**3, dt**4, dt**5
    qv, qw = q_speed, q_turn_rate
    along, cross = qv * d3 / 3.0, qw * v * v * d5 / 20.0
    return {
        (X, X): along * ca * ca + cross * sa * sa,
        (Y, Y): along * sa * sa + cross * ca * ca,
        (X, Y): (along - cross) * ca * sa,
        (X, SPEED): qv * d2 / 2.0 * ca,
        (Y, SPEED): qv * d2 / 2.0 * sa,
        (X, HEADING): -qw * v * d4 / 8.0 * sa,
        (Y, HEADING): qw * v * d4 / 8.0 * ca,
        (X, TURN_RATE): -qw * v * d3 / 6.0 * sa,
        (Y, TURN_RATE): qw * v * d3 / 6.0 * ca,
        (HEADING, HEADING): qw * d3 / 3.0,
        (HEADING, TURN_RATE): qw * d2 / 2.0,
        (SPEED, SPEED): qv * dt,
        (TURN_RATE, TURN_RATE): qw * dt,
    }


def ctrv_step(x, dt: float, q_speed: float, q_turn_rate: float):
    """One EKF prediction step's model terms at once: (ctrv_predict, ctrv_jacobian, ctrv_process_noise).

    The same formulas (and so bit for bit the same numbers) as the three functions called separately, for one
    float ``dt``; the state is unpacked and the shared trigonometry evaluated once (the filter's hot path).
    """
    px, py, heading, v, w = _unpack(x)
    dt = float(dt)
    half, s, c, sn = _arc_terms(heading, v, w, dt, math)
    chord = v * dt * s
    x_new = np.array([px + chord * c, py + chord * sn, heading + 2.0 * half, v, w])
    Phi = _matrix(dt, _jacobian_entries(v, dt, half, s, c, sn, math))
    Q = _matrix(dt, _noise_entries(heading, v, dt, q_speed, q_turn_rate, math), identity=False, symmetric=True)
    return x_new, Phi, Q


def paper_predict(x, dt: float):
    """The paper's eq. 9-13 taken literally (right-hand sides of eq. 9-10): second-order Taylor form in dt.

    eq. 9:  dx = v cos(heading) dt - 1/2 w v sin(heading) dt^2
    eq. 10: dy = v sin(heading) dt + 1/2 w v cos(heading) dt^2
    eq. 11: d heading = w dt;   eq. 12-13: speed and turn rate unchanged in the mean.
    """
    px, py, heading, v, w = _unpack(x)
    c, s = math.cos(heading), math.sin(heading)
    return np.array(
        [
            px + v * c * dt - 0.5 * w * v * s * dt * dt,
            py + v * s * dt + 0.5 * w * v * c * dt * dt,
            heading + w * dt,
            v,
            w,
        ]
    )


def cv_transition(dt):
    """Constant-velocity transition for state [x, y, vx, vy]: (4, 4) or (N, 4, 4)."""
    dt, _ = _ops(dt)
    return _matrix(dt, {(0, 2): dt, (1, 3): dt}, dim=CV_DIM)


def cv_process_noise(dt, q_accel: float):
    """White-acceleration noise of spectral density ``q_accel`` (m^2/s^3) per axis, exactly discretised."""
    dt, _ = _ops(dt)
    a, b, c = q_accel * dt**3 / 3.0, q_accel * dt**2 / 2.0, q_accel * dt
    upper = {(0, 0): a, (1, 1): a, (0, 2): b, (1, 3): b, (2, 2): c, (3, 3): c}
    return _matrix(dt, upper, dim=CV_DIM, identity=False, symmetric=True)


def polar_state(x_cv, P_cv, turn_rate: float, turn_rate_var: float):
    """Map a position/velocity estimate [x, y, vx, vy] with covariance (4, 4) to the paper's five states.

    heading = atan2(vy, vx), speed = |v|; covariance by the Jacobian of that map (first order). Turn rate is
    not observable from a position and a velocity, so it is set to ``turn_rate`` with ``turn_rate_var``,
    uncorrelated. Used to initialise the turn-rate filters and to report the CV filter in the common format.
    """
    px, py, vx, vy = np.asarray(x_cv, dtype=float).tolist()
    speed = math.hypot(vx, vy)
    # a standing object has no heading: keep the Jacobian finite, its (huge) variance says "unknown"
    safe = max(speed, 1e-9)
    J = np.zeros((STATE_DIM, CV_DIM))
    J[X, 0] = J[Y, 1] = 1.0
    J[HEADING, 2:] = (-vy / safe**2, vx / safe**2)
    J[SPEED, 2:] = (vx / safe, vy / safe)
    P = J @ P_cv @ J.T
    if P[HEADING, HEADING] > HEADING_VAR_MAX:
        # near standstill the linearised heading variance (~ var v / speed^2) is meaningless and wrecks P's
        # conditioning: scale its row and column down to a uniform heading's (a congruence D P D: P stays PSD)
        s = math.sqrt(HEADING_VAR_MAX / P[HEADING, HEADING])
        P[HEADING, :] *= s
        P[:, HEADING] *= s
    P[TURN_RATE, TURN_RATE] = turn_rate_var
    return np.array([px, py, math.atan2(vy, vx), speed, turn_rate]), 0.5 * (P + P.T)  # J P J^T rounds asymmetric
