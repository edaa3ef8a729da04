"""Reading the estimator's forecast: the one reader every consumer of an ``Estimate`` message uses.

``state = [x, y, heading, speed, turn_rate]`` (paper eq. 9-13) holds at ``stamp``; ``path_t`` are absolute sim
seconds and ``path_x``/``path_y`` the predicted positions then. :class:`TargetForecast` is that in numbers;
:class:`ObjectPath` answers where the object is at any time: on the path, linear between its samples, and past
its horizon continued straight at the forecast's speed (why: :meth:`ObjectPath.from_forecast`).

Which statuses are worth acting on is decided here too, once: a *chased* track (tentative included) is worth
driving towards; a *confirmed* one (tracking, coasting) is worth moving the arm and the camera for, and is scored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .planar import advance_arc, wrap

CHASED_STATUSES = ("tentative", "tracking", "coasting")
CONFIRMED_STATUSES = ("tracking", "coasting")
STILL_SPEED = 0.01  # m/s: slower than this the object will not run into the gripper by itself
SPACING = 0.1  # s, the forecast's own sample spacing (and that of the extension)


@dataclass(frozen=True, eq=False)
class TargetForecast:
    """The estimator's object state at ``stamp`` and its predicted path (SI units, radians, world frame)."""

    stamp: float
    status: str
    x: float
    y: float
    heading: float
    speed: float
    turn_rate: float
    path_t: np.ndarray
    path_xy: np.ndarray
    path_std: np.ndarray | None = None  # m at each path_t: how unsure the prediction is there (None: not known)

    @property
    def state(self) -> tuple[float, float, float, float, float]:
        return self.x, self.y, self.heading, self.speed, self.turn_rate

    @classmethod
    def from_state(cls, status: str, state, stamp: float, path_t=(), path_xy=(), path_std=None) -> TargetForecast:
        x, y, heading, speed, turn_rate = (float(v) for v in state)
        path_t = np.asarray(path_t, dtype=float).reshape(-1)
        path_xy = np.asarray(path_xy, dtype=float).reshape(-1, 2) if np.size(path_xy) else np.zeros((0, 2))
        std = None if path_std is None or len(path_std) != len(path_t) else np.asarray(path_std, dtype=float)
        return cls(float(stamp), status, x, y, heading, speed, turn_rate, path_t, path_xy, std)

    @classmethod
    def from_estimate(cls, est, statuses: tuple[str, ...] = CHASED_STATUSES) -> TargetForecast | None:
        """The estimate as numbers when its status is one of ``statuses`` and its state is five finite numbers;
        None otherwise (no estimate, no track, or nothing usable in it)."""
        if est is None or est.status not in statuses or len(est.state) != 5:
            return None
        if not all(math.isfinite(v) for v in est.state):
            return None
        n = min(len(est.path_t), len(est.path_x), len(est.path_y))
        std = getattr(est, "path_std", None) or ()  # a reader of older estimates (and stand-ins) alike
        std = std[:n] if len(std) >= n > 0 else None
        return cls.from_state(est.status, est.state, est.stamp, est.path_t[:n],
                              np.column_stack([est.path_x[:n], est.path_y[:n]]), std)  # fmt: skip


