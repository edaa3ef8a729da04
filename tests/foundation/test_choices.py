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


def _modules_after(code: str) -> set[str]:
    """The modules a fresh interpreter holds after running ``code`` (this checkout first on its path)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[2])  # fmt: skip
    return set(json.loads(out.stdout.splitlines()[-1]))


HEAVY = {"scipy.stats", "filterpy", "cv2", "casadi", "pybullet"}


def test_building_the_command_line_imports_no_service_library():
    """Every service process parses the command line first: building the parser (the registry flags included)
    must not import the registries, which pull in every service's libraries (1-2 s of each start-up)."""
    parse = "from deploy.cli import _parser\n_parser().parse_args(['service', 'world', '--run-id', 'r'])"
    loaded = _modules_after(parse)
    assert not loaded & HEAVY, loaded & HEAVY
    assert "services.estimator.tracker" not in loaded and "services.planner.registry" not in loaded


def test_the_estimator_starts_without_scipy_stats_or_filterpy():
    """The EKF (the default) needs neither; only the UKF and the filterpy reference load filterpy."""
    assert not _modules_after("import services.estimator.node") & {"scipy.stats", "filterpy"}
    assert "filterpy" in _modules_after("from services.estimator.filters import CtrvUKF\nCtrvUKF(1e-3, 0.04)")


def test_a_registry_flag_still_lists_and_checks_its_names(capsys):
    from deploy.cli import _parser

    with pytest.raises(SystemExit):
        _parser().parse_args(["run", "--planner", "blob"])
    err = capsys.readouterr().err
    assert "invalid choice: 'blob'" in err and "'moving'" in err
    help_text = _parser()._subparsers._group_actions[0].choices["run"].format_help()
    assert f"one of {', '.join(names('planner.name'))}" in " ".join(help_text.split())
