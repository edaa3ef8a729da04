"""Metrics against truth, on hand-made messages with known answers."""

import io
import math

import numpy as np
import pytest

from deploy.evaluation import metrics as ev
from deploy.evaluation.stats import quantile, wilson_interval
from messages import Detection, Estimate, RobotState, Truth

TICK = 0.05


def _truth(k, x=0.0, y=0.0, heading=0.0, speed=0.1, rx=0.0, ry=0.0):
    return Truth(tick=k, stamp=k * TICK, source="world", object_x=x, object_y=y, object_heading=heading,
                 object_speed=speed, object_turn_rate=0.0, robot_x=rx, robot_y=ry, robot_heading=0.0, robot_v=0.0,
                 robot_omega=0.0, wheel_left=0.0, wheel_right=0.0, captured=False)  # fmt: skip


def test_path_length_and_perception_metrics():
    truth = [_truth(k, rx=0.01 * k) for k in range(101)]
    assert ev.path_length(truth) == pytest.approx(1.0)
    by = ev.truth_by_tick(truth)
    dets = [Detection(tick=k, stamp=k * TICK, source="p", found=k % 2 == 0, detector="blob",
                      x=0.03 if k % 2 == 0 else None, y=0.04 if k % 2 == 0 else None) for k in range(10)]  # fmt: skip
    m = ev.perception_metrics(dets, by)
    assert m["found_rate"] == 0.5 and m["ground_rmse_m"] == pytest.approx(0.05)
    assert m["first_found_s"] == 0.0
    assert ev.perception_metrics(dets[1:], by)["first_found_s"] == pytest.approx(2 * TICK)


def test_estimator_metrics_nees_and_one_second_prediction():
    truth = {k: _truth(k, x=0.1 * k * TICK) for k in range(60)}  # moving along +x at 0.1 m/s
    cov = np.diag([1e-4, 1e-4, 1e-2, 1e-2, 1e-2])
    err = np.array([0.01, 0.0, 0.0, 0.0, 0.0])  # one sigma in x: NEES exactly 1
    ests = []
    for k in range(0, 30):
        state = np.array([0.1 * k * TICK, 0.0, 0.0, 0.1, 0.0]) + err
        t = k * TICK + np.arange(0, 3.0, 0.1)
        ests.append(Estimate(tick=k, stamp=k * TICK, source="e", status="tracking", state=list(state),
                             cov=list(cov.ravel()), path_t=list(t), path_x=list(0.1 * t + 0.02),
                             path_y=[0.0] * len(t)))  # fmt: skip
    m = ev.estimator_metrics(ests, truth, TICK)
    assert m["pos_rmse_m"] == pytest.approx(0.01)
    assert m["pred1s_rmse_m"] == pytest.approx(0.02)
    assert m["nees_mean"] == pytest.approx(1.0)


