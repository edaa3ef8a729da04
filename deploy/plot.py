"""The trajectory plot of a run in the style of the paper's Fig. 5/6 (degrees-free: metres on both axes).

Robot path, object path, the first prediction of the object's path (the paper's F') and the corrected one used
when the robot committed to the capture (F), the planner's intercept points, the capture point, and the computed
minimum-time path (deploy/optimum.py) beside the robot's when the report has one.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .recorder import Recording


def _tracked(estimates):
    return [e for e in estimates if e.status == "tracking" and len(e.path_x) > 1]


def _frame_paths(ax, truth, margin: float = 0.5) -> None:
    """Frame the robot's and object's paths: far-off planned intercepts must not shrink them to a dot."""
    if not truth:
        return
    xs = [t.robot_x for t in truth] + [t.object_x for t in truth]
    ys = [t.robot_y for t in truth] + [t.object_y for t in truth]
    (x0, x1), (y0, y1) = (min(xs) - margin, max(xs) + margin), (min(ys) - margin, max(ys) + margin)
    span = 0.6 * max(x1 - x0, y1 - y0)  # neither axis narrower than 0.6 of the other: the paper's framing
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    ax.set_xlim(min(x0, cx - span / 2), max(x1, cx + span / 2))
    ax.set_ylim(min(y0, cy - span / 2), max(y1, cy + span / 2))


def plot_trajectory(rec: Recording, scenario, report: dict, path: Path, optimal_path=None) -> Path:
    """``optimal_path``: the optimum's replayed robot poses (K, >= 3: t, x, y, ...), drawn beside the robot's."""
    truth = sorted(rec["truth"], key=lambda t: t.tick)
    # a Figure on the Agg canvas, not pyplot: no GUI state, and pyplot's import is 1.2 s of every run's end
    fig = Figure(figsize=(6.4, 7.2), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([t.robot_x for t in truth], [t.robot_y for t in truth], "-", color="tab:blue", label="robot path")
    ax.plot([t.object_x for t in truth], [t.object_y for t in truth], "-", color="tab:orange", label="object path")
    if optimal_path is not None and len(optimal_path):
        ax.plot(optimal_path[:, 1], optimal_path[:, 2], "-.", color="tab:cyan",
                label=f"optimal path ({report['optimum_s']:.1f} s)")  # fmt: skip
    tracked = _tracked(rec["estimate"])
    if tracked:
        first = tracked[0]
        ax.plot(
            first.path_x,
            first.path_y,
            ":",
            color="tab:red",
            label=f"first prediction (t={first.stamp:.1f} s)",
        )
        plans = [p for p in rec["plan"] if p.mode == "capture"]
        commit_tick = plans[0].tick if plans else tracked[len(tracked) // 2].tick
        corrected = min(tracked, key=lambda e: abs(e.tick - commit_tick))
        ax.plot(
            corrected.path_x,
            corrected.path_y,
            "--",
            color="tab:green",
            label=f"corrected prediction (t={corrected.stamp:.1f} s)",
        )
    intercepts = [(p.intercept_x, p.intercept_y) for p in rec["plan"] if p.intercept_x is not None]
    if intercepts:
        xs, ys = zip(*intercepts[:: max(1, len(intercepts) // 40)], strict=False)
        ax.scatter(xs, ys, s=6, color="tab:purple", alpha=0.5, label="planned intercepts")
    if truth:
        ax.plot(truth[0].robot_x, truth[0].robot_y, "s", color="tab:blue", label="robot start P")
        ax.plot(truth[0].object_x, truth[0].object_y, "o", color="tab:orange", label="object start")
    if report.get("capture_point"):
        cx, cy = report["capture_point"]
        ax.plot(cx, cy, "*", ms=14, color="black", label=f"capture at {report['capture_time_s']:.1f} s")
    _frame_paths(ax, truth)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    verdict = "captured" if report.get("captured") else "not captured"
    ax.set_title(f"{scenario.name} [{scenario.planner.name}]: {verdict}")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    return path
