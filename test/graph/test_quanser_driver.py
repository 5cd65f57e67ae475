"""quanser_driver against the test double of quanser.hardware (test/hil_double, on the plant
model), as a lab would run it: the graph closes the loop through the driver (`tlfm up --mode
realtime --without plant --config quanser_hil`) at 500 Hz and 1 kHz; hostile commands with no
mixer give only in-range outputs; every way of stopping leaves zero outputs, the amplifiers
disabled and the card closed; the board's watchdog expiring is reported; no quanser module
gives one line. Judged on the double's record of every call it got (and the driver's counts),
not on a probe in this loaded process.
"""
import json
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import rosgraph
from tlfm_ros.tools import launcher

convert = pytest.importorskip("tlfm_ros.ros.convert")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from tlfm_ros.ros.lifecycle_client import LifecycleClient  # noqa: E402

DOUBLE = Path(__file__).resolve().parents[1] / "hil_double"
COMMANDER = Path(__file__).resolve().parents[1] / "hostile_commander.py"
LIMIT_V = 2.0 * np.array([0.94, 1.2])     # |V_AO| at the AMPAQ's current limits (V_AO = -2 I)
DISABLED = [1, 1, 0]                      # amplifier enables (active low) off, master off
CONFIG = "config/quanser_hil.yaml"
#: this shared 2-core machine stalls a process for 0.5 s now and then: the board's 0.1 s
#: watchdog would expire (the expiry has its own test); a rig's PC under SCHED_FIFO does not
ROOMY_WATCHDOG = ("-p", "quanser.watchdog_timeout:=2.0")
#: as a HIL loop is run: the loop nodes under SCHED_FIFO where the machine permits it
#: (test_swap.py does the same), the driver's sample thread above them (at the same priority
#: the loop nodes' threads hold the cores for 0.1 s now and then: the task buffer overflows)
RT_PRIORITY, DRIVER_PRIORITY = 50, 60
CLOSED_S = 3.0                            # s of closed loop before the graph gets Ctrl-C


REALTIME = (["-p", f"rt_priority:={DRIVER_PRIORITY}"], ["--rt-priority", str(RT_PRIORITY)]) \
    if rosgraph.fifo_allowed() else ([], [])


def env_with_double(ros_env, tmp_path, **faults):
    env = dict(ros_env, PYTHONPATH=f"{DOUBLE}:{ros_env['PYTHONPATH']}",
               QUANSER_DOUBLE_RECORD=str(tmp_path / "record.json"))
    env.update({f"QUANSER_DOUBLE_{k.upper()}": str(v) for k, v in faults.items()})
    return env


def start_driver(procs, env, rate, *extra, wait=True):
    argv = launcher.node_argv("quanser_driver", ["--ros-args", "--params-file",
                              str(rosgraph.REPO / CONFIG), "-p", f"loop.rate:={rate}",
                              "-p", "autostart:=true", *extra])
    driver = procs.start(argv, env)
    if wait:
        assert driver.wait_for_output("quanser_driver: ready", timeout=60), driver.stderr()[-2000:]
    return driver


def record(tmp_path):
    return json.loads((tmp_path / "record.json").read_text())["calls"]


def assert_left_safe(calls):
    """The last calls: zero written, amplifiers disabled, task stopped and deleted, closed."""
    names = [c["call"] for c in calls]
    assert names[-1] == "close" and not calls[-1]["enabled"], names[-6:]
    assert calls[-1]["ao"][:2] == [0.0, 0.0]
    assert "task_stop" in names[-4:] and "task_delete" in names[-3:], names[-6:]
    last_write = [c for c in calls if c["call"] == "write_analog"][-1]
    last_digital = [c for c in calls if c["call"] == "write_digital"][-1]
    assert last_write["values"] == [0.0, 0.0] and last_digital["values"] == DISABLED


def analog_writes(calls):
    return [c for c in calls if c["call"] == "write_analog"]


