"""tlfm_ros.ros (runtime, qos, convert) and tlfm_ros.tools.launcher."""
import math
import os
import re
import runpy
import signal
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

import rosgraph

convert = pytest.importorskip("tlfm_ros.ros.convert")
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from tlfm_ros import contract  # noqa: E402
from tlfm_ros.tools import launcher
from tlfm_ros.ros import qos, runtime  # noqa: E402

NAMES = ["joint_1", "joint_2"]


# ---- convert ------------------------------------------------------------------------------

@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901_234_567, -1])
def test_stamp_round_trip_is_exact(ns):
    stamp = convert.to_time_msg(ns)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert convert.stamp_ns(stamp) == ns


@pytest.mark.parametrize("ns", [0, 1_000_000_001, 1_797_311_508_751_051_747, -1])
def test_the_stamp_of_a_serialized_message_is_read_from_its_bytes(ns):
    from rclpy.serialization import serialize_message

    data = serialize_message(convert.joint_state_msg(ns, NAMES, [1.0, 2.0]))
    assert convert.raw_stamp_ns(data) == ns
    with pytest.raises(convert.MessageError, match="no header stamp"):
        convert.raw_stamp_ns(b"\x00\x01\x00\x00")


def test_joint_state_round_trip():
    pos, vel, eff = [0.1, -2.5e-7], np.array([1.0 / 3.0, -0.0]), (4, 5)
    msg = convert.joint_state_msg(7 * 10**15 + 3, NAMES, pos, vel, eff)
    stamp, p, v, e = convert.from_joint_state(msg, NAMES)
    assert stamp == 7 * 10**15 + 3
    assert p.tolist() == pos and v.tolist() == vel.tolist() and e.tolist() == [4.0, 5.0]


def test_joint_state_optional_fields():
    msg = convert.joint_state_msg(1, NAMES, None, effort=[1.0, 2.0])
    _, p, v, e = convert.from_joint_state(msg, NAMES, require=("effort",))
    assert p is None and v is None and e.tolist() == [1.0, 2.0]
    with pytest.raises(convert.MessageError, match="position"):
        convert.from_joint_state(msg, NAMES)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_joint_state_rejects_non_finite(bad):
    msg = convert.joint_state_msg(1, NAMES, [0.0, bad])
    with pytest.raises(convert.MessageError, match="not finite"):
        convert.from_joint_state(msg, NAMES)


def test_joint_state_is_read_by_name():
    """Any order and extra joints are accepted (a robot's /joint_states); values come out in
    the expected order."""
    swapped = convert.joint_state_msg(7, ["joint_2", "joint_1"], [2.0, 1.0], [0.2, 0.1])
    stamp, pos, vel, eff = convert.from_joint_state(swapped, NAMES)
    assert (stamp, pos.tolist(), vel.tolist(), eff) == (7, [1.0, 2.0], [0.1, 0.2], None)
    extra = convert.joint_state_msg(7, ["gripper", "joint_2", "wrist", "joint_1"],
                                    [math.nan, 2.0, 9.0, 1.0])   # only the joints used must be finite
    assert convert.from_joint_state(extra, NAMES)[1].tolist() == [1.0, 2.0]
    assert convert.name_index(["gripper", "joint_2", "wrist", "joint_1"], tuple(NAMES)) == (3, 1)
    assert convert.name_index(NAMES, tuple(NAMES)) is None


def test_joint_state_rejects_missing_names_and_wrong_lengths():
    with pytest.raises(convert.MessageError, match="no joint_2 among names"):
        convert.from_joint_state(convert.joint_state_msg(1, ["joint_1", "j2"], [0, 0]), NAMES)
    with pytest.raises(convert.MessageError, match="repeated names"):
        convert.from_joint_state(convert.joint_state_msg(
            1, ["joint_1", "joint_2", "joint_1"], [0, 0, 0]), NAMES)
    msg = convert.joint_state_msg(1, NAMES, [0.0, 0.0], velocity=[1.0])
    with pytest.raises(convert.MessageError, match="velocity: 1 values, expected 2"):
        convert.from_joint_state(msg, NAMES)
    msg = convert.joint_state_msg(1, ["x", "joint_2", "joint_1"], [0.0, 0.0, 0.0], velocity=[1.0, 2.0])
    with pytest.raises(convert.MessageError, match="velocity: 2 values for 3 names"):
        convert.from_joint_state(msg, NAMES, require=("position", "velocity"))
    assert issubclass(convert.MessageError, ValueError)


