"""Every named choice the scenario and the command line accept is one its service constructs."""

import pytest

from deploy.choices import REGISTRIES, check_choices, names
from services.common.config import ScenarioError, load_scenario, with_overrides
from services.estimator import ObjectTracker, TrackerConfig
from services.perception.detectors import make_detector
from services.planner import make_planner

SCENARIO = load_scenario()


@pytest.mark.parametrize("name", names("planner.name"))
def test_every_planner_constructs(name):
    planner = make_planner(name, SCENARIO.limits, SCENARIO.geometry)
    assert callable(planner.plan)


@pytest.mark.parametrize("name", names("perception.detector"))
def test_every_detector_constructs(name):
    assert callable(make_detector(name).detect)


@pytest.mark.parametrize("name", names("estimator.filter"))
def test_every_filter_constructs(name):
    assert ObjectTracker(TrackerConfig(filter=name)).estimate(0.0) is not None


@pytest.mark.parametrize("key", sorted(REGISTRIES))
def test_an_unknown_name_is_refused_naming_the_key(key):
    bad = with_overrides(SCENARIO, **{key: "blob"})
    with pytest.raises(ScenarioError, match=rf"{key}: unknown choice 'blob'; expected one of"):
        check_choices(bad, "s.toml")
    check_choices(SCENARIO, "s.toml")  # the paper's own choices pass
