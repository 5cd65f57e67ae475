"""The player node and `tlfm play`: timing, /clock, remap, selection, and replaying a run into
the controllers (sensor replay) and into the plant (command replay), bit for bit."""
import os
import re
import signal
import sys
import time

import numpy as np
import pytest
import yaml

from tlfm_ros import bag
from tlfm_ros.core import params
from tlfm_ros.ros.playback import cdr_stamp
from tlfm_ros.offline.sim import simulate

pytestmark = pytest.mark.graph
JOINTS = ["joint_1", "joint_2"]
NS = 1_000_000_000


def player_stats(proc):
    """The player's closing line: {'error': (p50, p99, max), 'interval': (...)} in µs."""
    line = next((ln for ln in proc.stdout().splitlines() if ln.startswith("player: played")), None)
    assert line, (proc.stdout(), proc.stderr()[-2000:])
    nums = re.findall(r"p50 (\d+) p99 (\d+) max (\d+)", line)
    return line, {"error": tuple(map(int, nums[0])), "interval": tuple(map(int, nums[1]))}


def paced_line(proc):
    line = next((ln for ln in proc.stdout().splitlines() if ln.startswith("player: played")), None)
    assert line and "paced by" in line, (proc.stdout(), proc.stderr()[-2000:])
    return line


class Listener:
    """Raw subscriptions on the probe node recording (arrival perf_counter, CDR bytes), and
    for stamped types the first copy per header stamp (``first[topic][stamp]``)."""

    def __init__(self, probe, topics, qos):
        self.probe = probe
        self.got = {t: [] for t in topics}
        self.first = {t: {} for t in topics}
        self.subs = [probe.node.create_subscription(
            msg_type, topic, lambda data, t=topic: self._on(t, data), qos, raw=True)
            for topic, msg_type in topics.items()]

    def _on(self, topic, data):
        self.got[topic].append((time.perf_counter(), data))
        if topic != "/clock" and data[1] == 1 and len(data) >= 12:  # Header first, CDR LE
            self.first[topic].setdefault(cdr_stamp(data), data)

    def matched(self):
        return all(s.get_publisher_count() for s in self.subs)

    def spin_until(self, done, timeout):
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            self.probe.executor.spin_once(timeout_sec=0.05)
        return done()


def reliable(depth=2000):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def test_timing_clock_and_remap(tmp_path, ros_env, procs, probe):
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    # 1000 joint states 0.5..1.5 ms apart (about 1 s) and a 50 Hz array topic
    rng = np.random.default_rng(3)
    t_js = 5 * NS + np.cumsum(rng.integers(500_000, 1_500_000, 1000))
    t_arr = 5 * NS + np.arange(1, 50) * 20_000_000
    path = tmp_path / "small"
    with bag.BagWriter(path) as writer:
        writer.add_topic("/test/states", bag.JOINT_STATE, "reliable")
        writer.add_topic("/test/array", bag.FLOAT64_ARRAY, "best_effort")
        for k, t in enumerate(t_js):
            writer.write("/test/states", int(t), bag.joint_state(int(t), JOINTS, [k, -k]))
        for k, t in enumerate(t_arr):
            writer.write("/test/array", int(t), bag.float64_array([k]))
    from rclpy.qos import qos_profile_sensor_data
    listen = Listener(probe, {"/replay/states": JointState, "/test/states": JointState}, reliable())
    arrays = Listener(probe, {"/test/array": Float64MultiArray, "/clock": Clock},
                      qos_profile_sensor_data)
    player = procs.start([sys.executable, "-m", "tlfm_ros.cli", "play", str(path),
                          "--remap", "/test/states:=/replay/states", "--clock", "--wait"], ros_env)
    states = listen.got["/replay/states"]
    assert listen.spin_until(lambda: len(states) >= 1000 or player.popen.poll() is not None, 60)
    listen.spin_until(lambda: player.popen.poll() is not None, 10)
    assert player.popen.wait(timeout=10) == 0, player.stderr()
    line, stats = player_stats(player)

    # every message, in order, and none on the remapped-away name
    assert [data for _, data in states] == [
        bytes(bag.TYPESTORE.serialize_cdr(bag.joint_state(int(t), JOINTS, [k, -k]),
                                          bag.JOINT_STATE))
        for k, t in enumerate(t_js)]
    assert listen.got["/test/states"] == []
    assert len(arrays.got["/test/array"]) >= 45  # best effort: all, in practice
    arrival = np.array([a for a, _ in states])
    dev = np.diff(arrival) - np.diff(t_js) * 1e-9
    p99 = np.percentile(np.abs(dev), 99) * 1e3
    print(f"\nload {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs\n{line}\n"
          f"subscriber inter-arrival deviation vs bag: p50 "
          f"{np.percentile(np.abs(dev), 50) * 1e6:.0f} µs, p99 {p99 * 1e3:.0f} µs, "
          f"max {np.abs(dev).max() * 1e6:.0f} µs")
    # Timing needs a CPU when it is due: on this 2-core machine shared with other test runs a
    # busy neighbour can hold the player off for tens of ms. Hold it to "a few ms" while the
    # machine is not oversubscribed, and only to no gross error otherwise.
    loaded = os.getloadavg()[0] > (os.cpu_count() or 1)
    limit_ms = 30.0 if loaded else 3.0
    assert p99 < limit_ms, f"p99 inter-arrival deviation {p99:.2f} ms (load {os.getloadavg()})"
    assert stats["interval"][1] < limit_ms * 1e3  # the player's own schedule

    # /clock: bag time, non-decreasing, at the messages and at 100 Hz between them
    ticks = [bag.TYPESTORE.deserialize_cdr(d, bag.CLOCK_TYPE).clock for _, d in arrays.got["/clock"]]
    ns = [c.sec * NS + c.nanosec for c in ticks]
    assert ns and all(b >= a for a, b in zip(ns, ns[1:]))
    assert ns[0] >= 5 * NS and ns[-1] == max(t_js[-1], t_arr[-1])
    assert set(t_js.tolist()) & set(ns)  # message times themselves appear


