"""Interacting multiple model (IMM) on the CTRV model: a steady mode and a manoeuvring one (eq. IMM1-IMM5).

The object drives legs: seconds of constant speed and turn rate, then suddenly a new pair (the hard generator
steps by up to 0.16 m/s and 50 deg/s; the robot pushes it). One random walk (eq. 12-13) cannot fit both: small
enough for a leg, it is sure of a state that is no longer true after a step; large enough for the steps, it
doubts every steady leg (docs/estimator.md, "IMM"). The IMM (Blom & Bar-Shalom 1988; Bar-Shalom, Li &
Kirubarajan 2001, 11.6.6) runs the same CTRV EKF twice, with process noise s_1 Q (steady, ``imm_steady_scale``)
and s_2 Q (manoeuvre, ``imm_manoeuvre_scale``), and weighs them by how well each predicts the measurements.

Switching is a continuous-time Markov chain: onset rate a (steady -> manoeuvre), settle rate b (back), so over
dt (the exact transition probabilities of the two-state chain, whatever the spacing of the events)

    p_12 = a / (a + b) (1 - exp(-(a + b) dt)),   p_21 = b / (a + b) (1 - exp(-(a + b) dt))          (IMM1)

Each prediction mixes, then predicts each mode with its own noise:

    c_j = sum_i p_ij mu_i,   mu_i|j = p_ij mu_i / c_j                                                 (IMM2)
    x0_j = sum_i mu_i|j x_i,   P0_j = sum_i mu_i|j (P_i + (x_i - x0_j)(x_i - x0_j)^T),   mu <- c        (IMM3)

Each correction corrects each mode (eq. 20-22) and weighs it by its innovation's likelihood:

    mu_j <- mu_j N(z - H x_j; 0, H P_j H^T + R) / sum_i (same)                                        (IMM4)

Every consumer reads the mixture's moments:

    x = sum_j mu_j x_j,   P = sum_j mu_j (P_j + (x_j - x)(x_j - x)^T)                                  (IMM5)

whose spread-of-means term is what keeps P honest right after a step, while the modes disagree. Or
(``imm_output`` "steady") the steady mode's state, the filter the loop was built on, with the covariance of its
error under the mixture, its mean square error about the steady state

    x = x_1,   P = P_mix + (x_mix - x_1)(x_mix - x_1)^T                                             (IMM6)

so the forecast the planner reads moves as the steady filter's does while the stated uncertainty knows of the
manoeuvre the other mode sees. Two states that
differ only by the speed's sign (h + pi, -v: the same motion, ``filters._CtrvFilter.output``) or a heading by
2 pi are the same: each mode is put on the reference mode's branch and turn before any sum (``_aligned``).

The filter is a stateless worker like the others: its "state" packs the mixture and the modes,
x = [x (5), x_1, x_2, mu_1, mu_2] (17,) and P = blockdiag(P, P_1, P_2) (15, 15). The first block is the
mixture's, so the track's gate, lost test, contact test and adaptive R, which read x[:2] and P[:2, :2], see
the IMM's combined estimate without knowing it is one.
"""

from __future__ import annotations

import math

import numpy as np

from .config import IMM_OUTPUTS
from .filters import CtrvEKF, quadratic_2x2
from .models import HEADING, SPEED, STATE_DIM

N_MODES = 2
STEADY = 0  # mode 1 of the docstring; the manoeuvring mode is 1 here
_MU = slice((N_MODES + 1) * STATE_DIM, (N_MODES + 1) * STATE_DIM + N_MODES)
MU_FLOOR = 1e-12  # a mode's probability is kept above this, so a mode never dies of underflow


def _block(j: int) -> slice:
    """Where mode j (0-based) sits in the packed state; the mixture is block -1 (slice 0:5)."""
    return slice((j + 1) * STATE_DIM, (j + 2) * STATE_DIM)


_BLOCKS = tuple(_block(j) for j in range(N_MODES))


