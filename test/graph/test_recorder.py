"""The recorder node and `tlfm record` on a live graph: the lockstep graph recorded equals the
offline run bit for bit; a recorder stopped by SIGTERM mid-run leaves a complete bag; QoS."""
import json
import re
import signal
import sys
import time

import numpy as np
import pytest
import yaml
from rosbags.interfaces import QosReliability
from rosbags.rosbag2 import Reader

import rosgraph

from tlfm_ros import bag
from tlfm_ros.core import params
from tlfm_ros.contract import RUN_TOPICS
from tlfm_ros.core.timeseries import read_bag
from tlfm_ros.offline.sim import simulate

pytestmark = pytest.mark.graph
DURATION = 1.0
STEPS = 1001
JOINTS = ["joint_1", "joint_2"]
GRAPH = ("reference", "slow_controller", "fast_controller", "mixer")
PLANT_TOPICS = ("/clock", "/tlfm/joint_states", "/tlfm/tip_deflection", "/tlfm/sim/modal_state")
STAMPED = ("/clock", "/tlfm/joint_states", "/tlfm/tip_deflection", "/tlfm/sim/modal_state",
           "/tlfm/reference", "/tlfm/slow_torque", "/tlfm/fast_torque",
           "/tlfm/motor_voltage_stamped")


def params_file(tmp_path, p):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(p.to_ros()))
    return path


def node_args(pfile, *extra):
    # the plant and the mixer are managed nodes: started alone, they activate themselves
    return ["--ros-args", "--params-file", str(pfile), "-p", "use_sim_time:=true",
            "-p", "autostart:=true", *extra]


def summary(proc):
    """The recorder's closing stdout line as (text, {topic: [received, written]})."""
    lines = [ln for ln in proc.stdout().splitlines() if ln.startswith("recorder: closed")]
    assert lines, f"no closing line; stdout {proc.stdout()!r} stderr {proc.stderr()[-2000:]!r}"
    return lines[-1], json.loads(lines[-1].split("; per topic ", 1)[1])


def wait_graph(probe, want, timeout=60.0):
    """Wait until the probe sees at least the given (kind, topic) -> endpoint counts."""
    node = probe.node
    look = {"pub": node.get_publishers_info_by_topic, "sub": node.get_subscriptions_info_by_topic}
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        have = {key: len(look[key[0]](key[1])) for key in want}
        if all(have[key] >= n for key, n in want.items()):
            return
        time.sleep(0.05)
    raise AssertionError(f"graph not ready: have {have}, want {want}")


def raw_by_topic(path):
    out = {}
    with Reader(path) as reader:
        for conn, stamp, data in reader.messages():
            out.setdefault(conn.topic, []).append((stamp, bytes(data)))
    return out


