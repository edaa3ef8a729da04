"""The estimator process: detections in (applied at their exposure stamps), one Estimate per step out.

Each detection is given to the tracker with its exposure ``stamp`` and its ``arrival`` (the step's time), so the
tracker can tell a late measurement from a fresh one (and, with delay compensation off, misuse it as fresh).
Without a track (status none, or lost) the state, covariance and path are empty lists.

Never a dead process: the tracker itself catches the numerical errors of its filters (counted as
``filter_errors``, the track re-initiated); anything else it raises (a bug) is caught here, counted as
``node_errors``, logged once, and the tracker started afresh. Every Estimate carries the running counters.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from messages import Estimate
from services.runtime.node import Inbox, RunContext, run_service

from .tracker import ObjectTracker, TrackerConfig

log = logging.getLogger("capture.estimator")


class EstimatorStep:
    def __init__(self, ctx: RunContext):
        sc = ctx.scenario.estimator
        self.source = ctx.service
        self.geometry = ctx.scenario.geometry
        self.tracker = ObjectTracker(TrackerConfig.from_scenario(sc), self.geometry)
        self.exposure: float | None = None
        self.refused = 0
        self.node_errors = 0
        self._past: dict[str, int] = {}  # counters of trackers replaced after a node error
        self._logged_filter_error = False

    def __call__(self, tick: int, now: float, inbox: Inbox) -> dict:
        for det in inbox.get("detection", []):
            try:
                self._apply(det, now)
            except Exception as exc:  # a bug must not kill the process: counted, logged, restarted
                self._restart(exc)
        try:
            return {"estimate": self._estimate(tick, now)}
        except Exception as exc:
            self._restart(exc)
            return {"estimate": self._empty(tick, now, "lost")}

    def fallback(self, tick: int, now: float) -> dict:
        """A failed step: the track predicted to now, as if nothing had arrived (the node runtime calls this)."""
        return {"estimate": self._estimate(tick, now)}

    def refused_inputs(self) -> dict[str, int]:
        return {"detection": self.refused}

    def _apply(self, det, now: float) -> None:
        self.exposure = det.stamp if self.exposure is None else max(self.exposure, det.stamp)
        if not det.found or det.x is None or det.cov is None:
            self.tracker.miss(det.stamp, arrival=now, observer=det.robot_pose)
            return
        try:
            self.tracker.update(
                det.stamp, np.array([det.x, det.y]), np.asarray(det.cov).reshape(2, 2), arrival=now,
                corr_time_s=det.corr_time_s, corr_share=det.corr_share, observer=det.robot_pose,
            )  # fmt: skip
        except ValueError as exc:
            self.refused += 1
            if self.refused == 1:
                log.warning("refused a detection from %s (counted, logged once): %s", det.source, exc)
        if self.tracker.counters.filter_errors and not self._logged_filter_error:
            self._logged_filter_error = True
            log.warning("estimator error, track re-initiated (counted, logged once): %s", self.tracker.last_error)

    def _restart(self, exc: Exception) -> None:
        self.node_errors += 1
        if self.node_errors == 1:
            log.exception("estimator failed, tracker restarted (counted, logged once): %s", exc)
        for name, value in dataclasses.asdict(self.tracker.counters).items():
            self._past[name] = self._past.get(name, 0) + value
        self.tracker = ObjectTracker(self.tracker.config, self.geometry)

    def counters(self) -> dict[str, int]:
        now = dataclasses.asdict(self.tracker.counters)
        out = {name: value + self._past.get(name, 0) for name, value in now.items()}
        return {**out, "refused": self.refused, "node_errors": self.node_errors}

    def _empty(self, tick: int, now: float, status: str) -> Estimate:
        return Estimate(tick=tick, stamp=now, source=self.source, status=status, state=[], cov=[],
                        exposure_stamp=self.exposure, counters=self.counters())  # fmt: skip

    def _estimate(self, tick: int, now: float) -> Estimate:
        e = self.tracker.estimate(now)
        if not np.all(np.isfinite(e.state)):  # no track: NaN never travels, an empty state says "nothing"
            return self._empty(tick, now, e.status)
        return Estimate(
            tick=tick,
            stamp=now,
            source=self.source,
            status=e.status,
            state=[float(x) for x in e.state],
            cov=[float(x) for x in np.asarray(e.cov).ravel()],
            nis=None if e.nis is None else float(e.nis),
            last_measurement_stamp=e.last_measurement_stamp,
            exposure_stamp=self.exposure,
            path_t=[float(t) for t in e.path_t],
            path_x=[float(p[0]) for p in e.path_xy],
            path_y=[float(p[1]) for p in e.path_xy],
            path_std=[float(x) for x in e.path_std],
            counters=self.counters(),
        )


STEP = EstimatorStep  # the algorithm's binding: the node serves it (main), an in-process replay steps it


def main(ctx: RunContext) -> int:
    return run_service(ctx, STEP)
