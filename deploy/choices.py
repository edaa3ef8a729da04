"""The named choices of a run (planner, detector, filter), read from the registries of the services that own them.

Each service declares its choices once, in its registry; the scenario's validation and the command line's
``choices`` come from here, so a name the scenario accepts is a name the service constructs.
"""

from __future__ import annotations

from services.common.config import Scenario, ScenarioError
from services.estimator.tracker import FILTERS
from services.perception.detectors import DETECTORS
from services.planner.registry import PLANNERS

#: scenario key -> the registry whose names it may take
REGISTRIES = {"planner.name": PLANNERS, "perception.detector": DETECTORS, "estimator.filter": FILTERS}


def names(key: str) -> list[str]:
    """The accepted names for a scenario key, sorted (for argparse ``choices``)."""
    return sorted(REGISTRIES[key])


def check_choices(scenario: Scenario, where: str) -> None:
    """ScenarioError naming the key when the scenario picks a name its service does not know."""
    for key, registry in REGISTRIES.items():
        section, field = key.split(".")
        value = getattr(getattr(scenario, section), field)
        if value not in registry:
            raise ScenarioError(where, key, f"unknown choice {value!r}; expected one of {', '.join(names(key))}")