@dataclass(frozen=True, eq=False)
class ObjectPath:
    """Object positions and headings at times t (ascending, spacing ~SPACING)."""

    t: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    speed: float
    turn_rate: float
    std_t: np.ndarray | None = None  # the forecast's own times and position std there (None: not known)
    std: np.ndarray | None = None

    @classmethod
    def from_forecast(cls, f: TargetForecast, until: float) -> ObjectPath:
        """The forecast's path, continued straight at its speed out to time ``until``.

        Past its horizon the forecast is continued along its last heading, not on around the circle its turn
        rate would draw: nothing supports a turn rate held for tens of seconds (the object changes its turn
        every few seconds), and held at 4 deg/s it would close the path into a 2.3 m circle that puts
        late capture points beside or behind the object, which the robot would then drive off to wait at.
        The straight continuation is the prediction that commits least: the turn the forecast knows of is
        kept, none is invented beyond it.
        Headings come from the path itself (central differences), so a forecast that knows of a coming turn
        is followed; where the object barely moves they fall back to the forecast's heading and turn rate.
        """
        t, xy = _valid_path(f)
        heading = _path_headings(t, xy, f)
        if t[-1] < until:
            t_ext = t[-1] + SPACING * np.arange(1, int(np.ceil((until - t[-1]) / SPACING)) + 1)
            ex, ey, eh = advance_arc(xy[-1, 0], xy[-1, 1], heading[-1], f.speed, 0.0, t_ext - t[-1])
            t = np.concatenate([t, t_ext])
            xy = np.concatenate([xy, np.column_stack([ex, ey])])
            heading = np.concatenate([heading, eh])
        std_t, std = (None, None) if f.path_std is None else (np.asarray(f.path_t, dtype=float), f.path_std)
        return cls(t=t, xy=xy, heading=np.unwrap(heading), speed=float(f.speed), turn_rate=float(f.turn_rate),
                   std_t=std_t, std=std)  # fmt: skip

    def std_at(self, when: float) -> float | None:
        """The forecast's position std (m) at ``when``: None when the forecast gave none, inf past its horizon
        (the straight continuation beyond it is nobody's prediction)."""
        if self.std is None or len(self.std) == 0:
            return None
        if when > self.std_t[-1]:
            return np.inf
        return float(np.interp(when, self.std_t, self.std))

    def at(self, when):
        """(xy, heading) at time(s) ``when``, linearly interpolated (clamped to the ends)."""
        when = np.asarray(when, dtype=float)
        x = np.interp(when, self.t, self.xy[:, 0])
        y = np.interp(when, self.t, self.xy[:, 1])
        return np.stack([x, y], axis=-1), np.interp(when, self.t, self.heading)

    def velocity(self, when: float, ahead: float) -> np.ndarray:
        """The object's velocity from its position now and its predicted position ``ahead`` later."""
        (p0, _), (p1, _) = self.at(when), self.at(when + ahead)
        return (p1 - p0) / ahead

    def after(self, when: float) -> ObjectPath:
        """The part of the path from ``when`` on (first sample interpolated at ``when``)."""
        keep = self.t > when
        xy0, h0 = self.at(when)
        return ObjectPath(
            t=np.concatenate([[when], self.t[keep]]),
            xy=np.concatenate([xy0[None], self.xy[keep]]),
            heading=np.concatenate([[h0], self.heading[keep]]),
            speed=self.speed,
            turn_rate=self.turn_rate,
            std_t=self.std_t,
            std=self.std,
        )

    @property
    def still(self) -> bool:
        return self.speed < STILL_SPEED


def _valid_path(f: TargetForecast) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(f.path_t, dtype=float).reshape(-1)
    xy = np.asarray(f.path_xy, dtype=float).reshape(-1, 2) if np.size(f.path_xy) else np.zeros((0, 2))
    if len(t) < 2 or len(t) != len(xy) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(xy))):
        # no usable path: predict one from the state alone (eq. 9-11)
        t = f.stamp + SPACING * np.arange(2)
        x, y, _ = advance_arc(f.x, f.y, f.heading, f.speed, f.turn_rate, t - f.stamp)
        xy = np.column_stack([x, y])
    return t, xy


def _path_headings(t: np.ndarray, xy: np.ndarray, f: TargetForecast) -> np.ndarray:
    model = f.heading + f.turn_rate * (t - f.stamp)
    d = np.gradient(xy, axis=0, edge_order=2 if len(xy) > 2 else 1)  # 2nd order: the end heading starts the extension
    moving = np.hypot(d[:, 0], d[:, 1]) > 1e-4
    from_path = np.arctan2(d[:, 1], d[:, 0])
    # keep the path's angles on the model's branch so np.unwrap downstream sees no spurious jumps
    return np.where(moving, model + wrap(from_path - model), model)
