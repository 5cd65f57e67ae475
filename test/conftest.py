"""Shared fixtures for graph tests (see rosgraph.py): isolated ROS env, processes, probe."""
from pathlib import Path

import pytest

import rosgraph


GRAPH_DIR = Path(__file__).resolve().parent / "graph"


def pytest_collection_modifyitems(config, items):
    """Tests using ros_env are graph tests; skip graph tests when ROS is not importable. A
    graph test that fails is not run again: one that is timing-sensitive judges by the
    loop's own counts (/diagnostics, the nodes' counters) and waits on conditions.

    Under pytest-xdist (`make test`: -n 2 --dist loadgroup) every test of test/graph/ and
    every graph test is in one group, so they run one after another on one worker (one graph
    at a time, module fixtures shared) while the other worker runs the unit tests."""
    for item in items:
        if "ros_env" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.graph)
        if item.get_closest_marker("graph") or GRAPH_DIR in Path(item.fspath).parents:
            item.add_marker(pytest.mark.xdist_group("graph"))
        if rosgraph.ROS_IMPORT_ERROR and item.get_closest_marker("graph"):
            reason = f"ROS 2 not importable: {rosgraph.ROS_IMPORT_ERROR}"
            item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture
def ros_env():
    """Environment for ROS child processes: LOCALHOST discovery and a fresh ROS_DOMAIN_ID."""
    return rosgraph.make_env()


@pytest.fixture
def procs(tmp_path):
    """Start processes with procs.start(argv, env); all are stopped by PID afterwards."""
    registry = rosgraph.Processes(tmp_path)
    yield registry
    registry.stop_all()


@pytest.fixture
def probe(ros_env):
    """An rclpy node in the test process, in ros_env's domain."""
    with rosgraph.Probe(ros_env) as node:
        yield node
