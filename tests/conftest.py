"""Shared fixtures: parameters, the reference model, states across the actuator box."""

from __future__ import annotations

import os

import matplotlib
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")

from ppm_pin import Parameters, ReferenceModel  # noqa: E402


@pytest.fixture(scope="session")
def params() -> Parameters:
    return Parameters.paper()


@pytest.fixture(scope="session")
def ref(params) -> ReferenceModel:
    return ReferenceModel(params)
