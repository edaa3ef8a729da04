"""The receding-horizon minimum-time capture problem, built once and solved from the current state.

The problem is deploy/optimum.py's (services/common/capture_model.py: unicycle with wheel-speed states, wheel
accelerations as controls, the graspable set as terminal condition), over N intervals of h = T / N with T free::

    minimise  T + rho h sum_j |a_j|^2 + rho_u h sum_j |u_j|^2
    s.t.      X_{j+1} = RK4(X_j, a_j, h),   |u_l|, |u_r| <= v_max,   |a_l|, |a_r| <= a_max,
              X_0 = the robot now (its wheel speeds within a_max dt / 2: the tick's command is held over the tick),
              |theta_j - theta_0| <= TURN_SPAN                                     (no loop on the way: below)
              G(X_N, o(T), o'(T)) holds for some joints q                          (the arm can take it at T)
              |u(T)| <= MEET_SPEED,  |omega(T)| <= MEET_TURN           (a meeting the capture service can time)

``o`` is the forecast fitted as legs of constant speed and turn rate starting LEG_STARTS after now
(:func:`fit_legs`, capture_model.legs_path), passed as parameters: the NLP is built once per robot, never per
call. ``rho`` and ``rho_u`` make the solution unique where the time does not care (a smooth drive rather than
bang-bang chatter, standing rather than spinning while the meeting waits) at a cost of milliseconds.

Each solve starts from a guess: the previous solution shifted to the new start time (:func:`shift`), or a
straight drive to the object (:func:`straight_guess`) when there is none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from services.common.capture_model import graspable, legs_path, relative_state, rk4, straight_drive, unicycle
from services.common.capture_set import CaptureSet
from services.common.geometry import RobotLimits
from services.common.wheels import body_speeds

N_INTERVALS = 12
RK4_SUBSTEPS = 1
T_MAX = 30.0  # s: the longest meeting the problem looks for
LEG_STARTS = (0.0, 1.5, 3.5, 6.0, 9.0, 13.0)  # s after now: where the legs fitted to the forecast begin
RHO = 1e-3  # s^3/m^2: weight of the wheel accelerations
MEET_SPEED = 0.36  # m/s: fastest relative meeting (object 0.16 + robot 0.20; the controller's tested range)
MEET_TURN = 0.3  # rad/s: the robot's turn rate at the meeting (a spin sweeps the gripper onto the object: graspable
# for an instant in the closed-loop test, but the controller predicts constant twist and the camera loses the object)
TURN_SPAN = 1.5 * math.pi  # rad: the plan's heading stays within this of the robot's. A loop (an extra 2 pi
# of turn) is a local minimum the warm re-solves then keep: on the 200-episode rendered bench 5 of the 8
# slowest episodes tracked plans turning 340-490 deg (seed 1206: a 2.1 s meeting head-on re-solved into a
# 6.1 s one through a 322 deg loop). 270 deg covers turning to any bearing (at most 180) and then following the
# object's own turn (at most 25 deg/s on the bench) for 3.6 s.
RHO_U = 0.05  # s/m^2: weight of the wheel speeds: where the meeting leaves time to spare the robot waits still
# rather than spinning on the spot (free under RHO alone; in the whole system a 3 s spin lost the camera's track)
TIGHTEN = {"angle": math.radians(1.0), "length": 0.003, "speed": 0.003}  # inside each limit (tick-wise tracking)
IPOPT = {
    "ipopt.print_level": 0,
    "print_time": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-6,
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
    "ipopt.warm_start_slack_bound_push": 1e-6,
}
# how a solve starts: from a guess alone (IPOPT's defaults), or from an iterate and its multipliers with the
# barrier at one of RESUME_MU: the plan shifted to now is near its solution (WARM_MU); a cold solve going on at
# the next call resumes at the level nearest the barrier it had reached (Solution.mu). Resumed at 1e-2 whatever
# it had reached, a cold solve was pushed back from its bounds at every call while the start state moved under
# it: seed 1230 from its detection, five cold solves abandoned at 60 iterations each, the fallback driving 2.4 s
RESUME_MU = (1e-1, 1e-2, 1e-3, 1e-4)
WARM_MU = 1e-4


@dataclass(frozen=True)
class Solution:
    """A solve's result: the meeting ``T`` s after ``t0``, node states (N+1, 5), controls (N, 2), joints (3,)."""

    t0: float
    T: float
    X: np.ndarray
    A: np.ndarray
    q: np.ndarray
    ok: bool  # converged
    iterations: int
    status: str = ""
    feasible: bool = True  # the iterate meets every constraint (a converged one does)
    mu: float = WARM_MU  # the barrier parameter at the last iterate (where a resumed solve goes on)

    @property
    def converging(self) -> bool:
        """Whether going on from this iterate may still succeed (IPOPT stopped only for its iteration cap)."""
        return self.status in ("Maximum_Iterations_Exceeded", "Solve_Succeeded", "Solved_To_Acceptable_Level", "")

    def wheels_at(self, t: float) -> tuple[float, float]:
        """The planned wheel speeds at absolute time t (linear between the nodes, held after the end)."""
        tn = self.t0 + np.linspace(0.0, self.T, len(self.X))
        return float(np.interp(t, tn, self.X[:, 3])), float(np.interp(t, tn, self.X[:, 4]))

    def end_xy(self) -> tuple[float, float]:
        return float(self.X[-1, 0]), float(self.X[-1, 1])


