"""The covariance guard every filter step passes through: P kept symmetric positive definite, or an error.

In exact arithmetic every step of the filters keeps P symmetric positive definite (SPD): the prediction adds
the PSD Q to the congruence F P F^T (eq. 18), the linear correction in Joseph form (eq. 22) is the sum of two
PSD terms, and the UKF's sigma-point covariance has non-negative weights. In floating point an ill-conditioned
P (a track started from a near-zero speed, with a heading variance 1e8 times its position variance) can
round to a matrix with a slightly negative eigenvalue; a Cholesky factorisation (the UKF's sigma points) then
fails, and every later step with it. The guard checks each new estimate and repairs it:

    P <- (P + P^T) / 2                                                                    (G1)
    P = V diag(lambda) V^T,  lambda_i <- max(lambda_i, floor),  floor = REL_FLOOR max_j |lambda_j|   (G2)

(G2) is the nearest SPD matrix in the Frobenius norm with eigenvalues >= floor (Higham 1988): it moves P by at
most |min lambda| + floor, the size of the rounding it undoes. The test for (G2) is a Cholesky factorisation
(LAPACK dpotrf, under a microsecond for 5x5): only a matrix it refuses is decomposed. A state or covariance
that is not finite cannot be repaired: ``FilterError`` is raised and the tracker re-initiates the track.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dpotrf

# smallest eigenvalue kept, relative to the largest: a condition number of at most 1e12 still factorises
REL_FLOOR = 1e-12


class FilterError(ArithmeticError):
    """A filter step produced a state or covariance that is not finite (the track cannot go on)."""


# what a filter step or an initiation can raise on degenerate numbers: caught by the tracker, which counts it
# and re-initiates the track (math's domain errors and numpy's LinAlgError are ValueErrors)
ESTIMATOR_ERRORS = (ArithmeticError, ValueError)


def is_spd(P: np.ndarray) -> bool:
    """Whether the symmetric P is finite and factorises as L L^T (LAPACK reads the lower triangle only).

    OpenBLAS's factorisation does not stop at a NaN; a NaN or inf anywhere in the lower triangle reaches the
    diagonal of L, so a finite diagonal is checked as well.
    """
    L, info = dpotrf(P, lower=1, clean=0, overwrite_a=0)
    return info == 0 and math.isfinite(sum(L.diagonal().tolist()))


def repaired(P: np.ndarray) -> np.ndarray:
    """(G2): P with its eigenvalues raised to at least ``REL_FLOOR`` times the largest (P symmetric, finite)."""
    lam, V = np.linalg.eigh(P)
    floor = max(REL_FLOOR * float(np.max(np.abs(lam))), np.finfo(float).tiny)
    out = (V * np.maximum(lam, floor)) @ V.T
    return 0.5 * (out + out.T)


def guarded(x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, P) after (G1)-(G2); ``FilterError`` if either is not finite.

    P comes symmetrised from ``filters.symmetric`` (every filter's last operation), so (G1) is applied again
    only before a repair. The checks run on Python floats: numpy's reductions cost more on 5 values.
    """
    if not all(map(math.isfinite, x.tolist())):
        raise FilterError(f"non-finite state: {x.tolist()}")
    if is_spd(P):
        return x, P
    if not all(map(math.isfinite, P.ravel().tolist())):
        raise FilterError("non-finite covariance")
    out = repaired(0.5 * (P + P.T))
    if not is_spd(out):  # eigenvalues beyond the float range (|lambda| ~ 1e308): nothing left to repair
        raise FilterError("covariance could not be repaired to positive definite")
    return x, out
