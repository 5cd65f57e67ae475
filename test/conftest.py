"""Shared fixtures for graph tests (see rosgraph.py): isolated ROS env, processes, probe."""
import pytest

import rosgraph


def pytest_collection_modifyitems(config, items):
    """Tests using ros_env are graph tests; skip graph tests when ROS is not importable. A
    graph test that fails is not run again: one that is timing-sensitive judges by the
    loop's own counts (/diagnostics, the nodes' counters) and waits on conditions."""
    for item in items:
        if "ros_env" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.graph)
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
    registry.stop_all(together=True)   # the stops (≈ 1.5 s each) overlap


@pytest.fixture
def probe(ros_env):
    """An rclpy node in the test process, in ros_env's domain."""
    with rosgraph.Probe(ros_env) as node:
        yield node
