"""Test-wide settings: property tests draw their examples from a fixed seed (hypothesis' ``derandomize``), so a
run of the suite is the same run on every machine and CI never fails on an example no earlier run drew."""

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, print_blob=True)
settings.load_profile("deterministic")
