"""Time-optimal speed along a chain of segments, each with a speed cap and an acceleration cap.

The linear speed u is continuous along the path; on an arc of radius R the outer wheel runs at u (1 + b/R),
so an arc's caps are v_max / (1 + b/R) and a_max / (1 + b/R) (eq. 5 with the wheel limits of eq. 26-27).
Junction speeds come from one forward (can reach) and one backward (can still stop) pass; each segment is
then accelerate-cruise-decelerate. Vectorised over leading axes; the segment axis is the last.
"""

from __future__ import annotations

import numpy as np


def arc_caps(radius, v_max: float, a_max: float, half_track: float):
    """Speed and acceleration caps of the axle midpoint on an arc of the given radius."""
    ratio = radius / (radius + half_track)
    return v_max * ratio, a_max * ratio


def curvature_jump_caps(curvature, length, jump: float, half_track: float):
    """Speed caps at the K-1 inner junctions from the curvature change there.

    At speed u a curvature step d_kappa asks the wheels to jump by u b d_kappa, which bounded wheel
    acceleration cannot do; allowing a jump of ``jump`` (the change a_max gives in a short transition) caps u.
    Empty segments take no part (their curvature does not count).
    """
    kappa = np.where(length > 1e-9, curvature, np.nan)
    d = np.abs(kappa[..., 1:] - kappa[..., :-1])
    d = np.where(np.isnan(d), 0.0, d)
    return jump / np.maximum(half_track * d, 1e-12)


def junction_speeds(length, cap, accel, v_start, inner_cap=None):
    """Speeds at the K+1 junctions of K segments: start at v_start (already <= cap of the first), end at 0.

    ``inner_cap`` (..., K-1) adds limits at the inner junctions (curvature_jump_caps).
    """
    k = length.shape[-1]
    u = [np.asarray(v_start, dtype=float)]
    u += [np.minimum(cap[..., j - 1], cap[..., j]) for j in range(1, k)]
    if inner_cap is not None:
        u[1:k] = [np.minimum(u[j], inner_cap[..., j - 1]) for j in range(1, k)]
    u += [np.zeros_like(u[0])]
    u = np.broadcast_arrays(*u)
    u = [np.array(x) for x in u]
    for j in range(1, k + 1):
        u[j] = np.minimum(u[j], np.sqrt(u[j - 1] ** 2 + 2.0 * accel[..., j - 1] * length[..., j - 1]))
    for j in range(k - 1, -1, -1):
        u[j] = np.minimum(u[j], np.sqrt(u[j + 1] ** 2 + 2.0 * accel[..., j] * length[..., j]))
    return np.stack(u, axis=-1)


def peak_speed(length, u_in, u_out, cap, accel):
    """Highest speed reached on one segment entered at u_in and left at u_out."""
    return np.minimum(cap, np.sqrt(np.maximum(accel * length + 0.5 * (u_in**2 + u_out**2), 0.0)))


def segment_time(length, u_in, u_out, cap, accel):
    """Accelerate-cruise-decelerate time of one segment (0 for an empty one)."""
    vp = peak_speed(length, u_in, u_out, cap, accel)
    safe_a = np.maximum(accel, 1e-12)
    ramps = (2.0 * vp - u_in - u_out) / safe_a
    cruise = np.maximum(length - (2.0 * vp**2 - u_in**2 - u_out**2) / (2.0 * safe_a), 0.0)
    return np.where(length > 1e-12, ramps + cruise / np.maximum(vp, 1e-12), 0.0)


def chain_time(length, cap, accel, v_start, inner_cap=None):
    """Total time of the chain and its junction speeds."""
    u = junction_speeds(length, cap, accel, v_start, inner_cap)
    t = segment_time(length, u[..., :-1], u[..., 1:], cap, accel)
    return t.sum(axis=-1), u


def distance_at(t, length, u_in, u_out, cap, accel):
    """Distance covered on one segment (scalars) after time t (array) into it."""
    vp = float(peak_speed(length, u_in, u_out, cap, accel))
    a = max(accel, 1e-12)
    t_up = (vp - u_in) / a
    d_up = (vp**2 - u_in**2) / (2 * a)
    d_down = (vp**2 - u_out**2) / (2 * a)
    t_cruise = max(length - d_up - d_down, 0.0) / max(vp, 1e-12)
    t = np.clip(t, 0.0, None)
    up = u_in * t + 0.5 * a * t**2
    tc = t - t_up
    cruise = d_up + vp * tc
    td = np.clip(tc - t_cruise, 0.0, (vp - u_out) / a)
    down = d_up + vp * t_cruise + vp * td - 0.5 * a * td**2
    return np.clip(np.where(t < t_up, up, np.where(tc < t_cruise, cruise, down)), 0.0, length)