class CaptureOCP:
    """The NLP of the module doc, built once; :meth:`solve` from a state, the forecast's legs and a guess."""

    def __init__(self, limits: RobotLimits, cs: CaptureSet, dt: float, n: int = N_INTERVALS,
                 max_iter: int = 30, t_max: float = T_MAX):  # fmt: skip
        self.n, self.limits, self.dt, self.t_max = n, limits, dt, t_max
        T = ca.SX.sym("T")
        Xs = [ca.SX.sym(f"X{j}", 5) for j in range(n + 1)]
        As = [ca.SX.sym(f"a{j}", 2) for j in range(n)]
        q = ca.SX.sym("q", 3)
        P = ca.SX.sym("P", 5, len(LEG_STARTS))  # per leg: x, y, heading, speed, turn rate at its start
        f, h = unicycle(limits.half_track), T / n
        eq = [Xs[j + 1] - rk4(f, Xs[j], As[j], h, RK4_SUBSTEPS) for j in range(n)]
        starts = [(P[0, k], P[1, k], P[2, k]) for k in range(len(LEG_STARTS))]
        o, o_dot = legs_path(T, LEG_STARTS, starts, [P[3, k] for k in range(len(LEG_STARTS))],
                             [P[4, k] for k in range(len(LEG_STARTS))])  # fmt: skip
        r, u = relative_state(Xs[-1], o, o_dot, limits.half_track)
        g_eq, g_ineq = graspable(r, u, q, cs, TIGHTEN)
        eq.append(g_eq)
        # a meeting the capture service can time: not faster than it closes on, not swept onto by a spin
        omega_T = (Xs[-1][4] - Xs[-1][3]) / (2 * limits.half_track)
        g_ineq = ca.vertcat(g_ineq, MEET_SPEED**2 - ca.dot(u, u), MEET_TURN**2 - omega_T**2)
        w = ca.vertcat(T, *Xs, *As, q)
        g = ca.vertcat(*eq, g_ineq)
        n_eq = sum(e.numel() for e in eq)
        self._lbg = np.zeros(g.numel())
        self._ubg = np.r_[np.zeros(n_eq), np.full(g_ineq.numel(), np.inf)]
        wheels = ca.vertcat(*[X[3:5] for X in Xs[1:]])
        cost = T + RHO * h * ca.sumsqr(ca.vertcat(*As)) + RHO_U * h * ca.sumsqr(wheels)
        nlp = {"x": w, "p": ca.vec(P), "f": cost, "g": g}
        self.solvers = {"cold": ca.nlpsol("moving_cold", "ipopt", nlp, dict(IPOPT, **{"ipopt.max_iter": max_iter}))}
        for mu in RESUME_MU:
            opts = {"ipopt.max_iter": max_iter, "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": mu}
            self.solvers[mu] = ca.nlpsol(f"moving_warm_mu{round(-math.log10(mu))}", "ipopt", nlp, dict(IPOPT, **opts))
        vm, am, jl = limits.v_max, limits.a_max, cs.joint_limit
        self._lbx = np.r_[dt, np.tile([-np.inf, -np.inf, -np.inf, -vm, -vm], n + 1), np.full(2 * n, -am), [-jl] * 3]
        self._ubx = np.r_[t_max, np.tile([np.inf, np.inf, np.inf, vm, vm], n + 1), np.full(2 * n, am), [jl] * 3]
        self._headings = 1 + 5 * np.arange(1, n + 1) + 2  # w's index of theta_j, j = 1..N (node-major after T)

    def solve(self, t0: float, state, P: np.ndarray, guess: Solution, lam=None, kind: str = "warm",
              mu: float = WARM_MU) -> Solution:  # fmt: skip
        """Solve from ``state`` = (x, y, heading, u_l, u_r) at ``t0`` with forecast parameters P, from ``guess``:
        ``kind`` "cold" from the guess alone, "warm" from it and the multipliers ``lam`` at barrier ``mu``."""
        lbx, ubx = self._lbx.copy(), self._ubx.copy()
        half = self.limits.a_max * self.dt / 2
        vm = self.limits.v_max
        # a measured wheel speed past the limit (a push, the physics overshooting: 0.204 m/s seen) is taken
        # at the limit: else the first node's bounds cross and IPOPT refuses the problem
        x, y, th, ul, ur = (float(s) for s in state)
        ul, ur = min(max(ul, -vm), vm), min(max(ur, -vm), vm)
        lbx[1:6] = [x, y, th, max(ul - half, -vm), max(ur - half, -vm)]
        ubx[1:6] = [x, y, th, min(ul + half, vm), min(ur + half, vm)]
        lbx[self._headings], ubx[self._headings] = th - TURN_SPAN, th + TURN_SPAN
        w0 = np.r_[guess.T, guess.X.ravel(order="C"), guess.A.ravel(order="C"), guess.q]
        w0 = np.clip(w0, lbx, ubx)  # ca.vec of a (5, N+1) matrix is node-major: the row-major ravel
        kw = {} if lam is None else {"lam_x0": lam[0], "lam_g0": lam[1]}
        solver = self.solvers["cold"] if kind == "cold" else self.solvers[_nearest_level(mu)]
        sol = solver(x0=w0, p=P, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg, **kw)
        self.last_lam = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        stats = solver.stats()
        T, X, A, q = self._unpack(np.asarray(sol["x"]).ravel())
        g = np.asarray(sol["g"]).ravel()
        feasible = bool(np.all(g >= self._lbg - 1e-5) and np.all(g <= self._ubg + 1e-5))
        mus = stats.get("iterations", {}).get("mu") or [WARM_MU]
        return Solution(t0, T, X, A, q, ok=bool(stats["success"]), iterations=int(stats["iter_count"]),
                        status=stats["return_status"], feasible=feasible, mu=float(mus[-1]))  # fmt: skip

    def _unpack(self, w: np.ndarray):
        n = self.n
        X = w[1 : 1 + 5 * (n + 1)].reshape(n + 1, 5)
        A = w[1 + 5 * (n + 1) : 1 + 5 * (n + 1) + 2 * n].reshape(n, 2)
        return float(w[0]), X, A, w[-3:].copy()