def test_start_offset_topics_loop_and_qos(tmp_path, ros_env, procs, probe):
    from rclpy.qos import qos_profile_sensor_data
    from std_msgs.msg import Float64MultiArray

    path = tmp_path / "loop"
    with bag.BagWriter(path) as writer:
        writer.add_topic("/test/a", bag.FLOAT64_ARRAY, "reliable")
        writer.add_topic("/test/b", bag.FLOAT64_ARRAY, "reliable")
        for k in range(20):
            writer.write("/test/a", k * 10_000_000, bag.float64_array([k]))
            writer.write("/test/b", k * 10_000_000, bag.float64_array([-k]))
    listen = Listener(probe, {"/test/a": Float64MultiArray, "/test/b": Float64MultiArray},
                      qos_profile_sensor_data)
    player = procs.start_node("player", ros_env, "--ros-args", "-p", f"bag:={path}",
                              "-p", "start_offset:=0.1", "-p", "loop:=true",
                              "-p", "topics:=['/test/a']", "-p", "qos:=best_effort",
                              "-p", "wait_for_subscribers:=true", "-p", "rate:=2")
    got = listen.got["/test/a"]
    assert listen.spin_until(lambda: len(got) >= 25, 60), player.stderr()
    assert player.popen.poll() is None  # looping: still running
    from rclpy.qos import ReliabilityPolicy
    (info,) = probe.node.get_publishers_info_by_topic("/test/a")
    assert info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert player.stop(signal.SIGINT) == 0
    values = [bag.TYPESTORE.deserialize_cdr(d, bag.FLOAT64_ARRAY).data[0] for _, d in got]
    # best effort may drop one under load: check the shape, not every sample
    assert set(values) <= {float(k) for k in range(10, 20)}  # start_offset 0.1 s skips 0..9
    wraps = [i for i in range(1, len(values)) if values[i] < values[i - 1]]
    assert len(wraps) >= 2, values  # looped, twice at least
    assert values[:wraps[0]] == sorted(set(values[:wraps[0]]))
    assert listen.got["/test/b"] == []
    gaps = np.diff([a for a, _ in got[:10]])  # 10 ms apart in the bag, rate 2 -> 5 ms
    assert abs(np.median(gaps) - 0.005) < 0.002


