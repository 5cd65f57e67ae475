"""Swap the plant for another implementation of the contract: `tlfm up --without plant` with
the shipped example driver (tlfm_ros/nodes/example_driver.py: a managed node around a
simulated board, applying /tlfm/motor_voltage_stamped) in its place. (test_up.py closes the
loop on test/standin_driver.py too, a rigid, decoupled two-motor arm that imports nothing of
tlfm_ros; its independence is checked here.)
The loop closes and the joints track the Genesio–Tesi reference: the controllers depend on
the topic contract, not on the emulated plant.

Controller: slow-only, with the rig profile at 1 kHz (config/rig.yaml), the loop under
SCHED_FIFO as a HIL loop is run. The
fast controller still runs (the mixer pairs τs with its τf = 0), and under the rig profile
it reads what a driver publishes (joint states, strain gauges, voltage) through the modal
observer instead of the simulation-only /tlfm/sim/modal_state, which no driver has. The
composite law is not for this stand-in: its fast part drives the modal estimate towards the
quasi-static deflection δ̄ the model predicts, which a rigid arm never shows (tried: tens of
mrad of tracking error). The graph runs until the loop has been closed for CLOSED s (the
nodes take 5-15 s to build on a loaded two-core machine), then gets Ctrl-C.
"""
import ast
import re
import shutil
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import rosgraph

from tlfm_ros.tools import launcher
from tlfm_ros.core import params


convert = pytest.importorskip("tlfm_ros.ros.convert")
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

pytestmark = pytest.mark.graph
STANDIN = Path(__file__).resolve().parents[1] / "standin_driver.py"
MAX_DURATION = 40.0   # s of wall time for `tlfm up` at most
CLOSED = 8.0          # s of closed loop before the graph is stopped
WINDOW = 3.0          # s: the tracking error is judged over the last seconds of the loop
RMS_BOUND, PEAK_BOUND = 0.005, 0.010   # rad, over the window (typically 0.4-2.5 / 1-4 mrad)
# The rig profile at the loop's 1 kHz (the stand-in samples and applies at that rate).
CONFIG, RATE = "rig", 1000.0
RT_PRIORITY = 50


def test_standin_imports_nothing_of_tlfm_ros():
    tree = ast.parse(STANDIN.read_text())
    modules = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    modules |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not [m for m in modules if m.split(".")[0] in ("tlfm_ros", "rosgraph")], modules


def driver_command(name, tmp_path):
    """(argv, its ready line on stdout) of driver ``name`` at RATE."""
    pfile = tmp_path / "driver.yaml"   # the graph's parameters, as a lab's driver reads them
    pfile.write_text(yaml.safe_dump(params.load(CONFIG, loop__mode="realtime").to_ros()))
    assert params.load(CONFIG)["loop.rate"] == RATE
    return launcher.node_argv("example_driver", ["--ros-args", "--params-file", str(pfile),
                                                 "-p", "autostart:=true"]), "example_driver: ready"


