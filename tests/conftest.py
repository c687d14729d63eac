"""Shared fixtures: the arms every model test runs against; the compiled core; the Hypothesis
profiles."""

import os

import numpy as np
import pytest
from hypothesis import settings

from forcer import Puma560
from forcer.backend import compiled_core, python_forced

# Property tests: "ci" (the default) is the same examples every run, a few seconds per test;
# HYPOTHESIS_PROFILE=fuzz tries many more, new ones every run (docs/fuzzing.md).
settings.register_profile("ci", max_examples=200, derandomize=True, deadline=None)
settings.register_profile("fuzz", max_examples=20_000, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

ARM_CASES = [("thesis", "thesis"), ("thesis", None), ("corke-1994", "thesis"),
             ("corke-1994", None)]


@pytest.fixture(params=ARM_CASES, ids=[f"{s}-{p or 'bare'}" for s, p in ARM_CASES], scope="module")
def arm(request):
    name, payload = request.param
    return Puma560.from_preset(name, payload=payload)


@pytest.fixture(scope="module")
def thesis_arm():
    return Puma560.from_preset("thesis")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_q(rng, arm, n):
    """n joint vectors drawn uniformly inside the arm's joint ranges."""
    lower, upper = arm.joint_limits_rad[:, 0], arm.joint_limits_rad[:, 1]
    return rng.uniform(lower, upper, size=(n, 6))


def full_q(q23):
    """The six joint angles with joints 1, 4, 5, 6 at zero."""
    return np.array([0.0, q23[0], q23[1], 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def core():
    """The compiled module forcer._core; its tests skip only when FORCER_BACKEND=python asks
    for the Python reference alone (CI runs them)."""
    if python_forced():
        pytest.skip("FORCER_BACKEND=python: the compiled core is not under test")
    module = compiled_core()
    assert module is not None, ("forcer._core is not built: `python3 -m pip install -e .` "
                                "compiles it")
    return module