def test_a_split_bag_plays_across_its_files_with_filters(tmp_path, ros_env, procs, probe):
    """A bag of several zstd files streams through every file boundary, in order; --regex
    selects and --exclude / --exclude-regex drop topics, as ros2 bag play does."""
    from std_msgs.msg import Float64MultiArray

    path = tmp_path / "split"
    names = ["/test/a", "/test/b", "/test/c", "/other/d"]
    with bag.BagWriter(path, compression="zstd", max_size_bytes=6000) as writer:
        for name in names:
            writer.add_topic(name, bag.FLOAT64_ARRAY, "reliable")
        for k in range(400):
            for i, name in enumerate(names):
                writer.write(name, NS + k * 1_000_000, bag.float64_array([k, i]))
    assert len(writer.files) >= 3
    listen = Listener(probe, {n: Float64MultiArray for n in names}, reliable())
    player = procs.start([sys.executable, "-m", "tlfm_ros.cli", "play", str(path), "--regex",
                          "/test/.*", "--exclude", "/test/b", "--rate", "4",
                          "--wait-for", "/test/a:=1", "/test/c:=1"], ros_env)
    a, c = listen.got["/test/a"], listen.got["/test/c"]
    listen.spin_until(lambda: player.popen.poll() is not None, 60)
    assert player.popen.wait(timeout=10) == 0, player.stderr()
    listen.spin_until(lambda: len(a) >= 400 and len(c) >= 400, 5)
    line, _ = player_stats(player)
    assert line.startswith("player: played 800 messages"), line

    def values(got):
        return [list(bag.TYPESTORE.deserialize_cdr(d, bag.FLOAT64_ARRAY).data) for _, d in got]
    assert values(a) == [[k, 0] for k in range(400)]   # every message, across the files
    assert values(c) == [[k, 2] for k in range(400)]
    assert listen.got["/test/b"] == [] and listen.got["/other/d"] == []

    player = procs.start_node("player", ros_env, "--ros-args", "-p", f"bag:={path}",
                              "-p", "exclude_regex:=/test/.*", "-p", "rate:=8",
                              "-p", "wait_for:=['/other/d:=1']")
    d = listen.got["/other/d"]
    listen.spin_until(lambda: player.popen.poll() is not None, 60)
    assert player.popen.wait(timeout=10) == 0, player.stderr()
    listen.spin_until(lambda: len(d) >= 400, 5)
    assert values(d) == [[k, 3] for k in range(400)] and len(a) == 400


def test_bad_bag_is_a_clear_error(tmp_path, ros_env, procs):
    # the two players run side by side (each start-up ≈ 1.5 s of CPU)
    missing = procs.start([sys.executable, "-m", "tlfm_ros.cli", "play", str(tmp_path / "none")],
                          ros_env)

    # a chunk that fails mid-way (file 1 of a split bag): played up to it, one error, exit 1
    path = tmp_path / "corrupt"
    with bag.BagWriter(path, compression="zstd", max_size_bytes=4000) as writer:
        writer.add_topic("/test/v", bag.FLOAT64_ARRAY)
        for k in range(300):
            writer.write("/test/v", NS + k * 100_000, bag.float64_array([k] * 4))
    from mcap.reader import make_reader
    with open(writer.files[1], "rb") as stream:
        (chunk,) = make_reader(stream).get_summary().chunk_indexes
    data = bytearray(writer.files[1].read_bytes())  # zero the chunk's compressed data
    end = chunk.chunk_start_offset + chunk.chunk_length
    data[chunk.chunk_start_offset + 80:end] = bytes(chunk.chunk_length - 80)
    writer.files[1].write_bytes(bytes(data))
    proc = procs.start([sys.executable, "-m", "tlfm_ros.cli", "play", str(path), "--rate", "100"],
                       ros_env)
    assert missing.popen.wait(timeout=60) == 2
    assert "no such bag" in missing.stderr() and "Traceback" not in missing.stderr()
    assert proc.popen.wait(timeout=60) == 1, proc.stderr()
    assert "cannot read" in proc.stderr() and "corrupt" in proc.stderr()
    assert "Traceback" not in proc.stderr()


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    """A 1 s run of the default config as the lockstep graph's bag (test_recorder shows a
    recorded lockstep run is byte-identical to it)."""
    p = params.load()
    cols = simulate(p, 1.0)
    d = tmp_path_factory.mktemp("run")
    (d / "params.yaml").write_text(yaml.safe_dump(p.to_ros()))
    bag.write_run_bag(cols, p, d / "run")
    with bag.open_bag(d / "run") as reader:
        by_topic = {}
        for conn, stamp, data in reader.messages():
            by_topic.setdefault(conn.topic, []).append(bytes(data))
    return d / "run", d / "params.yaml", cols, by_topic


