"""Shared fixtures: parameters, the reference model, states across the actuator box."""

from __future__ import annotations

import os

import matplotlib
import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")

from ppm_pin import Parameters, ReferenceModel  # noqa: E402

# The property suites' profiles, in one place. "ci" (the default) is derandomised with a fixed,
# small number of examples per property, so the suite is reproducible and fast; "thorough" is the
# nightly search: `pytest --hypothesis-profile=thorough` (hypothesis' own option, applied after this
# file) or HYPOTHESIS_PROFILE=thorough. Test modules set per-test limits with @settings, never a profile.
_QUIET = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large]
settings.register_profile(
    "ci", max_examples=20, derandomize=True, deadline=None, database=None, suppress_health_check=_QUIET
)
settings.register_profile(
    "thorough", max_examples=1000, deadline=None, database=None, suppress_health_check=_QUIET
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def params() -> Parameters:
    return Parameters.paper()


@pytest.fixture(scope="session")
def ref(params) -> ReferenceModel:
    return ReferenceModel(params)