def bits(a):
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def test_lockstep_recording_equals_offline_and_sigterm_keeps_the_bag(tmp_path, ros_env, procs,
                                                                     probe):
    from rosgraph_msgs.msg import Clock
    from rclpy.qos import qos_profile_sensor_data

    p = params.load()
    pfile = params_file(tmp_path, p)
    full, cut = tmp_path / "full", tmp_path / "cut"
    nodes = [procs.start_node(n, ros_env, *node_args(pfile)) for n in GRAPH]
    rec = procs.start_node("recorder", ros_env, *node_args(pfile, "-p", f"out:={full}"))
    rec_cut = procs.start_node("recorder", ros_env, *node_args(
        pfile, "-p", f"out:={cut}", "-r", "__node:=recorder_cut"))
    for r in (rec, rec_cut):
        assert r.wait_for_output("recorder: recording", timeout=60), r.stderr()
    # every node built (publishers exist) and subscribed
    wait_graph(probe, {("pub", "/tlfm/reference"): 1, ("pub", "/tlfm/slow_torque"): 1,
                       ("pub", "/tlfm/fast_torque"): 1, ("pub", "/tlfm/motor_voltage_stamped"): 1,
                       ("sub", "/tlfm/joint_states"): 4, ("sub", "/tlfm/motor_voltage"): 2,
                       ("sub", "/tlfm/slow_torque"): 3, ("sub", "/tlfm/fast_torque"): 3})
    # Hold the loop at step 0 until the recorders are matched with the plant: the plant
    # publishes step 0 as soon as its publishers exist (re-sending it every second until
    # command 0 comes), so a recorder matched a moment later than the controllers would
    # miss the first steps. With the mixer stopped no command 0 can come.
    def wait_matched(topics):
        for r in (rec, rec_cut):
            for topic in topics:
                assert r.wait_for_output(f"recorder: matched {topic} ", timeout=60), \
                    (topic, r.stdout())

    wait_matched(t for t in RUN_TOPICS if t not in PLANT_TOPICS)
    mixer = nodes[GRAPH.index("mixer")]
    mixer.send(signal.SIGSTOP)
    t_start = time.monotonic()
    # as `tlfm up --record` starts it: step 0 waits for a recorder's subscriptions and its
    # ready signal (the controllers have the latched reference at once, so step 0 may
    # complete before any re-send that a late recorder could still catch)
    plant = procs.start_node("plant", ros_env, *node_args(pfile, "-p", f"duration:={DURATION}",
                                                          "-p", "wait_for:=recorder"))
    wait_matched(PLANT_TOPICS)
    mixer.send(signal.SIGCONT)

    # SIGTERM one recorder mid-run: once the probe has seen 300 ticks
    ticks = probe.collect(Clock, "/clock", 300, timeout=60, qos=qos_profile_sensor_data)
    assert len(ticks) == 300, plant.stderr()[-2000:]
    assert rec_cut.stop(signal.SIGTERM, timeout=10) == 0
    plant.popen.wait(timeout=90)
    wall = time.monotonic() - t_start
    assert plant.popen.returncode == 0, plant.stderr()[-3000:]
    time.sleep(0.3)  # the last voltage reaches the recorder as it reached the plant
    for proc, code in zip([*nodes, rec], rosgraph.stop_together([*nodes, rec])):
        assert code == 0, proc.stderr()[-2000:]
    found = re.findall(r"resends=(\d+)", plant.stderr())
    resends = int(found[-1]) if found else 0
    print(f"\nlockstep run of {DURATION} s: {wall:.1f} s wall from plant start to exit, "
          f"plant re-sent step 0 {resends} times")

    # counts at close: nothing lost between callback and bag, and what the bag holds
    line, counts = summary(rec)
    print(line.split("; per topic")[0])
    assert all(rx == w for rx, w in counts.values()), line
    with Reader(full) as reader:
        held = {c.topic: c.msgcount for c in reader.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert {t: n for t, n in held.items() if n} == {t: w for t, (_, w) in counts.items() if w}
    assert all(q[0].reliability == QosReliability.RELIABLE for t, q in qos.items()
               if t in STAMPED)  # the plant's and controllers' lockstep profile, as offered

    # exactly one message per step; the only extras are the plant's start-up re-sends of
    # step 0 and the nodes' answers to them (ReplyCache repeats once per input stream that
    # repeats, so one re-send can bring several copies downstream): byte-identical copies,
    # and the recorder rightly keeps what was on the wire
    recorded = raw_by_topic(full)
    steps = {t: collapse_leading_repeats(m) for t, m in recorded.items() if t in RUN_TOPICS}
    extra = {t: len(recorded[t]) - len(m) for t, m in steps.items()}
    print(f"start-up copies of step 0 per topic: {extra}")
    assert len(steps["/tlfm/joint_states"]) == STEPS
    assert len(recorded["/tlfm/joint_states"]) == STEPS + extra["/tlfm/joint_states"]
    assert resends or not any(extra.values())
    deduped = tmp_path / "deduped"
    with bag.BagWriter(deduped) as writer:
        for topic, msgs in steps.items():
            writer.add_topic(topic, RUN_TOPICS[topic], "reliable")
            for stamp, data in msgs:
                writer.write_raw(topic, stamp, data)
    arrays = bag.read_arrays(deduped)
    # the reference comes as previews, one window ahead: its points reach past the last step
    windows = (STEPS - 1) // p["loop.reference_preview"] + 2
    for topic in STAMPED:
        points = windows * p["loop.reference_preview"] if topic == "/tlfm/reference" else STEPS
        assert arrays[topic]["stamp_ns"].tolist() == [k * 1_000_000 for k in range(points)], topic
    assert len(arrays["/tlfm/motor_voltage"]["log_ns"]) == STEPS
    js = arrays["/tlfm/joint_states"]  # bag time is sim time at receipt: not before the stamp
    assert np.all(js["log_ns"] >= js["stamp_ns"]) and js["log_ns"][-1] <= 1_002_000_000

    # lockstep reproduces offline: columns bit for bit, and every message byte for byte.
    # Against the Python loop, the one the graph mirrors node by node: the compiled loop
    # (simulate's default for this profile) computes the tip readings with its own dot
    # product and differs there in the last bit (test_loop_compiled.OUTPUT_DOTS)
    cols = simulate(p, DURATION, compiled=False)
    back = read_bag(deduped)
    assert not p["sensors.encoder.enabled"]  # the default profile: sensed = true values
    for name in ("theta_1", "theta_2", "theta_dot_1", "theta_dot_2", "v_1", "v_2"):
        assert np.array_equal(bits(back[name]), bits(cols[name])), name
    for name in set(back) & set(cols) - {"t"}:
        assert np.array_equal(bits(back[name]), bits(cols[name])), name
    as_recorded = read_bag(full)  # re-sent stamps count once, voltage by stamp
    assert set(as_recorded) == set(back)
    for name in set(back) - {"t"}:
        assert np.array_equal(bits(as_recorded[name]), bits(back[name])), name
    bag.write_run_bag(cols, p, tmp_path / "offline")
    offline = raw_by_topic(tmp_path / "offline")
    # the offered QoS of both sides agree where discovery reports it (DDS discovery carries
    # no history or depth: a recorded profile has history UNKNOWN, depth 0)
    with Reader(tmp_path / "offline") as reader:
        offline_qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    for topic in RUN_TOPICS:
        (want,), got = offline_qos[topic], qos[topic][0]
        assert (got.reliability, got.durability) == (want.reliability, want.durability), topic
    for topic in RUN_TOPICS:
        got = [data for _, data in steps[topic]]
        want = [data for _, data in offline[topic]]
        first = next((k for k, (a, b) in enumerate(zip(got, want)) if a != b), None)
        assert first is None and len(got) == len(want), \
            f"{topic}: first difference at message {first} of {len(got)}/{len(want)}"

    # the SIGTERMed recorder: a closed bag holding a prefix of the run, nothing missing
    line, counts = summary(rec_cut)
    assert all(rx == w for rx, w in counts.values()), line
    assert (cut / "metadata.yaml").is_file()
    part = raw_by_topic(cut)
    for topic, msgs in part.items():
        assert len(msgs) == counts[topic][1], topic
    part = {t: collapse_leading_repeats(m) for t, m in part.items() if t in RUN_TOPICS}
    n_cut = len(part["/tlfm/joint_states"])
    print(f"SIGTERM after {n_cut} of {STEPS} steps: {line.split('; per topic')[0]}")
    assert 100 <= n_cut < STEPS
    for topic, msgs in part.items():  # the same messages as the full recording, in order
        assert [d for _, d in msgs] == [d for _, d in steps[topic][:len(msgs)]], topic
    for topic in ("/tlfm/motor_voltage_stamped", "/clock"):
        assert abs(len(part[topic]) - n_cut) <= 2, topic  # in flight at the signal
    # the previews: windows 0 and 1 at step 0, then one per window, one ahead
    windows = (n_cut - 1) // p["loop.reference_preview"] + 2
    assert abs(len(part["/tlfm/reference"]) - windows) <= 1


def collapse_leading_repeats(msgs):
    """Drop copies of a topic's first message that come before its second distinct one."""
    k = 1
    while k < len(msgs) and msgs[k][1] == msgs[0][1]:
        k += 1
    return msgs[:1] + msgs[k:]


@pytest.fixture(scope="module")
def two_recorders(tmp_path_factory):
    """Two `tlfm record` processes started side by side in one domain, on topics of their own:
    {"qos": (process, bag), "split": (process, bag)}, and a probe in their domain."""
    tmp = tmp_path_factory.mktemp("record")
    env = rosgraph.make_env()
    procs = rosgraph.Processes(tmp)
    try:
        recs = {
            "qos": (procs.start([sys.executable, "-m", "tlfm_ros.cli", "record", "--out",
                                 str(tmp / "qos"), "--topics", "/tlfm/joint_states", "--regex",
                                 "/qos_test/.*", "--storage", "sqlite3", "--version", "8"], env),
                    tmp / "qos"),
            "split": (procs.start([sys.executable, "-m", "tlfm_ros.cli", "record", "--out",
                                   str(tmp / "split"), "--topics", "/split_test/v", "--max-size",
                                   "3000", "--compression", "zstd"], env),
                      tmp / "split"),
        }
        with rosgraph.Probe(env) as probe:
            yield recs, probe
    finally:
        procs.stop_all()


def test_tlfm_record_adapts_qos_and_stores_the_offered_profile(two_recorders):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from tlfm_ros.ros import convert

    recs, probe = two_recorders
    rec, out = recs["qos"]
    assert rec.wait_for_output("recorder: recording 1 topics", timeout=60), rec.stderr()
    node = probe.node
    be = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {  # a reliable recorder would never match the two best-effort publishers
        "/tlfm/joint_states": node.create_publisher(JointState, "/tlfm/joint_states", be),
        "/qos_test/best_effort": node.create_publisher(Float64MultiArray, "/qos_test/best_effort",
                                                       be),
        "/qos_test/reliable": node.create_publisher(Float64MultiArray, "/qos_test/reliable", rel),
    }

    def recorder_sub(topic):
        return [s.qos_profile.reliability for s in node.get_subscriptions_info_by_topic(topic)]

    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (
            all(p.get_subscription_count() for p in pubs.values())
            and recorder_sub("/tlfm/joint_states") == [ReliabilityPolicy.BEST_EFFORT]):
        time.sleep(0.05)
    # subscribed reliable at start (a contract topic), re-subscribed best effort on discovery
    assert recorder_sub("/tlfm/joint_states") == [ReliabilityPolicy.BEST_EFFORT]
    assert recorder_sub("/qos_test/best_effort") == [ReliabilityPolicy.BEST_EFFORT]
    assert recorder_sub("/qos_test/reliable") == [ReliabilityPolicy.RELIABLE]
    time.sleep(0.3)
    for k in range(50):
        pubs["/tlfm/joint_states"].publish(convert.joint_state_msg(k, JOINTS, [k, 0]))
        pubs["/qos_test/best_effort"].publish(convert.float64_array_msg([k]))
        pubs["/qos_test/reliable"].publish(convert.float64_array_msg([-k]))
        time.sleep(0.005)
    time.sleep(0.5)
    assert rec.stop(signal.SIGINT) == 0, rec.stderr()
    line, counts = summary(rec)
    assert counts == {t: [50, 50] for t in pubs}, line
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (info["version"], info["storage_identifier"]) == (8, "sqlite3")
    with Reader(out) as reader:
        offered = {c.topic: c.ext.offered_qos_profiles[0].reliability for c in reader.connections}
    assert offered == {"/tlfm/joint_states": QosReliability.BEST_EFFORT,
                       "/qos_test/best_effort": QosReliability.BEST_EFFORT,
                       "/qos_test/reliable": QosReliability.RELIABLE}
    data = bag.read_arrays(out)
    assert data["/qos_test/reliable"]["data"][:, 0].tolist() == [-k for k in range(50)]


def test_recorder_stops_after_and_refuses_bad_parameters(tmp_path, ros_env, procs):
    existing = tmp_path / "taken"
    existing.mkdir()
    # the four recorders run side by side (each start-up ≈ 1.5 s of CPU)
    quiet = procs.start([sys.executable, "-m", "tlfm_ros.cli", "record", "--out",
                         str(tmp_path / "quiet"), "--regex", "/nothing/here", "--duration", "0.5"],
                        ros_env)
    refused = [(procs.start_node("recorder", ros_env, "--ros-args", *args), message)
               for args, message in ((["-p", f"out:={existing}"], "exists already"),
                                     (["-p", "out:=''"], "'out'"),
                                     (["-p", f"out:={tmp_path / 'x'}", "-p", "regex:='('"],
                                      "bad regex"))]
    assert quiet.popen.wait(timeout=60) == 0, quiet.stderr()
    assert summary(quiet)[1] == {}
    assert (tmp_path / "quiet" / "metadata.yaml").is_file()
    for proc, message in refused:
        assert proc.popen.wait(timeout=60) == 2
        assert message in proc.stderr(), proc.stderr()


def test_tlfm_record_splits_into_zstd_files_of_one_bag(two_recorders):
    from mcap.reader import make_reader
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from tlfm_ros.ros import convert

    recs, probe = two_recorders
    rec, out = recs["split"]
    # a type the contract does not know: subscribed once the graph shows a publisher
    pub = probe.node.create_publisher(Float64MultiArray, "/split_test/v",
                                      QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    assert rec.wait_for_output("recorder: matched /split_test/v", timeout=30), rec.stderr()
    for k in range(200):
        pub.publish(convert.float64_array_msg([k] * 8))
        time.sleep(0.002)
    time.sleep(0.5)
    assert rec.stop(signal.SIGINT) == 0, rec.stderr()
    assert summary(rec)[1] == {"/split_test/v": [200, 200]}
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    files = info["relative_file_paths"]
    assert len(files) >= 3 and files == [f"split_{i}.mcap" for i in range(len(files))]
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"] == 200
    for name in files:
        with open(out / name, "rb") as stream:
            assert {c.compression for c in make_reader(stream).get_summary().chunk_indexes} == \
                {"zstd"}
    data = bag.read_arrays(out)
    assert data["/split_test/v"]["data"][:, 0].tolist() == list(range(200))
