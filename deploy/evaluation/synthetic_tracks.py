"""Seeded synthetic ground truth and measurements for the estimator's tests and benchmark (no simulator).

Truth is sampled on a fine time grid t_k = k dt. Over each grid step speed and turn rate are held and the pose
moves along the exact arc (so a constant-turn leg is reproduced exactly), which is the paper's model (eq. 9-13)
with xi_v, xi_w either drawn as random walks or set by a schedule of legs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from services.common.planar import wrap
from services.estimator.models import HEADING, SPEED, STATE_DIM, TURN_RATE, X, Y


def integrate(pose0: Sequence[float], speeds: np.ndarray, turn_rates: np.ndarray, dt: float) -> np.ndarray:
    """States (K+1, 5) on the grid from ``pose0`` = (x, y, heading), given speed and turn rate at each of the
    K+1 grid points; the rates at t_k act over the step from t_k to t_k+1."""
    half = 0.5 * turn_rates[:-1] * dt
    heading = pose0[2] + np.concatenate(([0.0], np.cumsum(2.0 * half)))
    chord = speeds[:-1] * dt * np.sinc(half / np.pi)
    out = np.empty((len(speeds), STATE_DIM))
    out[:, X] = pose0[0] + np.concatenate(([0.0], np.cumsum(chord * np.cos(heading[:-1] + half))))
    out[:, Y] = pose0[1] + np.concatenate(([0.0], np.cumsum(chord * np.sin(heading[:-1] + half))))
    out[:, HEADING] = heading
    out[:, SPEED] = speeds
    out[:, TURN_RATE] = turn_rates
    return out


def random_walk_truth(rng, x0, duration: float, dt: float, q_speed: float, q_turn_rate: float) -> np.ndarray:
    """From state ``x0``, speed and turn rate as random walks of spectral densities q_speed, q_turn_rate
    (eq. 12-13)."""
    k = round(duration / dt)

    def walk(start, q):
        return start + np.concatenate(([0.0], np.cumsum(rng.normal(0.0, np.sqrt(q * dt), k))))

    return integrate(x0[:3], walk(x0[SPEED], q_speed), walk(x0[TURN_RATE], q_turn_rate), dt)


def random_legs(rng, duration: float, speed: float, max_turn_rate: float, leg_s=(3.0, 8.0)) -> list:
    """Legs [duration s, speed m/s, turn rate rad/s] covering ``duration``, turn rates uniform in +-max."""
    legs, total = [], 0.0
    while total < duration:
        length = float(rng.uniform(*leg_s))
        legs.append((length, speed, float(rng.uniform(-max_turn_rate, max_turn_rate))))
        total += length
    return legs


def leg_truth(pose0, legs, duration: float, dt: float) -> np.ndarray:
    """Piecewise constant speed and turn rate, as in the scenario files (after the last leg it keeps going)."""
    t = np.arange(round(duration / dt) + 1) * dt
    ends = np.cumsum([leg[0] for leg in legs])
    i = np.minimum(np.searchsorted(ends, t, side="right"), len(legs) - 1)
    return integrate(pose0, np.array([legs[j][1] for j in i]), np.array([legs[j][2] for j in i]), dt)


def measure(rng, truth: np.ndarray, sigma: float) -> np.ndarray:
    """Ground positions with isotropic Gaussian noise of std ``sigma`` (m) per axis."""
    return truth[:, :2] + rng.normal(0.0, sigma, (len(truth), 2))


def state_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """estimate - truth with the heading difference on the circle.

    A random-walk truth may reach a negative speed: (h, -v) is the motion (h + pi, v), the branch the filters
    report (``filters._CtrvFilter.output``), so the truth is compared on that branch too.
    """
    truth = np.array(truth, dtype=float)
    back = truth[..., SPEED] < 0.0
    truth[..., HEADING] += np.pi * back
    truth[..., SPEED] = np.abs(truth[..., SPEED])
    e = np.asarray(estimate, dtype=float) - truth
    e[..., HEADING] = wrap(e[..., HEADING])
    return e


def nees(estimate: np.ndarray, cov: np.ndarray, truth: np.ndarray) -> float:
    """Normalised estimation error squared e^T P^-1 e."""
    e = state_error(estimate, truth)
    return float(e @ np.linalg.solve(cov, e))