def transition(dt: float, onset_rate: float, settle_rate: float) -> np.ndarray:
    """(IMM1): p_ij, the probability of mode j at t + dt given mode i at t (rows sum to 1)."""
    total = onset_rate + settle_rate
    decay = 1.0 - math.exp(-total * dt) if total > 0.0 else 0.0
    p12 = onset_rate / total * decay if total > 0.0 else 0.0
    p21 = settle_rate / total * decay if total > 0.0 else 0.0
    return np.array([[1.0 - p12, p12], [p21, 1.0 - p21]])


def _aligned(x: np.ndarray, P: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, P) written on ``ref``'s speed branch (O1 when the speeds' signs differ) and within pi of its heading."""
    if x.item(SPEED) * ref.item(SPEED) < 0.0:
        x, P = x.copy(), P.copy()
        x[HEADING] += math.pi
        x[SPEED] = -x[SPEED]
        P[SPEED, :] *= -1.0
        P[:, SPEED] *= -1.0
    turns = round((x.item(HEADING) - ref.item(HEADING)) / (2.0 * math.pi))
    if turns:
        x = x.copy()
        x[HEADING] -= 2.0 * math.pi * turns
    return x, P


def moments(weights, xs, Ps, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sum_i w_i x_i and sum_i w_i (P_i + d_i d_i^T), d_i = x_i - mean, each mode aligned to ``ref`` (IMM3, IMM5).

    For two modes (weights summing to 1) the spread term is w_1 w_2 (x_2 - x_1)(x_2 - x_1)^T: one outer product.
    """
    (x1, P1), (x2, P2) = (_aligned(x, P, ref) for x, P in zip(xs, Ps))
    w1, w2 = float(weights[0]), float(weights[1])
    d = x2 - x1
    mean = x1 + w2 * d
    cov = w1 * P1 + w2 * P2
    cov += (w1 * w2) * (d[:, None] * d[None, :])
    return mean, cov


