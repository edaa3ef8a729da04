"""The named choices of a run (planner, detector, filter), read from the registries of the services that own them.

Each service declares its choices once, in its registry; the scenario's validation and the command line's
``choices`` come from here, so a name the scenario accepts is a name the service constructs. The registries are
imported only when a name is checked or listed: they pull in the services' numerical libraries (filterpy, OpenCV),
which every `capture` process (the world's included) would otherwise load at start-up for nothing.
"""

from __future__ import annotations

import importlib

from services.common.config import Scenario, ScenarioError

#: scenario key -> (module, attribute) of the registry whose names it may take
REGISTRIES = {
    "planner.name": ("services.planner.registry", "PLANNERS"),
    "perception.detector": ("services.perception.detectors", "DETECTORS"),
    "estimator.filter": ("services.estimator.tracker", "FILTERS"),
}


def registry(key: str) -> dict:
    module, attribute = REGISTRIES[key]
    return getattr(importlib.import_module(module), attribute)


class _Names:
    """A registry's names for argparse ``choices``, read when a flag is checked or the help is shown."""

    def __init__(self, key: str):
        self.key = key

    def __contains__(self, name: object) -> bool:
        return name in registry(self.key)

    def __iter__(self):
        return iter(sorted(registry(self.key)))

    def __len__(self) -> int:
        return len(registry(self.key))


def names(key: str) -> _Names:
    """The accepted names for a scenario key, sorted when listed (for argparse ``choices``)."""
    return _Names(key)


def check_choices(scenario: Scenario, where: str, keys=tuple(REGISTRIES)) -> None:
    """ScenarioError naming the key when the scenario picks a name its service does not know (of ``keys``)."""
    for key in keys:
        section, field = key.split(".")
        value = getattr(getattr(scenario, section), field)
        if value not in registry(key):
            raise ScenarioError(where, key, f"unknown choice {value!r}; expected one of {', '.join(names(key))}")
