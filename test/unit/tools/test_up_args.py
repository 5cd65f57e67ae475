"""`tlfm up`'s per-node arguments (tlfm_ros/tools/up.py), without starting a graph."""
import argparse

import pytest

from tlfm_ros.tools import up


def _args(*argv):
    parser = argparse.ArgumentParser()
    up.add_arguments(parser)
    return parser.parse_args(list(argv))


def _wait_for(argv):
    found = [a for a in argv if a.startswith("wait_for:=")]
    return found[0].removeprefix("wait_for:=").split(",") if found else []


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_the_plant_waits_for_every_other_node_it_is_started_with(mode):
    """Step 0 (lockstep) or the clock (realtime) waits until every other node listens, so a
    realtime duration counts the loop's time, not the graph's start-up."""
    others = ["recorder", "reference", "slow_controller", "fast_controller", "mixer"]
    argv = up.node_args("plant", _args("--duration", "3"), mode, others)
    assert "duration:=3.0" in argv
    assert _wait_for(argv) == others


def test_a_node_left_out_is_not_waited_for():
    others = ["reference", "slow_controller", "fast_controller"]   # --without mixer
    argv = up.node_args("plant", _args(), "realtime", others)
    assert _wait_for(argv) == others


def test_only_the_plant_gets_a_start_gate():
    for name in ("reference", "slow_controller", "fast_controller", "mixer"):
        assert _wait_for(up.node_args(name, _args(), "realtime", ["plant"])) == []