# the stand-in (which imports nothing of tlfm_ros) closes the loop in test_up.py; here the
# shipped example driver, judged on its tracking
# slow_e2e: in make test the README driver pair (test_readme_commands: the same example_driver
# and `tlfm up --without plant`, > 100 commands, 0 rejected) closes this loop
@pytest.mark.realtime   # judged on its tracking, under SCHED_FIFO where permitted
@pytest.mark.slow_e2e
@pytest.mark.parametrize("name", ["example_driver"])
def test_controllers_close_the_loop_on_a_driver(name, tmp_path, ros_env, procs, probe):
    states, refs, first_driven = [], [], []

    def on_state(msg):
        states.append(msg)
        if not first_driven and any(msg.effort):
            first_driven.append(convert.stamp_ns(msg.header.stamp) / 1e9)

    qos = QoSProfile(depth=20000, reliability=ReliabilityPolicy.BEST_EFFORT)
    probe.node.create_subscription(JointState, "/tlfm/joint_states", on_state, qos)
    probe.node.create_subscription(JointTrajectory, "/tlfm/reference", refs.append, qos)

    # as a HIL loop is run: the driver and the loop nodes under SCHED_FIFO (tlfm up
    # --rt-priority; chrt for the driver), where the machine permits it
    chrt = ["chrt", "-f", str(RT_PRIORITY)] if shutil.which("chrt") and rosgraph.fifo_allowed() else []
    argv, ready = driver_command(name, tmp_path)
    driver = procs.start([*chrt, *argv], ros_env)
    assert driver.wait_for_output(ready, timeout=60), driver.stderr()
    t_up = time.monotonic()
    up = procs.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--mode", "realtime",
                      "--without", "plant", "--controller", "slow-only", "--config", CONFIG,
                      "--duration", str(MAX_DURATION), "--run-dir", str(tmp_path / "up"),
                      "--rt-priority", str(RT_PRIORITY)], ros_env)

    def closed_for():
        """Seconds of driver samples since the first applied command (at rest with 0 V the
        applied torque is exactly 0, so the first non-zero effort is the first command)."""
        return convert.stamp_ns(states[-1].header.stamp) / 1e9 - first_driven[0] \
            if first_driven else 0.0

    # the nodes take seconds to build on a loaded machine: run until the loop has been closed
    # for CLOSED s (or --duration ends it), then stop the graph as Ctrl-C would
    deadline = time.monotonic() + MAX_DURATION + 30
    while up.popen.poll() is None and closed_for() < CLOSED:
        assert time.monotonic() < deadline, up.stderr()[-3000:]
        assert driver.popen.poll() is None, driver.stderr()[-3000:]
        probe.spin_until(Future(), 0.05)
    wall = time.monotonic() - t_up
    if up.popen.poll() is None:   # else --duration ended it (a slow start on a loaded machine)
        up.send(signal.SIGINT)
    while up.popen.poll() is None:
        assert time.monotonic() < deadline, up.stderr()[-3000:]
        probe.spin_until(Future(), 0.05)
    assert up.popen.returncode == 0, up.stderr()[-3000:]
    assert "nodes reference, slow_controller, fast_controller, mixer," in up.stderr()
    assert "modal observer" in up.stderr()  # the fast controller needs no simulation topic
    assert driver.stop(signal.SIGINT) == 0, driver.stderr()[-3000:]
    summary = driver.stdout().strip().splitlines()[-1]
    found = re.fullmatch(rf"{name}: (\d+) samples, (\d+) commands, 0 rejected; "
                         r"commands from (\d+) to (\d+) ns", summary)
    assert found, summary
    samples, n_commands, first_ns, last_ns = map(int, found.groups())

    # the loop: joint states stamped by the driver, references by the reference node, both
    # on the wall clock; it ran from the driver's first valid command to its last
    t = np.array([convert.stamp_ns(m.header.stamp) for m in states]) / 1e9
    theta = np.array([m.position for m in states])
    # the reference comes as previews: point i of a message at its stamp + time_from_start
    t_ref = np.array([convert.stamp_ns(m.header.stamp) + p.time_from_start.sec * 10**9
                      + p.time_from_start.nanosec for m in refs for p in m.points]) / 1e9
    yd = np.array([p.positions for m in refs for p in m.points])
    order = np.argsort(t_ref)
    t_ref, yd = t_ref[order], yd[order]
    t_first, t_end = first_ns / 1e9, min(last_ns / 1e9, t_ref[-1]) - 0.05
    window = (t > t_end - WINDOW) & (t <= t_end)
    error = np.c_[[theta[window, j] - np.interp(t[window], t_ref, yd[:, j]) for j in (0, 1)]].T
    closed = t_end - t_first
    start = np.searchsorted(t, t_first)
    start_error = np.abs(theta[start] - [np.interp(t[start], t_ref, yd[:, j]) for j in (0, 1)])
    rms = np.sqrt(np.mean(error ** 2, axis=0))
    peak = np.abs(error).max(axis=0)
    span = np.ptp(yd[(t_ref > t_end - WINDOW) & (t_ref <= t_end)], axis=0)
    print(f"\nswap ({CONFIG}, {name} at {RATE:g} Hz): {samples} samples, {n_commands} "
          f"commands ({n_commands / closed:.0f}/s) over the {closed:.1f} s the loop was closed "
          f"({wall:.1f} s after `tlfm up` started); "
          f"initial error {start_error.max() * 1e3:.0f} mrad; "
          f"over the last {WINDOW:g} s: tracking error rms {rms[0] * 1e3:.2f} / "
          f"{rms[1] * 1e3:.2f} mrad, peak {peak[0] * 1e3:.2f} / {peak[1] * 1e3:.2f} mrad "
          f"(reference moved {span[0] * 1e3:.1f} / {span[1] * 1e3:.1f} mrad meanwhile)")
    assert closed > WINDOW + 1.0, "the loop ran long enough to judge the tracking"
    # the loop's rate is the driver's own count; the probe (best effort, in this test's Python
    # process) only needs enough of the states to judge the tracking (it saw 20 % in a loaded CI)
    assert n_commands / closed > 0.9 * RATE
    assert window.sum() > 0.1 * RATE * WINDOW
    assert rms.max() < RMS_BOUND and peak.max() < PEAK_BOUND
