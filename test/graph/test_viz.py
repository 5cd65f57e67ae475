"""The live view, checked by an independent client: the Foxglove WebSocket protocol's reference
client (@foxglove/ws-protocol, Node.js, test/foxglove_client.mjs) against a real graph.

A lockstep run with --foxglove and --record: the channels advertised are the contract's; the
joint angles on the JSON joint-state channel are the recorded /tlfm/joint_states of the same
stamp, bit for bit; the scene's link-2 end point is ArmGeometry's tip for the recorded state of
that stamp (forward kinematics plus the tip deflection, times viz.exaggeration).
"""
import json
import os
import shutil
import socket
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tlfm_ros import contract
from tlfm_ros.core import params

pytestmark = pytest.mark.graph

REPO = Path(__file__).resolve().parents[2]
CLIENT = REPO / "test" / "foxglove_client.mjs"
NODE_MODULES = Path(sys.prefix) / "node" / "node_modules"
DURATION_S = 1.5    # simulated s of the lockstep run (≈ 6 s of wall time: ≥ 100 frames at 30 Hz)
TIMEOUT_S = 90.0    # start-up of six processes on a loaded 2-core machine included
SCENE = contract.VIZ_SCENE
EXPECTED = {contract.JOINT_STATES, contract.REFERENCE, contract.TIP_DEFLECTION,
            contract.SLOW_TORQUE, contract.FAST_TORQUE, contract.MOTOR_VOLTAGE_STAMPED,
            contract.DIAGNOSTICS, SCENE}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stamp_ns(stamp) -> int:
    """{sec, nsec} (our JSON) or {seconds, nanos} (protobuf Timestamp) -> ns."""
    if "seconds" in stamp:
        return int(stamp["seconds"]) * contract.NS_PER_S + int(stamp["nanos"])
    return int(stamp["sec"]) * contract.NS_PER_S + int(stamp["nsec"])


@pytest.fixture
def node_client():
    if shutil.which("node") is None or not (NODE_MODULES / "@foxglove" / "ws-protocol").is_dir():
        missing = f"needs node and {NODE_MODULES}/@foxglove/ws-protocol (make venv)"
        if os.environ.get("CI"):   # make venv installs it: in CI its absence is a failure
            pytest.fail(missing)
        pytest.skip(missing)
    return ["node", str(CLIENT)]


def test_foxglove_client_sees_the_graphs_state_and_the_geometrys_arm(tmp_path, ros_env, procs,
                                                                     node_client):
    from tlfm_ros import bag
    from tlfm_ros.model.geometry import ArmGeometry

    port = free_port()
    rec = tmp_path / "rec"
    env = {**ros_env, "TLFM_NODE_MODULES": str(NODE_MODULES)}
    client = procs.start([*node_client, f"ws://127.0.0.1:{port}", str(TIMEOUT_S),
                          contract.JOINT_STATES, SCENE], env)
    up = procs.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--mode", "lockstep",
                      "--duration", str(DURATION_S), "--foxglove", str(port), "--record", str(rec),
                      "--run-dir", str(tmp_path / "up")], env)
    up.popen.wait(timeout=TIMEOUT_S + 30)
    assert up.popen.returncode == 0, up.stderr()[-3000:]
    assert up.stderr().count(f"ws://127.0.0.1:{port}") == 1, "the URL, once"
    client.popen.wait(timeout=30)   # the server's close ends it
    lines = [json.loads(line) for line in client.stdout().splitlines()]
    assert any("connected" in line for line in lines), client.stdout()[-2000:] + client.stderr()
    advertised = {c["topic"]: c for line in lines for c in line.get("advertised", ())}
    assert EXPECTED <= set(advertised), sorted(advertised)
    assert advertised[SCENE]["schemaName"] == "foxglove.SceneUpdate"
    assert advertised[contract.JOINT_STATES]["encoding"] == "json"
    states = [line["message"] for line in lines if line.get("topic") == contract.JOINT_STATES]
    scenes = [line for line in lines if line.get("topic") == SCENE]
    assert len(states) >= 5 and len(scenes) >= 5, f"{len(states)} states, {len(scenes)} scenes"

    recorded = bag.read_arrays(rec, {contract.JOINT_STATES, contract.MODAL_STATE})
    js, modal = recorded[contract.JOINT_STATES], recorded[contract.MODAL_STATE]
    theta = dict(zip(js["stamp_ns"].tolist(), js["position"]))
    delta = dict(zip(modal["stamp_ns"].tolist(), modal["position"]))
    for msg in states:   # the same bits as the ROS topic at the same stamp
        assert msg["name"] == list(contract.JOINTS)
        assert msg["position"] == theta[stamp_ns(msg["stamp"])].tolist()

    p = params.load()
    geometry = ArmGeometry.from_params(p)
    exaggeration = p["viz.exaggeration"]
    checked = ghosts = 0
    for line in scenes:
        arm = next(e for e in line["message"]["entities"] if e["id"] == "arm")
        ghosts += any(e["id"] == "reference" for e in line["message"]["entities"])
        assert arm["frame_id"] == contract.VIZ_FRAME and len(arm["lines"]) == 2
        stamp = stamp_ns(arm["timestamp"])
        assert stamp == int(line["log_time_ns"])
        drawn_tip = [arm["lines"][1]["points"][-1][k] for k in "xyz"]
        expected = geometry.links(theta[stamp], delta[stamp], exaggeration)[1, -1]
        np.testing.assert_allclose(drawn_tip, expected, rtol=0, atol=1e-12)
        rigid_tip = geometry.links(theta[stamp])[1, -1]
        checked += np.linalg.norm(expected - rigid_tip) > 1e-4   # the deflection shows
    assert checked >= len(scenes) // 2, "the drawn arm is deflected, exaggerated"
    # the reference ghost from the first frame the reference preview has reached the viz node
    assert ghosts >= len(scenes) - 3, f"{ghosts} ghosts in {len(scenes)} scenes"