def test_name_index_cache_stays_bounded():
    for i in range(500):
        with pytest.raises(convert.MessageError):
            convert.name_index([f"x{i}", "joint_1"], tuple(NAMES))
        convert.name_index([f"x{i}", "joint_1", "joint_2"], tuple(NAMES))
    assert len(convert._INDEX) <= convert._INDEX_SIZE


def test_float64_array():
    values = [12.5, -1e-9]
    assert convert.from_float64_array(convert.float64_array_msg(values), 2).tolist() == values
    with pytest.raises(convert.MessageError, match="3 values"):
        convert.from_float64_array(convert.float64_array_msg([1, 2, 3]), 2)
    with pytest.raises(convert.MessageError, match="not finite"):
        convert.from_float64_array(convert.float64_array_msg([1, math.nan]), 2)


def test_trajectory_preview_round_trip_and_checks():
    dt = 1_000_000
    pos, vel, acc = [[0.1, 0.2], [1.1, 1.2]], [[0.3, 0.4], [1.3, 1.4]], [[0.5, 0.6], [1.5, 1.6]]
    msg = convert.trajectory_msg(5_000_000, NAMES, dt, pos, vel, acc)
    assert [p.time_from_start.nanosec for p in msg.points] == [0, dt]
    stamp, p, v, a = convert.from_trajectory(msg, NAMES, dt)
    assert stamp == 5_000_000
    assert (p.tolist(), v.tolist(), a.tolist()) == (pos, vel, acc)
    with pytest.raises(convert.MessageError, match="names"):
        convert.from_trajectory(msg, ["a", "b"], dt)
    with pytest.raises(convert.MessageError, match="point 1 at 0.001000000 s, expected 0.002"):
        convert.from_trajectory(msg, NAMES, 2 * dt)      # points not at the loop period
    msg.points[1].accelerations = [0.5, math.nan]
    with pytest.raises(convert.MessageError, match=r"points\[1\].accelerations: not finite"):
        convert.from_trajectory(msg, NAMES, dt)
    msg.points = []
    with pytest.raises(convert.MessageError, match="no points"):
        convert.from_trajectory(msg, NAMES, dt)


def test_clock_msg():
    assert convert.stamp_ns(convert.clock_msg(3_000_000_001).clock) == 3_000_000_001


def test_loop_qos():
    """REP 2003 in realtime: publishers reliable with a shallow queue, the loop's readers best
    effort (so both kinds of peer match); lockstep reliable and deep in both roles."""
    from rclpy.qos import ReliabilityPolicy as R

    pub, sub = (qos.topic_qos(contract.JOINT_STATES, "realtime", r) for r in contract.ROLES)
    assert (pub.reliability, sub.reliability) == (R.RELIABLE, R.BEST_EFFORT)
    assert 1 <= pub.depth <= 10 and sub.depth == 1
    for role in contract.ROLES:
        p = qos.topic_qos(contract.MOTOR_VOLTAGE, "lockstep", role)
        assert p.reliability == R.RELIABLE and p.depth == 1000
        assert qos.topic_qos(contract.REFERENCE, "realtime", role).durability.name == "TRANSIENT_LOCAL"
    assert qos.RELIABLE.depth == 1000
    with pytest.raises(ValueError, match="lockstep"):
        qos.topic_qos(contract.JOINT_STATES, "fast")
    with pytest.raises(ValueError, match="role"):
        contract.topic_qos(contract.JOINT_STATES, "realtime", "reader")


# ---- runtime: parameters, spin, run -------------------------------------------------------

def _context(env):
    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    return context


