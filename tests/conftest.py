"""Shared fixtures: the expensive 10 s runs are made once per test session."""

from __future__ import annotations

import pytest

from visforce.experiment import run
from visforce.scenario import load_scenario


@pytest.fixture(scope="session")
def planar_noisefree():
    """The paper's IV-A run with noise off, every other default as shipped (10 s)."""
    log, summary = run(load_scenario("planar", ["noise.enabled=false"]), engine="fast")
    return log, summary


@pytest.fixture(scope="session", params=["fast", "readable"])
def planar_lyapunov_paper(request):
    """10 s noise-free run with the unlagged 'difference' image velocity in (35), on each engine
    explicitly (the compiled loop, and the Python loop calling the same kernels)."""
    sc = load_scenario("planar", ["noise.enabled=false", "sensors.image_velocity=difference"])
    return run(sc, engine=request.param)


@pytest.fixture(scope="session", params=["fast", "readable"])
def planar_lyapunov_identity(request):
    """As planar_lyapunov_paper but with R = I (gives up eq. 36), on each engine."""
    sc = load_scenario(
        "planar",
        [
            "noise.enabled=false",
            "sensors.image_velocity=difference",
            "controller.rotation=identity",
        ],
    )
    return run(sc, engine=request.param)