def test_ctrl_c_closes_the_server_and_leaves_no_process(tmp_path, ros_env, procs, node_client):
    import re
    import signal
    import time

    from rosgraph import pid_alive

    port = free_port()
    env = {**ros_env, "TLFM_NODE_MODULES": str(NODE_MODULES)}
    client = procs.start([*node_client, f"ws://127.0.0.1:{port}", str(TIMEOUT_S),
                          contract.JOINT_STATES], env)
    up = procs.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--mode", "realtime",
                      "--foxglove", str(port), "--run-dir", str(tmp_path / "up")], env)
    assert client.wait_for_output(contract.JOINT_STATES, timeout=TIMEOUT_S, count=3), \
        up.stderr()[-3000:]
    up.send(signal.SIGINT)
    up.popen.wait(timeout=30)
    assert up.popen.returncode == 0, up.stderr()[-3000:]
    client.popen.wait(timeout=10)   # the server closed the connection
    assert json.loads(client.stdout().splitlines()[-1]).get("done"), client.stdout()[-500:]
    children = [int(pid) for pid in re.findall(r"started \w+ \(pid (\d+)\)", up.stderr())]
    assert len(children) == len(contract.LOOP_NODES) + 1
    deadline = time.monotonic() + 5
    while any(pid_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in children if pid_alive(pid)]
    with socket.socket() as s:   # the port is free again
        s.bind(("127.0.0.1", port))


