"""Tracker settings: one frozen, validated record (SI units, radians)."""

from __future__ import annotations

import math
from dataclasses import dataclass

INIT_STRATEGIES = ("least_squares", "two_point")
IMM_OUTPUTS = ("mixture", "steady")  # imm.py: what the track reads, the mixture (IMM5) or the steady mode (IMM6)
CONTACT_MODES = ("filter", "covariance")  # contact.py: kappa in the filter's gain, or in the reported covariance
MIN_HORIZON_S = 10.0  # the planner needs at least this much predicted path
MAX_CONTACT_GAP = 1.0  # m, |contact_gap| beyond this is no longer "touching"


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of ``ObjectTracker``; process noise tuned offline on the closed-loop episodes' object class.

    Noise densities are those of the random variations xi_v, xi_w of eq. 12-13 (see ``models``).

    Process noise of the turn-rate filters is tuned on the bench's object class (``deploy/tune_estimator.py``, on
    seeds the published figures do not use); the tables and why the paper's object wants other values:
    docs/estimator.md, "Tuning".

    ``corr_window_s`` (correlation.py, eq. C2) was chosen on replays and AR(1) data: docs/estimator.md,
    "Correlated measurement error".
    """

    filter: str = "ekf"
    q_speed: float = 1e-3  # m^2/s^3, speed random walk (xi_v)
    q_turn_rate: float = 3.2e-2  # rad^2/s^3, turn-rate random walk (xi_w)
    q_accel: float = 3e-4  # m^2/s^3, white acceleration of the CV baseline (filters.CvKF)
    init_turn_rate_std: float = 0.2  # rad/s, prior on the turn rate at initialisation
    # z0 of (U1): the turn rate's gain withheld below |v| = z0 sigma_v; off (0) by default, since on held-out
    # seeds 1.5 gave no NEES gain and slower captures (docs/estimator.md, "Slow objects")
    turn_rate_speed_z: float = 0.0
    # tau of (V2), s: the velocity's spread the EKF's linearisation leaves out, added to the position's covariance
    # over that time (filters.velocity_spread); 0 turns it off. The EKF and the IMM's modes; the UKF has none.
    velocity_spread_time_s: float = 1.0
    # the IMM filter (imm.py, eq. IMM1-IMM6): Q's scale in its steady and manoeuvring modes, and the switching
    # rates, 1/s (docs/estimator.md, "IMM")
    imm_steady_scale: float = 1.0
    imm_manoeuvre_scale: float = 30.0
    imm_onset_rate: float = 0.05
    imm_settle_rate: float = 2.0
    imm_output: str = "mixture"  # or "steady" (imm.py, eq. IMM5 or IMM6)
    gate_probability: float = 0.999  # chi-square gate on the NIS, 2 dof
    gate_inflation: float = 3.0  # P is scaled by this after each gated-out measurement (1 disables)
    adaptive_r: bool = True  # scale R by the noise the innovations show (adaptive.py, eq. A1-A3)
    adaptive_r_memory: int = 20  # updates averaged by the scale's moving average (N of eq. A3)
    adaptive_r_max: float = 100.0  # largest scale applied to R
    manoeuvre_q: bool = True  # scale Q while the innovations are biased (manoeuvre.py, eq. M1-M3)
    manoeuvre_memory: float = 0.8  # fading factor alpha of the innovations' mean (eq. M1), in (0, 1)
    manoeuvre_probability: float = 0.99  # chi-square quantile (2 dof) of the bias statistic that declares one
    manoeuvre_q_max: float = 50.0  # largest scale applied to Q (eq. M3)
    contact_q: bool = True  # scale Q while the robot may be touching the object (contact.py, eq. I1)
    contact_q_scale: float = 20.0  # kappa_C of (I1), >= 1
    contact_gap: float = 0.05  # m, g_C of (I1): robot-object gap at or below which a push is possible
    contact_mode: str = "covariance"  # or "filter" (contact.py: where kappa_C acts)
    correlated_r: bool = True  # scale R for the error's stated correlation time (correlation.py, eq. C2)
    whiteness_cov: bool = False  # widen the reported covariance by the innovations' whiteness (whiteness.py, W3)
    whiteness_memory: int = 40  # updates averaged by (W2)
    whiteness_threshold: float = 2.0  # c of (W3): the whiteness above which the reported covariance widens
    corr_window_s: float = 0.5  # s, the filter's averaging time in (C2), see below
    init_strategy: str = "least_squares"  # or "two_point" (first and last tentative point)
    init_min_points: int = 3  # tentative measurements needed before the track starts
    init_min_span_s: float = 0.4  # and the time they must span (a short baseline gives a poor heading)
    init_fit_probability: float = 0.999  # chi-square quantile the points' residual from a line must be under (T1)
    max_speed: float = 1.0  # m/s, bound used to associate tentative points before there is a velocity
    max_misses: int = 20  # consecutive misses (no detection, or gated out) tolerated before "lost"
    max_pos_std: float = 0.25  # m, position std beyond which the track is "lost"
    delay_compensation: bool = True  # apply measurements at their stamp, replaying late ones in order
    history_s: float = 2.0  # how far back (s) a late measurement may still be inserted
    horizon_s: float = 12.0  # predicted path length, s
    path_dt: float = 0.1  # predicted path spacing, s

    def __post_init__(self):
        _choice(self, "init_strategy", INIT_STRATEGIES)
        _choice(self, "contact_mode", CONTACT_MODES)
        _choice(self, "imm_output", IMM_OUTPUTS)
        for name in ("q_speed", "q_turn_rate", "q_accel", "init_turn_rate_std", "max_speed", "max_pos_std"):
            _positive(self, name)
        _positive(self, "corr_window_s")
        for name in ("imm_steady_scale", "imm_manoeuvre_scale", "imm_onset_rate", "imm_settle_rate"):
            _positive(self, name)
        _non_negative(self, "turn_rate_speed_z")
        _non_negative(self, "velocity_spread_time_s")
        for name in ("init_min_span_s", "history_s"):
            _non_negative(self, name)
        _positive(self, "path_dt")
        if not (_is_real(self.gate_inflation) and self.gate_inflation >= 1.0):
            raise ValueError(f"gate_inflation must be a finite number >= 1, got {self.gate_inflation!r}")
        _integer(self, "init_min_points", minimum=2)
        _integer(self, "max_misses", minimum=0)
        for name in ("manoeuvre_memory", "manoeuvre_probability"):
            value = getattr(self, name)
            if not (_is_real(value) and 0.0 < value < 1.0):
                raise ValueError(f"{name} must be in (0, 1), got {value!r}")
        if not (_is_real(self.init_fit_probability) and 0.0 < self.init_fit_probability <= 1.0):
            raise ValueError(f"init_fit_probability must be in (0, 1] (1 disables), got {self.init_fit_probability!r}")
        if not (_is_real(self.manoeuvre_q_max) and self.manoeuvre_q_max >= 1.0):
            raise ValueError(f"manoeuvre_q_max must be a finite number >= 1, got {self.manoeuvre_q_max!r}")
        if not (_is_real(self.contact_q_scale) and self.contact_q_scale >= 1.0):
            raise ValueError(f"contact_q_scale must be a finite number >= 1, got {self.contact_q_scale!r}")
        if not (_is_real(self.contact_gap) and abs(self.contact_gap) <= MAX_CONTACT_GAP):
            raise ValueError(f"contact_gap must be a finite number in [-1, 1] m, got {self.contact_gap!r}")
        for name in ("delay_compensation", "adaptive_r", "correlated_r", "manoeuvre_q", "contact_q", "whiteness_cov"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        _integer(self, "adaptive_r_memory", minimum=1)
        _integer(self, "whiteness_memory", minimum=1)
        _positive(self, "whiteness_threshold")
        if not (_is_real(self.adaptive_r_max) and self.adaptive_r_max >= 1.0):
            raise ValueError(f"adaptive_r_max must be a finite number >= 1, got {self.adaptive_r_max!r}")
        p = self.gate_probability
        if not (_is_real(p) and 0.0 < p < 1.0):
            raise ValueError(f"gate_probability must be in (0, 1), got {p!r}")
        if not (_is_real(self.horizon_s) and self.horizon_s >= MIN_HORIZON_S):
            raise ValueError(f"horizon_s must be >= {MIN_HORIZON_S} s, got {self.horizon_s!r}")
        if self.path_dt > self.horizon_s:
            raise ValueError(f"path_dt ({self.path_dt}) must not exceed horizon_s ({self.horizon_s})")

    @classmethod
    def from_scenario(cls, section) -> TrackerConfig:
        """From the scenario's ``[estimator]`` section (``services.common.config.EstimatorSection``): the keys it
        sets, every other setting at its default here."""
        return cls(**section.tracker_settings())

    @property
    def gate_threshold(self) -> float:
        """NIS gate: the chi-square quantile at ``gate_probability`` for 2 dof, closed form -2 ln(1 - p)."""
        return -2.0 * math.log1p(-self.gate_probability)

    @property
    def manoeuvre_threshold(self) -> float:
        """The bias statistic (manoeuvre.py, eq. M2) above which Q is scaled: 2-dof quantile at
        ``manoeuvre_probability``."""
        return -2.0 * math.log1p(-self.manoeuvre_probability)


def _is_real(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _choice(cfg, name, allowed):
    value = getattr(cfg, name)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _positive(cfg, name):
    value = getattr(cfg, name)
    if not (_is_real(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _non_negative(cfg, name):
    value = getattr(cfg, name)
    if not (_is_real(value) and value >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def _integer(cfg, name, minimum):
    value = getattr(cfg, name)
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= minimum):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