def node_args(pfile, *extra):
    # the plant and the mixer are managed nodes: started alone, they activate themselves
    return ["--ros-args", "--params-file", str(pfile), "-p", "use_sim_time:=true",
            "-p", "autostart:=true", *extra]


def test_sensor_replay_into_the_controllers_gives_the_run_voltages(run_bag, ros_env, procs, probe):
    from sensor_msgs.msg import JointState

    path, pfile, cols, raw = run_bag
    nodes = [procs.start_node(n, ros_env, *node_args(pfile))
             for n in ("slow_controller", "fast_controller", "mixer")]
    listen = Listener(probe, {"/tlfm/motor_voltage_stamped": JointState}, reliable())
    deadline = time.monotonic() + 60
    while not listen.matched() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert listen.matched(), [n.stderr()[-1000:] for n in nodes]
    # Paced by the mixer's answers, the way the plant drives the graph: a timed replay has
    # nothing to slow it down, and on this loaded 2-core machine a starved controller
    # overflows its lockstep queues (seen with keep last 100: 15 to 500 voltages lost at
    # rate 1 and 0.5; the queues keep 1000 now, which only moves the limit). The timed
    # schedule is test_timing_clock_and_remap's subject.
    player = procs.start_node("player", ros_env, "--ros-args", "-p", f"bag:={path}",
                              "-p", "topics:=['/tlfm/joint_states', '/tlfm/sim/modal_state', "
                                    "'/tlfm/reference', '/clock']",
                              "-p", "pace_topic:=/tlfm/motor_voltage_stamped",
                              "-p", "wait_for_subscribers:=true",
                              # slow and fast controllers; the three nodes' sim-time clocks
                              "-p", "wait_for:=['/tlfm/joint_states:=2', '/clock:=3']")
    volts = listen.first["/tlfm/motor_voltage_stamped"]
    listen.spin_until(lambda: len(volts) >= 1001 or player.popen.poll() is not None, 90)
    listen.spin_until(lambda: len(volts) >= 1001, 5)
    assert player.popen.wait(timeout=30) == 0, player.stderr()
    print(f"\nsensor replay: {paced_line(player)}")
    missing = sorted(set(range(0, 1_001_000_000, 1_000_000)) - set(volts))
    assert not missing, f"{len(volts)} of 1001 voltages; missing {missing[:3]}... (ns)"
    assert [volts[k * 1_000_000] for k in range(1001)] == raw["/tlfm/motor_voltage_stamped"]
    effort = np.array([bag.TYPESTORE.deserialize_cdr(volts[k * 1_000_000], bag.JOINT_STATE).effort
                       for k in range(1001)])
    assert np.array_equal(effort[:, 0].view(np.uint64), cols["v_1"].view(np.uint64))


def test_command_replay_drives_the_plant_through_the_same_states(run_bag, ros_env, procs, probe):
    from sensor_msgs.msg import JointState

    path, pfile, cols, raw = run_bag
    plant = procs.start_node("plant", ros_env, *node_args(pfile, "-p", "duration:=1.0"))
    listen = Listener(probe, {"/tlfm/joint_states": JointState}, reliable())
    deadline = time.monotonic() + 60
    while not listen.matched() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert listen.matched(), plant.stderr()[-2000:]
    player = procs.start([sys.executable, "-m", "tlfm_ros.cli", "play", str(path),
                          "--topics", "/tlfm/motor_voltage_stamped", "--wait",
                          "--pace", "/tlfm/joint_states"], ros_env)
    states = listen.first["/tlfm/joint_states"]
    listen.spin_until(lambda: plant.popen.poll() is not None, 90)
    listen.spin_until(lambda: len(states) >= 1000 and all(
        k * 1_000_000 in states for k in range(1, 1001)), 5)
    assert plant.popen.wait(timeout=10) == 0, plant.stderr()[-2000:]
    assert player.popen.wait(timeout=30) == 0, player.stderr()
    print(f"\ncommand replay: {paced_line(player)}")
    # state 0 is published before any subscriber can be matched (and re-sent only while the
    # plant waits), so it may be missing; every state the commands produced is here
    assert set(range(1_000_000, 1_001_000_000, 1_000_000)) <= set(states)
    for k in sorted(states):
        assert states[k] == raw["/tlfm/joint_states"][k // 1_000_000], f"state at {k} ns"