def test_the_viz_node_is_never_composed_into_the_loops_process(tmp_path, ros_env):
    import subprocess

    r = subprocess.run([sys.executable, "-m", "tlfm_ros.cli", "up", "--mode", "lockstep",
                        "--duration", "1", "--compose", "--viz", "--run-dir", str(tmp_path)],
                       env=ros_env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "not with --compose" in r.stderr
    assert "[launch] started" not in r.stderr


def test_bad_samples_are_rejected_with_a_log_line_and_good_ones_drawn(ros_env, procs, probe):
    """A Foxglove port already taken: an error line, markers only. NaN joint angles and a modal
    state of the wrong size: logged, not drawn, the node stays up; then good samples give
    markers on /tlfm/viz/arm (what RViz reads). The samples come on the full-rate topics, as
    from a driver without display-rate copies: the node finds that and reads those."""
    import time

    from rclpy.task import Future
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from tlfm_ros.ros import convert

    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]
    viz = procs.start_node("viz", ros_env, "--ros-args", "--params-file",
                           str(REPO / "config" / "tlfm.yaml"), "-p", f"viz.foxglove_port:={port}")
    assert probe.wait_for_node("viz", timeout=60, topic_prefix="/tlfm/"), viz.stderr()
    said = f"foxglove server not started on 127.0.0.1:{port}"
    deadline = time.monotonic() + 10
    while said not in viz.stderr() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert said in viz.stderr(), viz.stderr()
    taken.close()
    states = probe.node.create_publisher(JointState, contract.JOINT_STATES, 10)
    modal = probe.node.create_publisher(JointState, contract.MODAL_STATE, 10)
    names = contract.mode_names(params.load()["arm.n_modes"])

    def send(k, theta, delta):
        states.publish(convert.joint_state_msg(k * 1_000_000, contract.JOINTS, theta))
        modal.publish(convert.joint_state_msg(k * 1_000_000, names[:len(delta)], delta))

    k = 0
    bad = {contract.JOINT_STATES: ([float("nan"), 0.0], [0.0] * len(names)),
           contract.MODAL_STATE: ([0.1, 0.2], [0.0])}   # one modal coordinate: wrong names
    for topic, (theta, delta) in bad.items():   # a rejection is said at most once a second
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and f"rejected message on {topic}" not in viz.stderr():
            k += 1
            send(k, theta, delta)
            probe.spin_until(Future(), 0.05)   # spin the probe 50 ms
        assert f"rejected message on {topic}" in viz.stderr(), viz.stderr()[-2000:]
    assert viz.popen.poll() is None, viz.stderr()[-2000:]
    got = []
    sub = probe.node.create_subscription(MarkerArray, contract.VIZ_ARM, got.append, 10)
    deadline = time.monotonic() + 20
    while not got and time.monotonic() < deadline:
        k += 1
        send(k, [0.1, 0.2], [1e-3] * len(names))
        probe.spin_until(Future(), 0.05)
    probe.node.destroy_subscription(sub)
    assert got, viz.stderr()[-2000:]
    arm = {(m.ns, m.id) for m in got[-1].markers}
    assert {("arm", 0), ("arm", 1), ("arm", 2)} <= arm


@pytest.mark.realtime   # display copies counted over 2 s of wall time
def test_the_plant_repeats_every_nth_state_for_viewers(tmp_path, ros_env, procs, probe):
    """contract.DISPLAY: the plant's display-rate copies are its states of the same stamps, one
    in loop.rate / viz.display_rate, so the viz node never reads the loop's 1 kHz topics."""
    import time

    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    from tlfm_ros.ros import convert

    p = params.load(loop__mode="realtime", viz__display_rate=50.0)
    pfile = tmp_path / "p.yaml"
    pfile.write_text(yaml.safe_dump(p.to_ros()))
    plant = procs.start_node("plant", ros_env, "--ros-args", "--params-file", str(pfile),
                             "-p", "autostart:=true")
    best = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
    got = {t: [] for t in (contract.JOINT_STATES, *contract.DISPLAY.values())}
    for topic, msgs in got.items():
        probe.node.create_subscription(JointState, topic, msgs.append, best)
    deadline = time.monotonic() + 60
    while len(got[contract.DISPLAY[contract.JOINT_STATES]]) < 20:
        assert time.monotonic() < deadline and plant.popen.poll() is None, plant.stderr()[-2000:]
        probe.spin_until(Future(), 0.1)
    for topic, msgs in got.items():
        msgs.clear()
    probe.spin_until(Future(), 2.0)
    full = {convert.stamp_ns(m.header.stamp): m for m in got[contract.JOINT_STATES]}
    shown = got[contract.DISPLAY[contract.JOINT_STATES]]
    stamps = np.array([convert.stamp_ns(m.header.stamp) for m in shown])
    every = round(p["loop.rate"] / p["viz.display_rate"])
    period = np.median(np.diff(stamps)) / contract.NS_PER_S
    print(f"\ndisplay copies: {len(shown)} in 2 s (every {every}th state; median spacing "
          f"{period * 1e3:.1f} ms), {len(full)} full-rate states received")
    assert abs(period - every * p.dt) < 0.2 * every * p.dt
    assert 0.5 * 2.0 * p["viz.display_rate"] < len(shown) < 1.5 * 2.0 * p["viz.display_rate"]
    common = [m for m in shown if convert.stamp_ns(m.header.stamp) in full]
    assert len(common) > 0.5 * len(shown)
    for m in common:   # the very state the loop got
        assert list(m.position) == list(full[convert.stamp_ns(m.header.stamp)].position)
    for topic in (contract.DISPLAY[contract.TIP_DEFLECTION], contract.DISPLAY[contract.MODAL_STATE]):
        assert 0.5 * len(shown) < len(got[topic]) < 1.5 * len(shown), topic
