"""The one forecast reader: every consumer of an Estimate reads it the same way."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from messages import Estimate
from services.common.forecast import CHASED_STATUSES, CONFIRMED_STATUSES, ObjectPath, TargetForecast


def _estimate(**kw) -> Estimate:
    path = {"path_t": [1.0, 1.1, 1.2, 1.3], "path_x": [0.0, 0.1, 0.3, 0.6], "path_y": [1.0, 1.0, 0.8, 0.8]}
    fields = dict(tick=20, stamp=1.0, source="estimator", status="tracking", state=[0.0, 1.0, 0.0, 1.0, 0.0],
                  cov=[0.0] * 25, **path)  # fmt: skip
    fields.update(kw)
    return Estimate(**fields)


def test_the_path_is_interpolated_between_its_samples():
    f = TargetForecast.from_estimate(_estimate())
    path = ObjectPath.from_forecast(f, 1.3)
    for when, want in ((1.0, (0.0, 1.0)), (1.05, (0.05, 1.0)), (1.2, (0.3, 0.8)), (1.25, (0.45, 0.8))):
        np.testing.assert_allclose(path.at(when)[0], want, atol=1e-12)


def test_past_its_horizon_the_path_goes_on_straight_at_the_forecast_speed():
    f = TargetForecast.from_estimate(_estimate())
    path = ObjectPath.from_forecast(f, 3.3)
    end, heading = path.at(1.3)
    later, _ = path.at(3.3)
    assert np.hypot(*(later - end)) == pytest.approx(2.0 * f.speed, rel=1e-6)
    assert math.atan2(*(later - end)[::-1]) == pytest.approx(float(heading), abs=1e-9)


def test_without_a_path_the_state_is_extrapolated():
    f = TargetForecast.from_estimate(_estimate(path_t=[], path_x=[], path_y=[]))
    xy, _ = ObjectPath.from_forecast(f, 2.0).at(2.0)
    np.testing.assert_allclose(xy, (1.0, 1.0), atol=1e-9)  # 1 m/s along +x for 1 s


@pytest.mark.parametrize("status", ["none", "lost"])
def test_no_track_reads_as_nothing(status):
    assert TargetForecast.from_estimate(_estimate(status=status, state=[], cov=[])) is None


def test_a_malformed_state_reads_as_nothing():
    with pytest.raises(ValueError, match=r"\$\.state"):  # the message refuses it (decode and construction)
        _estimate(state=[0.0, 1.0])
    malformed = SimpleNamespace(status="tracking", state=[0.0, 1.0], stamp=0.0, path_t=[], path_x=[], path_y=[])
    assert TargetForecast.from_estimate(malformed) is None  # and the reader still would not use it
    assert TargetForecast.from_estimate(None) is None


def test_the_status_rules_are_one_nested_in_the_other():
    assert set(CONFIRMED_STATUSES) < set(CHASED_STATUSES)
    assert TargetForecast.from_estimate(_estimate(status="tentative")) is not None
    assert TargetForecast.from_estimate(_estimate(status="tentative"), CONFIRMED_STATUSES) is None


def test_the_forecasts_std_is_read_interpolated_and_unknown_past_its_horizon():
    f = TargetForecast.from_estimate(_estimate(path_std=[0.0, 0.1, 0.3, 0.6]))
    path = ObjectPath.from_forecast(f, 5.0).after(1.05)
    assert path.std_at(1.15) == pytest.approx(0.2) and path.std_at(1.3) == pytest.approx(0.6)
    assert path.std_at(1.31) == math.inf  # the straight continuation is nobody's prediction
    unstated = ObjectPath.from_forecast(TargetForecast.from_estimate(_estimate()), 5.0)
    assert unstated.std_at(1.1) is None


def test_an_estimate_whose_std_does_not_match_its_path_is_refused():
    import msgpack

    from messages import MessageError, decode, encode

    good = msgpack.unpackb(encode(_estimate()), raw=False)
    assert decode("estimator", "estimate", encode(_estimate())).path_std == []  # not known: none sent
    for std, fragment in (([0.1, 0.2], "as long as path_t"), ([0.0, 0.1, -0.3, 0.6], ">= 0")):
        with pytest.raises(MessageError) as info:
            decode("estimator", "estimate", msgpack.packb(good | {"path_std": std}))
        assert info.value.field.endswith("path_std") and fragment in info.value.reason
