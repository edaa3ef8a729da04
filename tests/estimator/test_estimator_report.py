"""The episode report carries the estimator's counters (gate rejections, errors caught) from its last estimate."""

import pytest

from deploy.evaluation import metrics as ev
from messages import Estimate


def test_the_report_takes_the_counters_of_the_last_estimate():
    ests = [
        Estimate(
            tick=k,
            stamp=0.05 * k,
            source="e",
            status="none",
            state=[],
            cov=[],
            counters={"gated_out": k, "filter_errors": 0},
        )
        for k in (3, 1, 2)
    ]
    assert ev.estimator_metrics(ests, {}, 0.05)["counters"] == {"gated_out": 3, "filter_errors": 0}
    assert ev.estimator_metrics([], {}, 0.05)["counters"] == {}


def test_found_rate_over_the_frames_with_the_object_in_view():
    from messages import Detection, Truth

    def truth(k, pixel):
        return Truth(tick=k, stamp=0.05 * k, source="world", object_x=0.0, object_y=0.0, object_heading=0.0,
                     object_speed=0.1, object_turn_rate=0.0, robot_x=0.0, robot_y=0.0, robot_heading=0.0,
                     robot_v=0.0, robot_omega=0.0, wheel_left=0.0, wheel_right=0.0, captured=False,
                     object_pixel=pixel)  # fmt: skip

    # frames 0-5 show the object, 6-9 do not; found in 0-4 only
    by_tick = {k: truth(k, [80.0, 60.0] if k < 6 else None) for k in range(10)}
    dets = [Detection(tick=k, stamp=0.05 * k, source="p", found=k < 5, detector="blocks",
                      x=0.0 if k < 5 else None, y=0.0 if k < 5 else None) for k in range(10)]  # fmt: skip
    m = ev.perception_metrics(dets, by_tick)
    assert m["found_rate"] == 0.5 and m["in_view_frames"] == 6 and m["found_rate_in_view"] == 5 / 6


def test_nees_of_free_motion_leaves_out_contact_and_the_second_after():
    """A push (Truth.object_contact) at ticks 10-11: the estimates of ticks 10-31 (contact + 1 s at 20 Hz) are not
    free motion; ``contact_s`` is the touched time."""
    from messages import Truth

    def truth(k):
        return Truth(tick=k, stamp=0.05 * k, source="world", object_x=0.0, object_y=0.0, object_heading=0.0,
                     object_speed=0.1, object_turn_rate=0.0, robot_x=0.0, robot_y=0.0, robot_heading=0.0,
                     robot_v=0.0, robot_omega=0.0, wheel_left=0.0, wheel_right=0.0, captured=False,
                     object_contact=k in (10, 11))  # fmt: skip

    by_tick = {k: truth(k) for k in range(60)}
    assert ev.free_motion_ticks(by_tick, 0.05) == set(range(10)) | set(range(32, 60))
    # the estimate is off by 0.1 m in x with 1 cm std: NEES 100 in the contact window, 1e-2 elsewhere
    cov = [1e-4 if i == j else 0.0 for i in range(5) for j in range(5)]

    def est(k):
        x = 0.1 if 10 <= k < 32 else 0.001
        return Estimate(tick=k, stamp=0.05 * k, source="e", status="tracking", state=[x, 0.0, 0.0, 0.1, 0.0],
                        cov=cov, counters={})  # fmt: skip

    m = ev.estimator_metrics([est(k) for k in range(60)], by_tick, 0.05)
    assert m["nees_mean_free"] == pytest.approx(0.01)
    assert m["nees_mean"] == pytest.approx((22 * 100 + 38 * 0.01) / 60)
    assert m["contact_s"] == pytest.approx(0.1)