@pytest.mark.realtime   # the board is sampled at >= 0.9 of its rate
@pytest.mark.parametrize("rate, stop", [(500.0, signal.SIGINT), (1000.0, signal.SIGTERM)])
def test_the_graph_closes_the_loop_through_the_driver(rate, stop, tmp_path, ros_env, procs, probe):
    env = env_with_double(ros_env, tmp_path)
    driver = start_driver(procs, env, rate, *ROOMY_WATCHDOG, *REALTIME[0], wait=False)
    commands = []
    probe.node.create_subscription(JointState, "/tlfm/motor_voltage_stamped",
                                   lambda m: commands.append(time.monotonic()), 10)
    up = procs.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--mode", "realtime",
                      "--without", "plant", "--config", str(rosgraph.REPO / CONFIG),
                      "--controller", "slow-only", "--set", f"loop.rate={rate}",
                      "--duration", "60", "--run-dir", str(tmp_path / "up"), *REALTIME[1]], env)
    deadline = time.monotonic() + 90   # the nodes take 5-20 s to build on a loaded machine
    while not commands or time.monotonic() - commands[0] < CLOSED_S:
        assert time.monotonic() < deadline and up.popen.poll() is None, up.stderr()[-3000:]
        assert driver.popen.poll() is None, driver.stderr()[-3000:]
        probe.spin_until(Future(), 0.1)
    up.send(signal.SIGINT)
    while up.popen.poll() is None:
        assert time.monotonic() < deadline + 30, up.stderr()[-3000:]
        probe.spin_until(Future(), 0.1)
    assert up.popen.returncode == 0, up.stderr()[-3000:]
    assert driver.stop(stop) == 0, driver.stderr()[-3000:]
    calls = record(tmp_path)
    names = [c["call"] for c in calls]
    start = calls[names.index("task_start")]
    assert start["clock"] == 0 and start["frequency"] == rate   # HARDWARE_CLOCK_0 at the rate
    # the board's watchdog armed with zero outputs and tristate (disabled) enables
    assert calls[names.index("watchdog_set_analog_expiration_state")]["values"] == [0.0, 0.0]
    assert calls[names.index("watchdog_set_digital_expiration_state")]["states"] == [2, 2, 2]
    armed = calls[names.index("watchdog_start")]
    writes = analog_writes(calls)
    driven = [w for w in writes if w["values"] != [0.0, 0.0]]
    assert driven and all(w["enabled"] and w["t"] > armed["t"] for w in driven)
    # one analog write per sample from activation to the stop, within the amplifier's limits
    loop = [w["sample"] for w in writes if armed["sample"] < w["sample"] < calls[-1]["sample"]]
    per_sample = np.bincount(loop)[armed["sample"] + 1:]
    assert per_sample.min() == per_sample.max() == 1, np.unique(per_sample, return_counts=True)
    volts = np.array([w["values"] for w in writes])
    assert np.isfinite(volts).all() and (np.abs(volts) <= LIMIT_V + 1e-12).all()
    # joint_states at the rate: the samples the driver published over the task's run
    summary = driver.stdout().strip().splitlines()[-1]
    samples = int(summary.split()[1])
    span = calls[-1]["t"] - start["t"]
    commands = int(summary.split()[5])
    print(f"\nquanser_driver at {rate:g} Hz: {samples} samples in {span:.1f} s "
          f"({samples / span:.0f}/s), {commands} commands; {summary}")
    assert samples / span >= 0.9 * rate
    assert commands > 0   # the graph answered (how often depends on this machine's load)
    assert_left_safe(calls)


