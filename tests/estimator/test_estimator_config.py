"""TrackerConfig validation: each bad field is named in the error."""

import dataclasses

import pytest
from scipy.stats import chi2

from services.estimator import TrackerConfig

BAD = [
    ("init_strategy", "guess"),
    ("q_speed", 0.0),
    ("q_turn_rate", -1e-3),
    ("q_accel", float("nan")),
    ("init_turn_rate_std", float("inf")),
    ("gate_probability", 1.0),
    ("gate_probability", 0.0),
    ("gate_inflation", 0.5),
    ("init_min_points", 1),
    ("init_min_points", 2.5),
    ("init_min_span_s", -0.1),
    ("init_fit_probability", 0.0),
    ("turn_rate_speed_z", -1.0),
    ("turn_rate_speed_z", float("inf")),
    ("imm_steady_scale", 0.0),
    ("imm_manoeuvre_scale", -1.0),
    ("imm_onset_rate", float("nan")),
    ("imm_settle_rate", float("inf")),
    ("init_fit_probability", 1.5),
    ("max_speed", 0.0),
    ("max_misses", -1),
    ("max_misses", True),
    ("max_pos_std", 0.0),
    ("delay_compensation", "yes"),
    ("history_s", -1.0),
    ("horizon_s", 9.9),
    ("path_dt", 0.0),
    ("path_dt", 20.0),
    ("q_speed", "1e-4"),
    ("adaptive_r", 1),
    ("adaptive_r_memory", 0),
    ("adaptive_r_max", 0.5),
    ("contact_q", "on"),
    ("contact_q_scale", 0.5),
    ("contact_q_scale", float("inf")),
    ("contact_gap", 2.0),
    ("contact_gap", float("nan")),
    ("contact_mode", "both"),
]


@pytest.mark.parametrize(("field", "value"), BAD, ids=[f"{f}={v!r}" for f, v in BAD])
def test_invalid_field_is_named(field, value):
    with pytest.raises(ValueError, match=field):
        TrackerConfig(**{field: value})


def test_an_unknown_filter_is_refused_by_the_registry():
    from services.estimator import ObjectTracker

    with pytest.raises(ValueError, match="unknown filter 'kalman'; choose one of"):
        ObjectTracker(TrackerConfig(filter="kalman"))


def test_defaults_are_valid_and_frozen():
    cfg = TrackerConfig()
    assert cfg.filter == "ekf" and cfg.delay_compensation and cfg.horizon_s >= 10.0
    assert cfg.history_s == 2.0 and cfg.path_dt == 0.1 and cfg.gate_probability == 0.999
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.filter = "ukf"
    assert dataclasses.replace(cfg, filter="ukf").filter == "ukf"
    with pytest.raises(ValueError, match="horizon_s"):
        dataclasses.replace(cfg, horizon_s=5.0)


def test_gate_threshold_is_the_chi_square_quantile():
    for p in (0.9, 0.99, 0.999):
        assert TrackerConfig(gate_probability=p).gate_threshold == pytest.approx(chi2.ppf(p, 2), rel=1e-12)


@pytest.mark.parametrize(("field", "value"), BAD, ids=[f"{f}={v!r}" for f, v in BAD])
def test_the_scenario_refuses_what_the_tracker_refuses_and_names_the_key(field, value):
    """Every setting is reachable from the scenario's [estimator] section, checked at load time."""
    from services.common.config import ScenarioError, load_scenario, with_overrides

    with pytest.raises(ScenarioError) as err:
        with_overrides(load_scenario(), **{f"estimator.{field}": value})
    assert err.value.key == f"estimator.{field}"


def test_every_tracker_setting_comes_from_the_scenario_with_the_tracker_defaults_otherwise():
    from services.common.config import load_scenario, with_overrides

    fields = {f.name for f in dataclasses.fields(TrackerConfig)}
    section = load_scenario().estimator
    assert fields == set(section.__struct_fields__)
    assert TrackerConfig.from_scenario(section) == TrackerConfig()
    changed = {"q_speed": 2e-4, "q_turn_rate": 1e-2, "gate_probability": 0.99, "init_min_points": 4, "max_misses": 7}
    s = with_overrides(load_scenario(), **{f"estimator.{k}": v for k, v in changed.items()})
    cfg = TrackerConfig.from_scenario(s.estimator)
    assert {k: getattr(cfg, k) for k in changed} == changed
