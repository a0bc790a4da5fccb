"""Shared fixtures: one planner (its solvers are built once per test session) and the default plan."""
import pytest

from biped_planner.gait import GaitSpec
from biped_planner.planner import Planner


@pytest.fixture(scope="session")
def planner():
    return Planner()


@pytest.fixture(scope="session")
def plan(planner):
    p = planner.plan(GaitSpec())
    assert p.success, p.message
    return p