def test_parameters_dict_and_declare_defaults(ros_env):
    context = _context(ros_env)
    node = Node(
        "p", context=context, automatically_declare_parameters_from_overrides=True,
        parameter_overrides=[Parameter("arm.mass", value=2), Parameter("arm.v", value=[1.0, 2.0])],
    )
    runtime.declare_defaults(node, {"arm": {"mass": 1.0, "n": 2, "v": [0, 0.5]}, "mode": "x"})
    expected = {"arm": {"mass": 2, "n": 2, "v": [1.0, 2.0]}, "mode": "x"}
    assert runtime.parameters_dict(node) == expected
    runtime.declare_defaults(node, {"gains": [1, 2.5]})  # mixed list becomes floats
    assert runtime.parameters_dict(node)["gains"] == [1.0, 2.5]
    with pytest.raises(ValueError, match="nested"):
        runtime.declare_defaults(node, {"matrix": [[1.0]]})
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_events_executor_timer_rate(ros_env):
    """spin() a 1 kHz timer until the node's done future: it really fires about 1000/s.

    Spun as a realtime node's loop is: under SCHED_FIFO where the machine permits it (the
    calling thread, so the executor's threads inherit it; put back after), else the other
    processes of a loaded machine take its turns (seen: 688/s at load 13, 876/s at load 5)."""
    context = _context(ros_env)
    node = rosgraph.Ticker(context=context)
    node.duration = 2.0
    before = (os.sched_getscheduler(0), os.sched_getparam(0))
    if rosgraph.fifo_allowed():
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    try:
        runtime.spin(node)
    finally:
        os.sched_setscheduler(0, *before)
    rate = node.count / node.elapsed
    print(f"1 kHz timer on EventsExecutor: {rate:.1f} fires/s over {node.elapsed:.2f} s")
    assert 900 < rate < 1050
    assert not context.ok()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_run_exits_cleanly_on_signal(ros_env, procs, signum):
    proc = procs.start(rosgraph.node_argv("ticker"), ros_env)
    assert proc.wait_for_output("ready"), proc.stderr()
    time.sleep(0.5)
    sent = time.monotonic()
    proc.send(signum)
    proc.popen.wait(5)
    took = time.monotonic() - sent
    assert proc.popen.returncode == 0, proc.stderr()
    assert took < 1.0
    assert "Traceback" not in proc.stderr()


def test_run_signal_while_building_exits_0(ros_env, procs):
    argv = rosgraph.node_argv("ticker", "--ros-args", "-p", "build_delay:=1.0")
    proc = procs.start(argv, ros_env)
    assert proc.wait_for_output("building"), proc.stderr()
    proc.send(signal.SIGINT)
    assert proc.popen.wait(5) == 0, proc.stderr()
    assert "Traceback" not in proc.stderr()
    assert "ready" not in proc.stdout()


def test_run_config_error_exit_2(ros_env, procs):
    bad_rate = procs.start(rosgraph.node_argv("ticker", "--ros-args", "-p", "rate:=-5.0"), ros_env)
    argv = rosgraph.node_argv("ticker", "--ros-args", "--params-file", "/nope.yaml")
    proc = procs.start(argv, ros_env)   # both at once
    assert bad_rate.popen.wait(10) == 2
    assert bad_rate.stderr().strip().splitlines()[-1] == "error: rate must be positive, got -5.0"
    assert proc.popen.wait(10) == 2
    assert "error: failed to initialize rcl: Couldn't parse params file" in proc.stderr()
    assert "Traceback" not in proc.stderr()


#: launches that run to their end unattended: started together by the first test that needs
#: them (test_probe_collects_messages, after the tests that time a signal's handling), judged
#: by their own tests while the launcher tests below run
UNATTENDED = {
    "duration": ("launch", "--duration", "2", "talker", "listener"),
    "until_exit": ("launch", "--until-exit", "brief_1", "talker", "brief", "listener"),
    "compose": ("compose", "--ros-args", "-p", "count:=20"),
}


@pytest.fixture(scope="module")
def unattended(tmp_path_factory):
    """name -> Proc of each UNATTENDED run, each in a domain of its own."""
    registry = rosgraph.Processes(tmp_path_factory.mktemp("unattended"))
    yield {name: registry.start(rosgraph.node_argv(*argv), rosgraph.make_env())
           for name, argv in UNATTENDED.items()}
    registry.stop_all()


@pytest.mark.usefixtures("unattended")   # started now, judged below
def test_probe_collects_messages(ros_env, procs, probe):
    procs.start(rosgraph.node_argv("talker"), ros_env)
    assert probe.wait_for_topic(rosgraph.TOPIC)
    msgs = probe.collect(rosgraph.JointState, rosgraph.TOPIC, 5)
    assert len(msgs) == 5
    stamps = [convert.from_joint_state(m, NAMES)[0] for m in msgs]
    assert stamps == sorted(stamps)