def test_latency_counts_each_command_once():
    rs = [RobotState(tick=k, stamp=k * TICK, source="w", x=0, y=0, heading=0, v=0, omega=0, wheel_left=0,
                     wheel_right=0, pan=0, tilt=0, arm=[0, 0, 0], gripper=0.1, cmd_exposure_stamp=(k // 2) * 0.1,
                     cmd_received_stamp=(k // 2) * 0.1 + 0.2) for k in range(20)]  # fmt: skip
    lat = ev.latency_ms(rs)
    assert lat["samples"] == 10 and lat["p50"] == pytest.approx(200.0) and lat["p99"] == pytest.approx(200.0)


def test_longest_stall_counts_the_longest_uncaught_stretch_within_reach():
    """Near (within reach_max of the axle) for 30 ticks, away, near for 120 ticks, then caught: 6 s, not 7.5."""
    from msgspec.structs import replace

    from services.common.geometry import RobotGeometry

    g = RobotGeometry()
    near, far = 0.5 * g.reach_max, 2.0 * g.reach_max
    xs = [near] * 30 + [far] * 10 + [near] * 120 + [near] * 40
    truth = [replace(_truth(k, x=x), captured=k >= 160) for k, x in enumerate(xs)]
    assert ev.longest_stall(truth[::-1], g, TICK) == pytest.approx(120 * TICK)  # order of arrival is not time
    assert ev.longest_stall(truth[:40], g, TICK) == pytest.approx(30 * TICK)
    assert ev.longest_stall([_truth(k, x=far) for k in range(50)], g, TICK) == 0.0


def test_bench_summary_counts_the_capture_issues_tails():
    from deploy.bench import planner_summary

    results = [_bench_result(s, True, 1.0 + s) | {"min_base_gap_m": 0.05 - 0.02 * s, "longest_stall_s": 2.0 * s}
               for s in range(5)]  # fmt: skip
    results[0] |= {"optimality_ratio": 3.5}
    s = planner_summary(results)
    assert s["optimality_ratio_max"] == 3.5 and s["optimality_over_3x"] == 1
    assert s["base_touched"] == 2 and s["min_base_gap_min_m"] == pytest.approx(-0.03)
    assert s["longest_stall_max_s"] == 8.0 and s["stalls_over_5s"] == 2
    empty = planner_summary([_bench_result(0, False, 1.0)])
    assert empty["optimality_ratio_max"] is None and empty["longest_stall_max_s"] is None
    assert s["step_errors_total"] == 0 and s["step_errors_episodes"] == [] and s["step_errors_by_service"] == {}


def test_bench_summary_counts_the_steps_that_raised():
    """A step that raised is replaced by its node's fallback and counted in the report (services/runtime/node.py):
    the bench adds them up per service and names the episodes, so a defect cannot hide in a capture rate."""
    from deploy.bench import planner_summary, print_table, summarise

    def rejected(planner_steps, world_steps=0):
        by = {"planner": {"rejected": {"estimate": 0, "step": planner_steps}},
              "world": {"rejected": {"step": world_steps}}, "estimator": {"rejected": {"detection": 2}}}  # fmt: skip
        return {"messages": {"services": {name: {"by_topic": t} for name, t in by.items()}}}

    results = [_bench_result(s, True, 1.0) | {"episode_dir": f"ep{s}"} for s in range(4)]
    results[1] |= rejected(3)
    results[3] |= rejected(1, 2)
    results[2] |= {"messages": {}}  # an older report without the per-service figures
    s = planner_summary(results)
    assert s["step_errors_total"] == 6 and s["step_errors_by_service"] == {"planner": 4, "world": 2}
    assert s["step_errors_episodes"] == ["ep1", "ep3"]
    table = io.StringIO()
    print_table(summarise(results, ["intercept"]), table)
    header, row = table.getvalue().splitlines()
    assert header.split()[-1] == "errs" and row.split()[-1] == "6"


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(95, 100)
    assert lo == pytest.approx(0.8882, abs=1e-3) and hi == pytest.approx(0.9785, abs=1e-3)
    assert wilson_interval(0, 0) is None
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-3)
    assert quantile([None, 1.0, 3.0], 0.5) == 2.0 and quantile([None], 0.5) is None
    assert math.isfinite(hi)


def _bench_result(seed, captured, ratio):
    return {"label": {"planner": "intercept"}, "scenario": f"gen-{seed:05d}", "captured": captured,
            "time_ratio": ratio if captured else None, "capture_time_s": 10.0 * ratio if captured else None,
            "lower_bound_s": 10.0, "optimum_s": 10.0 * (1 + ratio) / 2,
            "optimality_ratio": 2 * ratio / (1 + ratio) if captured else None,
            "exit_status": 0, "wall_s": 1.0}  # fmt: skip


@pytest.mark.parametrize("caught", [10, 7, 0])
def test_bench_summary_and_plot_at_every_rate(tmp_path, caught):
    """10/10 once crashed the plot: the Wilson upper end 1 - 1e-16 gave matplotlib a negative error bar."""
    from deploy.bench import plot_bench, print_table, summarise

    results = [_bench_result(s, s < caught, 1.0 + s) for s in range(10)]
    summary = summarise(results, ["intercept"])
    s = summary["intercept"]
    assert s["captured"] == caught and s["feasible"] == 10
    assert s["success_ci95"][0] <= s["success_rate"] <= s["success_ci95"][1] + 1e-12
    if caught:
        assert s["time_ratio_median"] == pytest.approx(float(np.median([1.0 + k for k in range(caught)])))
        opt = [2 * (1.0 + k) / (2.0 + k) for k in range(caught)]
        assert s["optimality_ratio_median"] == pytest.approx(float(np.median(opt)))
        assert s["optimality_ratio_p90"] == pytest.approx(float(np.percentile(opt, 90)))
    assert s["optimum_ordered"] == caught  # lower_bound <= optimum <= capture on every capture
    table = io.StringIO()
    print_table(summary, table)
    assert "opt p50" in table.getvalue()
    plot_bench(results, summary, tmp_path / "bench.png")
    assert (tmp_path / "bench.png").stat().st_size > 1000


def test_the_oracle_bound_is_on_the_scheduled_path_so_a_push_does_not_move_it():
    """The truth says where the object really went; the bound judges against where it was scheduled to go."""
    from deploy.evaluation.oracle import lower_bound
    from services.common.config import load_scenario
    from sim.object_motion import ScheduledPath

    sc = load_scenario()
    path = ScheduledPath(sc.object_pose, sc.object_legs)
    ticks = range(round(60.0 / TICK))
    undisturbed = [_truth(k, path.state(k * TICK).x, path.state(k * TICK).y, path.state(k * TICK).heading)
                   for k in ticks]  # fmt: skip
    # shoved half a metre sideways at 5 s, and carrying on from there
    pushed = [_truth(k, t.object_x + (0.5 if k * TICK > 5.0 else 0.0), t.object_y, t.object_heading)
              for k, t in zip(ticks, undisturbed, strict=True)]  # fmt: skip
    bound = ev.lower_bound_s(sc, undisturbed)
    assert bound is not None and ev.lower_bound_s(sc, pushed) == bound
    t = np.array([m.stamp for m in undisturbed])
    xy = np.array([[m.object_x, m.object_y] for m in undisturbed])
    direct = lower_bound(t, xy, np.array([m.object_heading for m in undisturbed]), sc.robot_pose, 0.0, sc.limits,
                         sc.geometry, heading_allowance=math.pi)  # fmt: skip
    assert bound == pytest.approx(direct, abs=1e-9)  # the schedule sampled at the ticks, as the truth was before
