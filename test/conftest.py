"""Shared fixtures: one planner (its solvers are built once per test session), the default
plan, and a ROS domain of its own per test (localhost discovery, platform notes)."""
import os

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


_DOMAIN = [20 + os.getpid() % 60]


@pytest.fixture
def domain(monkeypatch):
    """A fresh ROS_DOMAIN_ID for the test's graph, localhost discovery, UDP only."""
    _DOMAIN[0] = 20 + (_DOMAIN[0] - 19) % 200
    monkeypatch.setenv("ROS_DOMAIN_ID", str(_DOMAIN[0]))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    return _DOMAIN[0]