# ---- launcher -----------------------------------------------------------------------------

def _children(launcher_proc, n):
    """PIDs of the launcher's children, once all n report ready."""
    assert launcher_proc.wait_for_output("ready", timeout=30, count=n), launcher_proc.stderr()
    return [int(pid) for pid in re.findall(r"started \S+ \(pid (\d+)\)", launcher_proc.stderr())]


def _shm_of(pids):
    time.sleep(0.5)  # let discovery map the port files
    files = set().union(*(rosgraph.dds_shm_files(pid) for pid in pids))
    assert files, "children map no Fast DDS shared memory: nothing to check"
    return files


def _left_behind(files):
    """Files of our children still on disk that no live process uses (port files are shared
    by every participant of a domain on the machine, so another run may hold them)."""
    in_use = launcher.shm_in_use()
    return [f for f in files if Path(f).exists() and launcher.shm_base(f) not in in_use]


def test_launch_sigint_stops_all_and_cleans_shm(ros_env, procs):
    proc = procs.start(rosgraph.node_argv("launch", "talker", "listener", "talker"), ros_env)
    pids = _children(proc, 3)
    assert len(pids) == 3
    files = _shm_of(pids)
    proc.send(signal.SIGINT)
    assert proc.popen.wait(10) == 0, proc.stderr()
    assert not any(rosgraph.pid_alive(pid) for pid in pids)
    assert not _left_behind(files)
    assert "Traceback" not in proc.stdout() + proc.stderr()


def test_launch_kills_stubborn_child_and_removes_its_shm(ros_env, procs):
    argv = rosgraph.node_argv("launch", "--timeout", "1", "stubborn", "talker")
    proc = procs.start(argv, ros_env)
    pids = _children(proc, 2)
    files = _shm_of(pids)
    proc.send(signal.SIGINT)
    assert proc.popen.wait(10) == 1
    err = proc.stderr()
    assert re.search(rf"failed: stubborn_0 \(pid {pids[0]}\) killed", err)
    # before the kill, where it hung: its stack (faulthandler on SIGUSR1)
    assert f"stubborn_0 (pid {pids[0]}) still running: its threads' stacks follow" in err
    assert re.search(r'File ".*rosgraph.py", line \d+ in stubborn', err), err[-2000:]
    assert not any(rosgraph.pid_alive(pid) for pid in pids)
    assert not _left_behind(files)


def _ends_itself_after_sigint(procs, env, node, hung_in, once=None):
    """Launch test node ``node`` (after it prints ``once``, if given), SIGINT it: it must end
    itself with 0, its stack showing it in ``hung_in``, its close run, nothing killed.
    Returns (s from the SIGINT to the exit, stderr)."""
    proc = procs.start(rosgraph.node_argv("launch", node), env)
    pids = _children(proc, 1)
    if once:
        assert proc.wait_for_output(once, timeout=30), proc.stderr()
    started = time.monotonic()
    proc.send(signal.SIGINT)
    assert proc.popen.wait(15) == 0, proc.stderr()
    took = time.monotonic() - started
    err = proc.stderr()
    assert re.search(rf'File ".*rosgraph.py", line \d+ in {hung_in}', err), err[-2000:]
    assert "closed" in proc.stdout()
    assert "killed" not in err and not rosgraph.pid_alive(pids[0])
    return took, err


def test_a_node_hung_in_teardown_closes_then_ends_itself_with_its_stack(ros_env, procs):
    """rclpy or Fast DDS rarely never returns from destroying a node (one CI run: a mixer
    killed by `tlfm up`). The node's watchdog then prints where it stands and exits 0 after
    its own close ran, inside the launcher's timeout."""
    took, err = _ends_itself_after_sigint(procs, ros_env, "hangs_in_teardown", "destroy_node")
    assert "warning: shutdown did not finish in 3 s; exiting; threads:" in err
    assert 3.0 <= took < launcher.STOP_TIMEOUT_S, took


