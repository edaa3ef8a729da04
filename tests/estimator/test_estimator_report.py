"""The episode report carries the estimator's counters (gate rejections, errors caught) from its last estimate."""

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
