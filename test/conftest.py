"""Shared fixtures and helpers of the suite.

- ``planner`` / ``plan``: one planner (its solvers are built once per session) and the default
  plan.
- ``domain``: a ROS domain of the test's own, reserved with ``domain_coordinator`` (one
  allocator for the whole suite). Contexts get it through ``domain_id=``, child processes
  through ``env=`` (:func:`ros_env`); ``os.environ`` is never changed.
- ``ros``: a context on that domain with an executor and ``spin_until``.
- ``rng``: a numpy Generator seeded from the test's own id (the same draws whatever runs first).
- ``node_executables``: the node executables setup.py installs (NODE_EXECUTABLES, parsed).
- :func:`sim_time_stamp_problems`: the header stamps of a bag that are not sim time.
- ``demo_run``: one 4-step demo recorded to a bag (its summary dict; ``["bag"]`` is the bag
  folder), shared by the session's tests that read a demo bag.

The CasADi compile cache of the tests is ``build/casadi-cache`` (unless ``BIPED_CACHE_DIR`` is
set): it persists across runs, git ignores it, ``make clean`` removes it, and the tests never
grow the user's own cache.
"""
import ast
import os
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("BIPED_CACHE_DIR", str(REPO / "build" / "casadi-cache"))

from biped_planner.gait import GaitSpec  # noqa: E402 - after the cache location is set
from biped_planner.planner import Planner  # noqa: E402

#: What every ROS process of the suite needs besides its domain (platform notes).
ROS_ENVIRONMENT = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                   "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "AMENT_PREFIX_PATH": sys.prefix}


# Hypothesis draws the same examples on every run (CI must not find a new case by chance; a
# case worth keeping goes into the test as an @example).
settings.register_profile("suite", derandomize=True)
settings.load_profile("suite")


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: takes more than ~20 s (a walk, a solver build)")
    config.addinivalue_line("markers", "bench: the contract of a benchmark command (its figures "
                                       "are printed, not asserted)")


@pytest.fixture(scope="session")
def planner():
    return Planner()


@pytest.fixture(scope="session")
def plan(planner):
    p = planner.plan(GaitSpec())
    assert p.success, p.message
    return p


class _Selector:
    """Hands out domains 1..100 in turn over the session (a test's domain is never the one
    the previous test used, so nothing left of it can talk to the next)."""

    def __init__(self):
        self._next = 0

    def __call__(self):
        self._next = self._next % 100 + 1
        return self._next


_SELECTOR = _Selector()


@pytest.fixture
def domain():
    """A ROS domain id reserved for this test (domain_coordinator: a port per domain)."""
    from domain_coordinator import domain_id

    with domain_id(selector=_SELECTOR) as d:
        yield d


def ros_env(domain_id: int) -> dict:
    """The environment of a child process on ``domain_id``."""
    return dict(os.environ, **ROS_ENVIRONMENT, ROS_DOMAIN_ID=str(domain_id))


class Ros:
    """A context on the test's domain, an executor and a way to spin until a condition."""

    def __init__(self, context, executor, domain_id):
        self.context, self.executor, self.domain_id = context, executor, domain_id

    def add(self, *nodes):
        for node in nodes:
            self.executor.add_node(node)
        return nodes[0] if len(nodes) == 1 else nodes

    def spin_until(self, condition, timeout_s: float = 120.0) -> bool:
        from biped_planner.ros.runtime import spin_until

        return spin_until(self.executor, condition, timeout_s=timeout_s, period_s=0.02)


@pytest.fixture
def ros(domain):
    """A fresh context on the test's domain; its nodes are destroyed at the end."""
    from rclpy.executors import SingleThreadedExecutor

    from biped_planner.ros.runtime import ros_context

    with ros_context(domain_id=domain) as context:
        executor = SingleThreadedExecutor(context=context)
        yield Ros(context, executor, domain)
        for node in list(executor.get_nodes()):
            executor.remove_node(node)
            node.destroy_node()


@pytest.fixture
def rng(request):
    """A numpy Generator seeded from the test's id."""
    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))


@pytest.fixture(scope="session")
def node_executables():
    """Names of setup.py's NODE_EXECUTABLES (parsed, not executed)."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "NODE_EXECUTABLES" for t in node.targets):
            return [spec.split("=", 1)[0].strip() for spec in ast.literal_eval(node.value)]
    raise AssertionError("setup.py defines no NODE_EXECUTABLES list")


def _stamps_ns(msg):
    """The header stamps of a deserialised message (a MarkerArray: each marker's), in ns."""
    if hasattr(msg, "header"):
        return [msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec]
    return [s for m in getattr(msg, "markers", ()) for s in _stamps_ns(m)]


#: How far (s of sim time) a stamp may lie from the clock the recorder had when it took the
#: message. DDS orders samples within a topic, not across topics: a reliable sample lost on
#: loopback holds its topic's later samples until the writer repairs it, while /clock goes on.
#: Measured: 0 here (two robots and two busy loops on 2 cores, 2026-12-24); one CI run (stop 19)
#: took a burst of /robot2/biped/contact at least 9.6 ms behind /robot2/clock (only the tail of
#: that list was printed). 0.1 s is a sixth of a step: a node on wall time, on a stale time or
#: stamping 0 is still far outside it.
DELIVERY_SKEW_S = 0.1


def sim_time_stamp_problems(bag, clock_topic: str = "/clock"):
    """Read ``bag``; returns (wrong, checked): the (topic, stamp, clock) of each header stamp
    that is not a time ``clock_topic`` took (exactly, to the ns: every node stamps with the
    sim time it was given), goes back on its topic (against its last good stamp), or lies
    more than ``DELIVERY_SKEW_S`` from the last clock message before it in file order (the
    order the recorder took them); and the number of stamps checked per topic (stamps before
    the first clock message are not: no sim time yet)."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(bag)]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        records = []
        for path in sorted(Path(bag).glob("*.mcap")):
            with open(path, "rb") as f:
                for _, channel, m in make_reader(f).iter_messages(log_time_order=False):
                    topic = channel.topic
                    records.append((topic, reader.deserialize(m.data, types[topic])))
        times = {msg.clock.sec * 10**9 + msg.clock.nanosec
                 for topic, msg in records if topic == clock_topic}
        clock, last, checked, wrong = None, {}, {}, []
        for topic, msg in records:
            if topic == clock_topic:
                clock = msg.clock.sec + 1e-9 * msg.clock.nanosec
                continue
            for stamp_ns in _stamps_ns(msg):
                if clock is None:
                    continue
                stamp = 1e-9 * stamp_ns
                checked[topic] = checked.get(topic, 0) + 1
                if stamp_ns not in times or abs(stamp - clock) > DELIVERY_SKEW_S \
                        or stamp_ns < last.get(topic, 0):
                    wrong.append((topic, stamp, clock))
                else:                          # "goes back" against the last good stamp
                    last[topic] = stamp_ns
    return wrong, checked


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """A 4-step demo recorded to a bag (the recorder in its child process), on a domain
    reserved for it; shared by every test that reads a demo bag."""
    from domain_coordinator import domain_id

    from biped_controller.app.demo import DemoConfig, run_demo

    bag = tmp_path_factory.mktemp("runs") / "demo_bag"
    with domain_id() as domain:
        r = run_demo(DemoConfig(steps=4, eigenvalue=False, bag_dir=str(bag), domain_id=domain,
                                probe_s=0),
                     progress=lambda line: None)
    assert r["steps_walked"] == 4 and not r["fell"]
    return r