class ImmCtrv:
    """The two-mode IMM above on ``filters.CtrvEKF`` (same process-noise densities, scaled per mode)."""

    name = "imm"
    dim = STATE_DIM  # of the mixture, what the track's consumers read

    def __init__(
        self, q_speed: float, q_turn_rate: float, steady_scale: float, manoeuvre_scale: float, onset_rate: float,
        settle_rate: float, turn_rate_speed_z: float = 0.0, output: str = "mixture",
        velocity_spread_time_s: float = 0.0,
    ):  # fmt: skip
        if output not in IMM_OUTPUTS:
            raise ValueError(f"IMM output {output!r}: choose one of {IMM_OUTPUTS}")
        self.reported = output
        self.base = CtrvEKF(q_speed, q_turn_rate, turn_rate_speed_z, velocity_spread_time_s=velocity_spread_time_s)
        self.scales = (steady_scale, manoeuvre_scale)
        self.onset_rate, self.settle_rate = onset_rate, settle_rate
        stationary = onset_rate / (onset_rate + settle_rate) if onset_rate + settle_rate > 0.0 else 0.0
        self.initial_mu = np.array([1.0 - stationary, stationary])
        self.path_scale = float(self.initial_mu @ self.scales)  # E[s] under the stationary distribution

    # -- the packed state ------------------------------------------------------------------------------------
    @staticmethod
    def modes(x: np.ndarray, P: np.ndarray):
        """(mu (2,), [x_j], [P_j]) from the packed state."""
        return x[_MU], [x[b] for b in _BLOCKS], [P[b, b] for b in _BLOCKS]

    def packed(self, mu: np.ndarray, xs, Ps) -> tuple[np.ndarray, np.ndarray]:
        """The packed state of modes (mu, xs, Ps), its first block what the track reads (IMM5 or IMM6)."""
        ref = xs[STEADY] if self.reported == "steady" else xs[int(np.argmax(mu))]
        x_mix, P_mix = moments(mu, xs, Ps, ref)
        if self.reported == "steady":  # (IMM6): the steady mode's state, its error's covariance under the mixture
            d = x_mix - ref
            x_mix, P_mix = ref, P_mix + d[:, None] * d[None, :]
        x = np.concatenate((x_mix, *xs, mu))
        P = np.zeros(((N_MODES + 1) * STATE_DIM,) * 2)
        P[:STATE_DIM, :STATE_DIM] = P_mix
        for j, b in enumerate(_BLOCKS):
            P[b, b] = Ps[j]
        return x, P

    @staticmethod
    def first_block(x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The first block, what the track reads: (IMM5) or (IMM6) (a (5, 5) P passes through: the track's C)."""
        return x[:STATE_DIM], P[:STATE_DIM, :STATE_DIM]

    # -- the filter interface (filters._CtrvFilter's) -----------------------------------------------------------
    def initial(self, x_cv: np.ndarray, P_cv: np.ndarray, turn_rate_var: float):
        x, P = self.base.initial(x_cv, P_cv, turn_rate_var)
        return self.packed(self.initial_mu.copy(), [x] * N_MODES, [P] * N_MODES)

    def predict(self, x: np.ndarray, P: np.ndarray, dt: float, q_scale: float = 1.0):
        """(IMM1-IMM3), then each mode's eq. 17-18 with its own noise s_j q_scale Q."""
        mu, xs, Ps = self.modes(x, P)
        p = transition(dt, self.onset_rate, self.settle_rate)
        c = np.maximum(mu @ p, MU_FLOOR)
        new_xs, new_Ps = [], []
        for j in range(N_MODES):
            x0, P0 = moments(p[:, j] * mu / c[j], xs, Ps, xs[j])
            xj, Pj = self.base.predict(x0, P0, dt, q_scale * self.scales[j])
            new_xs.append(xj)
            new_Ps.append(Pj)
        return self.packed(c / c.sum(), new_xs, new_Ps)

    def correct(self, x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray):
        """Each mode's eq. 20-22, and the modes re-weighed by their innovations' likelihoods (IMM4)."""
        mu, xs, Ps = self.modes(x, P)
        log_w = np.log(mu)
        new_xs, new_Ps = [], []
        for j in range(N_MODES):
            log_w[j] += _log_likelihood(z, R, xs[j], Ps[j])
            xj, Pj = self.base.correct(xs[j], Ps[j], z, R)
            new_xs.append(xj)
            new_Ps.append(Pj)
        w = np.exp(log_w - log_w.max())
        mu = np.maximum(w / w.sum(), MU_FLOOR)
        return self.packed(mu / mu.sum(), new_xs, new_Ps)

    def gain_scale(self, x: np.ndarray, P: np.ndarray):
        """The EKF's turn-rate rule (eq. U1) at the first block (the gain of the reported covariance C)."""
        return self.base.gain_scale(*self.first_block(x, P))

    def propagated_cov(self, x: np.ndarray, P: np.ndarray, dt: float, q_scale: float) -> np.ndarray:
        """The first block's covariance carried along its mean with the modes' expected noise (the reported C)."""
        mu = x[_MU]
        x_mix, P_mix = self.first_block(x, P)
        return self.base.propagated_cov(x_mix, P_mix, dt, q_scale * float(mu @ self.scales))

    def output(self, x: np.ndarray, P: np.ndarray):
        return self.base.output(*self.first_block(x, P))

    def path(self, x: np.ndarray, P: np.ndarray, dts: np.ndarray):
        """The first block's CTRV path; its std with the chain's long-run noise (the modes mix within ~1 / (a + b))."""
        return self.base.path(*self.first_block(x, P), dts, q_scale=self.path_scale)

    def mode_probabilities(self, x: np.ndarray) -> np.ndarray:
        """mu (steady, manoeuvre)."""
        return x[_MU].copy()


def _log_likelihood(z: np.ndarray, R: np.ndarray, x: np.ndarray, P: np.ndarray) -> float:
    """log N(z - H x; 0, S), S = H P H^T + R (2-D, closed form)."""
    y0, y1 = z.item(0) - x.item(0), z.item(1) - x.item(1)
    a, b, c = P.item(0, 0) + R.item(0, 0), P.item(0, 1) + R.item(0, 1), P.item(1, 1) + R.item(1, 1)
    return -0.5 * quadratic_2x2(y0, y1, a, b, c) - 0.5 * math.log(a * c - b * b) - math.log(2.0 * math.pi)
