"""Test-suite settings: property-based tests draw the same examples on every run (the suite is
deterministic like the simulations; a newly found counterexample cannot make CI flaky)."""

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, deadline=None)
settings.load_profile("deterministic")