def _nearest_level(mu: float) -> float:
    """The RESUME_MU level nearest ``mu`` on a log scale."""
    return min(RESUME_MU, key=lambda level: abs(math.log10(max(mu, 1e-12)) - math.log10(level)))


def _step_function(f: ca.Function, n: int, substeps: int) -> ca.Function:
    """RK4 over one interval, mapped over the N intervals (one compiled call per evaluation)."""
    X, a, h = ca.SX.sym("X", 5), ca.SX.sym("a", 2), ca.SX.sym("h")
    one = ca.Function("rk4", [X, a, h], [rk4(f, X, a, h, substeps)])
    return one.map(n)


def shift(prev: Solution, t0: float, state, n: int) -> Solution:
    """The previous solution from ``t0`` on, resampled to n intervals, its first node replaced by ``state``."""
    T = max(prev.T - (t0 - prev.t0), 0.05)
    tn_prev = prev.t0 + np.linspace(0.0, prev.T, len(prev.X))
    tn = t0 + np.linspace(0.0, T, n + 1)
    X = np.column_stack([np.interp(tn, tn_prev, prev.X[:, i]) for i in range(5)])
    X[0] = state
    ta_prev = prev.t0 + (np.arange(len(prev.A)) + 0.5) * prev.T / len(prev.A)
    ta = t0 + (np.arange(n) + 0.5) * T / n
    A = np.column_stack([np.interp(ta, ta_prev, prev.A[:, i]) for i in range(2)])
    return Solution(t0, T, X, A, prev.q.copy(), ok=True, iterations=0)


def straight_guess(
    t0: float, state, obj_xy_at, T: float, n: int, limits: RobotLimits, stand_off: float = 0.35, short: bool = False
) -> Solution:
    """Turn towards where the object is at T, the way that ends first from the robot's yaw rate now
    (``capture_model.fastest_turn``; ``short``: the short way whatever the yaw rate), and drive there evenly
    (stopping ``stand_off`` short)."""
    _, rate = body_speeds(float(state[3]), float(state[4]), limits.half_track)
    spin = None if short else (rate, limits.turn_rate_max, limits.turn_accel_max)
    X, _ = straight_drive(state, obj_xy_at(T), T, n, stand_off, spin=spin)
    X[0] = state  # from the robot as it is (moving), not at rest
    A = np.diff(X[:, 3:5], axis=0) / (T / n)
    return Solution(t0, T, X, A, np.array([0.5, 1.0, 0.5]), ok=True, iterations=0)


def fit_legs(path_xy_heading_at, t0: float) -> np.ndarray:
    """The forecast as legs (5, K): per leg start (LEG_STARTS after t0) the position and heading on the path,
    and the speed and turn rate of the arc to the next leg's start (the last leg's from its own span to T_MAX).

    An arc from heading h_a to h_b over duration d turns at (h_b - h_a) / d; its chord c is s d sinc(dh / 2), so
    s = c / (d sinc(dh / 2)).
    """
    ends = np.r_[LEG_STARTS[1:], T_MAX]
    tk = t0 + np.r_[LEG_STARTS, T_MAX]
    xy, heading = path_xy_heading_at(tk)
    heading = np.unwrap(heading)
    d = ends - np.asarray(LEG_STARTS)
    dh = np.diff(heading)
    chord = np.hypot(*np.diff(xy, axis=0).T)
    speed = chord / (d * np.sinc(dh / (2 * np.pi)))  # np.sinc(x) = sin(pi x) / (pi x)
    return np.vstack([xy[:-1, 0], xy[:-1, 1], heading[:-1], speed, dh / d])