def test_a_node_stuck_in_a_callback_ends_itself_after_a_signal_with_its_stack(ros_env, procs):
    """Python runs a signal's handler in the main thread only: one stuck in a callback (or in
    rclpy's C++) never ends its spin. The signal's byte on the wakeup pipe reaches the stop
    watchdog's thread, which gives the spin SPIN_SLICE_S + SHUTDOWN_GRACE_S, then prints every
    thread's stack, closes the node (its bag) and exits 0 inside the launcher's timeout."""
    from tlfm_ros.ros import runtime

    took, err = _ends_itself_after_sigint(procs, ros_env, "stuck_in_callback", "tick",
                                          once="stuck")
    assert "warning: the spin did not end after a signal; exiting; threads:" in err, err[-2000:]
    allowance = runtime.SPIN_SLICE_S + runtime.SHUTDOWN_GRACE_S
    assert allowance <= took < launcher.STOP_TIMEOUT_S, took


def test_launch_reports_failed_child_and_stops_the_rest(ros_env, procs):
    proc = procs.start(rosgraph.node_argv("launch", "talker", "crash", "listener"), ros_env)
    pids = _children(proc, 3)
    files = _shm_of(pids)
    assert proc.popen.wait(15) == 1
    err = proc.stderr()
    assert f"unexpected: crash_1 (pid {pids[1]}) exited with code 3" in err
    assert re.search(r"failed: crash_1 \(pid \d+\) exited with code 3$", err, re.M)
    assert not any(rosgraph.pid_alive(pid) for pid in pids)
    assert not _left_behind(files)


def test_launch_duration(unattended, ros_env):
    proc = unattended["duration"]
    assert proc.popen.wait(20) == 0, proc.stderr()
    assert "duration 2.0 s reached" in proc.stderr()


def test_launch_until_exit(unattended, ros_env):
    """A child that finishes (exit 0) and is named in until_exit stops the others; rc 0."""
    proc = unattended["until_exit"]
    assert proc.popen.wait(20) == 0, proc.stderr()
    assert "brief_1 finished: stopping the others" in proc.stderr()
    pids = [int(pid) for pid in re.findall(r"\(pid (\d+)\)", proc.stderr())]
    assert len(pids) == 3 and not any(rosgraph.pid_alive(pid) for pid in pids)


def test_compose_runs_two_nodes_in_one_process(unattended, ros_env):
    proc = unattended["compose"]
    assert proc.popen.wait(20) == 0, proc.stderr()
    assert proc.stdout().count("ready") == 2
    assert "listener got 20" in proc.stdout()


def test_launch_file_builds_its_description(monkeypatch):
    """launch/tlfm.launch.py against stand-ins of the launch API (not installable here)."""

    class Call:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    def stub(name, **attrs):
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)

    stub("launch", LaunchDescription=Call)
    stub("launch.actions", DeclareLaunchArgument=Call)
    stub("launch.conditions", UnlessCondition=Call)
    stub("launch.substitutions", LaunchConfiguration=Call, PythonExpression=Call)
    stub("launch_ros")
    stub("launch_ros.actions", Node=Call, LifecycleNode=Call)
    stub("ament_index_python.packages", get_package_share_directory=lambda p: f"/share/{p}")
    launch_file = rosgraph.REPO / "launch/tlfm.launch.py"
    entities = runpy.run_path(str(launch_file))["generate_launch_description"]().args[0]
    arguments = {e.args[0]: e.kwargs for e in entities if "default_value" in e.kwargs}
    nodes = [e.kwargs for e in entities if "package" in e.kwargs]
    assert arguments["params_file"]["default_value"] == "/share/tlfm_ros/config/tlfm.yaml"
    assert arguments["mode"]["choices"] == ["lockstep", "realtime"]
    assert arguments["use_real_driver"]["default_value"] == "false"
    executables = [n["executable"] for n in nodes]
    assert executables == ["plant", "reference", "slow_controller", "fast_controller", "mixer"]
    assert set(executables) <= set(rosgraph.setup_nodes())
    assert nodes[0]["condition"].args[0].args == ("use_real_driver",)
    assert all("condition" not in n for n in nodes[1:])
    assert arguments["namespace"]["default_value"] == "tlfm"
    assert all(n["namespace"].args == ("namespace",) for n in nodes)
    # the managed nodes are LifecycleNodes, started by launch_ros or (no autostart there) by
    # their own autostart parameter
    managed = {e.kwargs["executable"]: e for e in entities
               if "package" in e.kwargs and {"autostart": True} in e.kwargs["parameters"]}
    assert sorted(managed) == ["mixer", "plant"]
