"""The capture-time search of the ``intercept`` planner: the earliest capture time some chain (reach.py) makes in
time with the base clear of the object, coarse capture times first, the promising ones on the fine grid."""

from __future__ import annotations

import numpy as np

from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry, RobotLimits
from services.planner.types import RobotSnapshot

from .reach import Candidates, Chain, chain_at, clear_of_object, evaluate

HORIZON = 60.0  # s of capture times searched (later ones come into it as time goes by)
COARSE, FINE = 0.5, 0.1  # s: coarse and fine capture-time steps
NEAR_SPAN, FAR_STEP = 10.0, 1.0  # s: the coarse grid is COARSE this far ahead, FAR_STEP beyond
NEAR = 0.75  # s: a coarse capture time this close to being in time is looked at on the fine grid
MAX_REFINES, MAX_CHECKS = 6, 10  # fine searches / clearance checks: bounds on the work of one call
BLOCKED_FOR = 2.0  # s a chain found blocked by the object stays ruled out


def _coarse_grids(now: float, until: float):
    """(step, capture times) of the near and the far coarse grid, both fixed in time (not to now), so
    successive calls look at the same capture times."""
    near_end = min(until, now + NEAR_SPAN)
    for step, lo, hi in ((COARSE, now, near_end), (FAR_STEP, near_end, until)):
        first = np.floor(lo / step) * step + step
        grid = first + step * np.arange(max(int(np.ceil((hi - first) / step)) + 1, 0))
        grid = grid[grid <= hi + 1e-9]
        if len(grid):
            yield step, grid


class CaptureSearch:
    """Search state: the chains recently found blocked by the object, so they are not checked again."""

    def __init__(self, limits: RobotLimits, geometry: RobotGeometry):
        self.limits, self.geometry = limits, geometry
        self._blocked: set = set()  # (capture time step, chain type) found not clear of the object
        self._blocked_until = -np.inf

    def earliest(self, now: float, robot: RobotSnapshot, path: ObjectPath, until: float, near: float = NEAR,
                 refines: int = MAX_REFINES) -> Chain | None:  # fmt: skip
        """The plan for the earliest capture time before ``until`` that the robot makes in time, or None.

        Coarse capture times first: NEAR_SPAN ahead every COARSE, beyond it every FAR_STEP. Every coarse time
        within ``near`` of being in time is refined on the fine grid around it (a window of feasibility can be
        narrower than the coarse step), at most ``refines`` of them and MAX_CHECKS clearance checks in all.
        With none in time, None: the caller chases the object over its tail (tail.py) rather than
        drive to a capture pose it would reach late.
        """
        if now >= self._blocked_until:  # chains found blocked by the object are not re-checked for a while
            self._blocked, self._blocked_until = set(), now + BLOCKED_FOR
        budget = {"refines": refines, "checks": MAX_CHECKS}  # bounds the work of one call
        for step, grid in _coarse_grids(now, until):  # the near future first: usually the answer is there
            cands = self._evaluate(grid, path, robot)
            lateness = cands.time - (cands.t - now)[:, None]
            for i in np.flatnonzero(lateness.min(axis=1) <= near):
                if budget["refines"] <= 0 or budget["checks"] <= 0:
                    break
                budget["refines"] -= 1
                chain = self._refine(now, cands.t[i] - step, min(cands.t[i] + step, until), path, robot, budget)
                if chain is not None:
                    return chain
        return None

    def _refine(self, now, lo, hi, path, robot, budget: dict) -> Chain | None:
        """The earliest fine-grid capture time in (lo, hi] with a chain in time and clear of the object
        (of equal times the quicker chain)."""
        fine = (np.floor(max(lo, now) / FINE) + 1 + np.arange(round((hi - max(lo, now)) / FINE) + 1)) * FINE
        fine = fine[fine <= hi + 1e-9]
        if len(fine) == 0:
            return None
        cands = self._evaluate(fine, path, robot)
        score = np.where(cands.feasible(now), cands.t[:, None] + 1e-3 * cands.time, np.inf)
        for flat in np.argsort(score, axis=None):
            i, j = np.unravel_index(flat, score.shape)
            if not np.isfinite(score[i, j]) or budget["checks"] <= 0:
                break
            blocked_key = (round(cands.t[i] / FINE), int(j))  # j names the chain type (side, turns, radii)
            if blocked_key in self._blocked:
                continue
            chain = chain_at(cands, int(i), int(j))
            budget["checks"] -= 1
            if clear_of_object(chain, path, now, self.geometry):
                return chain
            self._blocked.add(blocked_key)
        return None

    def _evaluate(self, times, path, robot) -> Candidates:
        return evaluate(np.asarray(times), path, robot, self.limits, self.geometry.capture_offset)
