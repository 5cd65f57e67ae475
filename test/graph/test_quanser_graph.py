"""Quanser's LQR in the lockstep graph: `tlfm up --config quanser --controller quanser_fsf
--record BAG` gives the offline run's bits, and `tlfm validate BAG` re-simulates the bag to
NRMSE 0 (the emulator against itself). The fast_controller reads the gauges (α through the
profile's 2 Hz deflection chain, as offline) and not the simulation-only modal state, which
Quanser's law does not read (Law.needs)."""
import json
import sys

import numpy as np
import pytest

import rosgraph
from tlfm_ros import cli, contract
from tlfm_ros.core import params
from tlfm_ros.offline.sim import simulate
from tlfm_ros.core.timeseries import read_bag

pytestmark = pytest.mark.graph
#: s: past link 2's 0.2 s and link 1's 1.0 s bias windows, so α of both links drives the law
DURATION = 1.1


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """(bag, what tlfm up said, the offline run's columns) of one short lockstep run,
    recorded; the offline run is computed here while the graph runs."""
    tmp = tmp_path_factory.mktemp("quanser_graph")
    registry = rosgraph.Processes(tmp)
    proc = registry.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--mode", "lockstep",
                           "--config", "quanser", "--controller", "quanser_fsf",
                           "--duration", str(DURATION), "--record", str(tmp / "rec"),
                           "--run-dir", str(tmp / "up")], rosgraph.make_env())
    try:
        cols = simulate(params.load("quanser", controller__name="quanser_fsf"), DURATION)
        proc.popen.wait(timeout=150)
    finally:
        registry.stop_all()
    assert proc.popen.returncode == 0, proc.stderr()[-3000:]
    return tmp / "rec", proc.stdout() + proc.stderr(), cols


def test_lockstep_graph_runs_quanser_s_fsf_to_the_bit(recorded, ros_env):
    rec, said, cols = recorded
    reads = ", ".join(sorted((contract.JOINT_STATES, contract.REFERENCE,
                              contract.TIP_DEFLECTION)))
    assert f"modal state from nowhere (no selected law reads it); reads {reads}" in said

    back = read_bag(rec)
    assert len(back["theta_1"]) == len(cols["theta_1"]) == 551
    assert not np.any(back["tau_s_1"]) and np.abs(cols["tip_meas_1"][-40:]).max() > 1e-4
    assert np.abs(cols["tip_meas_2"]).max() > 1e-3
    # the bag's joint states and gauges are what the rig measures: the offline *_meas columns
    pairs = [(f"{n}_{j}", f"{n}_{j}") for n in ("tau_s", "tau_f", "v") for j in (1, 2)]
    pairs += [(f"{n}_{j}", f"{n}_meas_{j}") for n in ("theta", "theta_dot", "tip") for j in (1, 2)]
    for bag_name, run_name in pairs:
        assert np.array_equal(back[bag_name].view(np.uint64), cols[run_name].view(np.uint64)), \
            bag_name


def test_tlfm_validate_re_simulates_the_recorded_bag_to_nrmse_0(recorded, ros_env, tmp_path):
    rec, _, _ = recorded
    assert params.load(rec / "params.yaml")["controller.name"] == "quanser_fsf"  # tlfm up's
    assert cli.main(["validate", str(rec), "--out", str(tmp_path / "val")]) == 0
    summary = json.loads((tmp_path / "val" / "validation.json").read_text())
    assert summary["controller"] == "quanser_lqr (fsf)"
    assert summary["profile"] == str(rec / "params.yaml")
    for name, s in summary["signals"].items():
        assert s["nrmse"] < 1e-12, name
        assert s["peak_measured"] > 1e-4, name
    assert "commanded currents" in (tmp_path / "val" / "validation.md").read_text()
