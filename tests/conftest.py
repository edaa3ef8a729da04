"""Test-wide settings: property tests draw their examples from a fixed seed (hypothesis' ``derandomize``), so a
run of the suite is the same run on every machine and CI never fails on an example no earlier run drew."""

import os

import pytest
from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, print_blob=True)
settings.load_profile("deterministic")


@pytest.fixture(autouse=True)
def _child_import_settings(monkeypatch):
    """``capture``'s main() pins the code root for the processes it starts (deploy/cli.py, pin_code_root) by
    setting them in os.environ; a test calling main() in process gets them back as they were."""
    for name in ("PYTHONPATH", "PYTHONSAFEPATH"):
        if name in os.environ:
            monkeypatch.setenv(name, os.environ[name])
        else:
            monkeypatch.delenv(name, raising=False)
