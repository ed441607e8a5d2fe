"""Shared fixtures of the kinojgm Python tests: the scenario of
python/tests/reference.cpp rebuilt from Python, and that program's results."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import scenario  # noqa: E402


@pytest.fixture(scope="session")
def reference():
    """The C++ results on the same inputs (kinojgm_py_reference, built with the tests)."""
    exe = os.environ.get("KINOJGM_PY_REFERENCE")
    if not exe or not os.path.exists(exe):
        pytest.skip("KINOJGM_PY_REFERENCE is not set (run the tests through ctest)")
    return json.loads(subprocess.run([exe], check=True, capture_output=True, text=True).stdout)


@pytest.fixture(scope="session")
def world():
    return scenario.world()


@pytest.fixture(scope="session")
def known_map(world):
    return scenario.known_map(world)


@pytest.fixture(scope="session")
def gp_data():
    return scenario.gp_data()


@pytest.fixture
def rng():
    return np.random.default_rng(7)
