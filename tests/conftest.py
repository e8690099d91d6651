"""Shared fixtures: the paper's robots, built once per session."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.model import Robot


@pytest.fixture(
    scope="session",
    params=[(1, "fixed"), (1, "attitude"), (2, "fixed"), (2, "attitude")],
    ids=["s1-fixed", "s1-attitude", "s2-fixed", "s2-attitude"],
)
def paper_robot(request: pytest.FixtureRequest) -> Robot:
    scenario, base = request.param
    return Robot.paper(scenario, base)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20250131)