def test_hostile_commands_give_only_in_range_outputs_and_lifecycle_stops_safe(
        tmp_path, ros_env, procs, probe):
    env = env_with_double(ros_env, tmp_path)
    driver = start_driver(procs, env, 1000.0, *ROOMY_WATCHDOG, *REALTIME[0])
    commander = procs.start([sys.executable, str(COMMANDER), "--ros-args", "-p", "duration:=3.0",
                             "-p", "per_ms:=5", "-p", "stale:=true"], env)
    assert commander.wait_for_output("hostile: ", count=2, timeout=60), commander.stderr()
    client = LifecycleClient(probe.node, "/tlfm/quanser_driver")
    for label in ("deactivate", "cleanup", "shutdown"):
        future = client.transition(label)
        probe.spin_until(future, 10)
        assert future.done() and future.result().success, label
    assert driver.popen.wait(timeout=20) == 0, driver.stderr()[-3000:]
    calls = record(tmp_path)
    volts = np.array([w["values"] for w in analog_writes(calls)])
    # only the finite ±1e9 / ±1e308 A commands are taken, clipped to the limits (V_AO = -2 I);
    # NaN, inf, wrong lengths or names, future and stale stamps (0.5 A: -1 V) never applied
    written = {tuple(v) for v in volts.round(12).tolist()}
    assert written <= {(0.0, 0.0), (-1.88, 2.4), (1.88, -2.4)}, written
    assert (-1.88, 2.4) in written and (1.88, -2.4) in written
    summary = driver.stdout().strip().splitlines()[-1]
    assert int(summary.split()[7]) > 0, summary          # rejected
    assert_left_safe(calls)
    names = [c["call"] for c in calls]
    assert names.index("watchdog_stop") < names.index("close")


@pytest.fixture(scope="module")
def without_quanser(tmp_path_factory):
    """quanser_driver with no quanser module to import (its Proc), started by the test before
    test_without_the_quanser_module_one_line_and_a_failure_code so that its start (≈2 CPU-s)
    overlaps that test's run; it joins no graph."""
    tmp = tmp_path_factory.mktemp("without_quanser")
    registry = rosgraph.Processes(tmp)
    yield registry.start(launcher.node_argv("quanser_driver", [
        "--ros-args", "--params-file", str(rosgraph.REPO / CONFIG)]), rosgraph.make_env())
    registry.stop_all()


@pytest.mark.usefixtures("without_quanser")   # judged by the next test; started alongside
def test_an_error_in_the_loop_and_a_watchdog_expiry_leave_the_board_safe(
        tmp_path, ros_env, procs, probe):
    env = env_with_double(ros_env, tmp_path, stall_at=600, stall_s=0.3, fail_at=1400)
    diagnostics = []
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 100)
    driver = start_driver(procs, env, 500.0)
    deadline = time.monotonic() + 60
    while driver.popen.poll() is None:
        assert time.monotonic() < deadline, driver.stderr()[-3000:]
        probe.spin_until(Future(), 0.2)
    assert driver.popen.returncode == 1, driver.stderr()[-3000:]
    err = driver.stderr()
    assert "fault: the board's watchdog expired" in err, err[-3000:]
    assert "board: communication lost" in err, err[-3000:]
    calls = record(tmp_path)
    names = [c["call"] for c in calls]
    assert "expired" in names and "overflow" in names
    # after the expiry the driver wrote nothing until the card closed (an expired card refuses)
    expiry = names.index("expired")
    assert "write_analog" not in names[expiry:], names[expiry:]
    assert names[-3:] == ["task_stop", "task_delete", "close"] and not calls[-1]["enabled"]
    statuses = [s for m in diagnostics for s in m.status if s.name == "quanser_driver: board"]
    assert any(s.message.startswith("the board's watchdog expired") for s in statuses)


def test_without_the_quanser_module_one_line_and_a_failure_code(without_quanser, ros_env):
    driver = without_quanser
    assert driver.popen.wait(timeout=60) != 0
    # (Fast DDS may say that it falls back from shared memory: the middleware's, not ours)
    lines = [line for line in driver.stderr().strip().splitlines() if "RTPS_TRANSPORT" not in line]
    assert len(lines) == 1 and "install the Quanser SDK" in lines[0], lines
