"""Parameters tell the truth: what `ros2 param set` / `describe` do, as SetParameters and
DescribeParameters calls from another node to a running slow controller.

A gain is changed live (the next torque is the new law's, to the bit); an invalid value is
refused with the reason the validator gives; a parameter the node cannot apply while
running is read-only, and says so; descriptors carry the description (with its unit) and the
allowed range from the one schema.
"""
import time

import numpy as np
import pytest
import yaml

import rosgraph

convert = pytest.importorskip("tlfm_ros.ros.convert")
from rcl_interfaces.srv import DescribeParameters, SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from tlfm_ros import contract as c  # noqa: E402
from tlfm_ros.core import params  # noqa: E402
from tlfm_ros.control import Controller  # noqa: E402
from tlfm_ros.control.controllers import law_input  # noqa: E402
from tlfm_ros.ros import qos  # noqa: E402

pytestmark = pytest.mark.graph
P = params.load(loop__mode="realtime")
NODE = f"{c.NS}/slow_controller"
STATE = ([0.09, 0.13], [0.0, 0.01])
REF = ([0.1, 0.12], [0.05, -0.02], [0.3, 0.1])


def call(probe, client, request):
    assert client.wait_for_service(timeout_sec=60)
    future = client.call_async(request)
    assert probe.spin_until(future, 10)
    return future.result()


def set_one(probe, client, name, value):
    """SetParameters with one parameter: (successful, reason)."""
    result = call(probe, client, SetParameters.Request(
        parameters=[Parameter(name, value=value).to_parameter_msg()])).results[0]
    return result.successful, result.reason


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    """Both tests' nodes, started together so that their start-ups overlap, each test's in a
    domain of its own (the probe's joint states must reach the slow controller alone):
    {"gains": (env, slow controller), "limits": (env, plant, reference)}."""
    tmp = tmp_path_factory.mktemp("live")
    gains_env, limits_env = (rosgraph.make_env(d) for d in rosgraph.fresh_domains(2))
    rt, rig = tmp / "rt.yaml", tmp / "rig_rt.yaml"
    rt.write_text(yaml.safe_dump(P.to_ros()))
    rig.write_text(yaml.safe_dump(params.load("rig", loop__mode="realtime").to_ros()))
    procs = rosgraph.Processes(tmp)
    try:
        yield {"gains": (gains_env, procs.start_node("slow_controller", gains_env, "--ros-args",
                                                     "--params-file", str(rt))),
               "limits": (limits_env,
                          procs.start_node("plant", limits_env, "--ros-args", "--params-file",
                                           str(rig), "-p", "autostart:=true"),
                          procs.start_node("reference", limits_env, "--ros-args",
                                           "--params-file", str(rig)))}
    finally:
        procs.stop_all()


def test_gains_change_live_and_bad_values_are_refused_with_the_reason(nodes):
    env, proc = nodes["gains"]
    with rosgraph.Probe(env) as probe:
        gains_change_live(probe, proc)


def gains_change_live(probe, proc):
    node = probe.node
    torques = []
    node.create_subscription(JointState, c.SLOW_TORQUE, torques.append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    pub_state = node.create_publisher(JointState, c.JOINT_STATES, 10)
    pub_ref = node.create_publisher(JointTrajectory, c.REFERENCE,
                                    qos.topic_qos(c.REFERENCE, "realtime"))
    setter = node.create_client(SetParameters, f"{NODE}/set_parameters")
    describer = node.create_client(DescribeParameters, f"{NODE}/describe_parameters")

    def torque():
        """The controller's answer to one state (with the reference point held)."""
        torques.clear()
        now = node.get_clock().now().nanoseconds
        pub_ref.publish(convert.trajectory_msg(now, c.JOINTS, c.period_ns(P.dt), [REF[0]],
                                               [REF[1]], [REF[2]]))
        probe.spin_until(Future(), 0.05)
        pub_state.publish(convert.joint_state_msg(now, c.JOINTS, *STATE))
        deadline = time.monotonic() + 10
        while not torques:
            assert time.monotonic() < deadline and proc.popen.poll() is None, proc.stderr()[-2000:]
            probe.spin_until(Future(), 0.02)
        return list(torques[-1].effort)

    def law(p):
        theta, theta_dot = map(np.array, STATE)
        return Controller(p).slow(law_input(0.0, p.dt, theta, theta_dot,
                                            tuple(map(np.array, REF)))).tolist()

    deadline = time.monotonic() + 60
    while not (pub_state.get_subscription_count() and pub_ref.get_subscription_count()):
        assert time.monotonic() < deadline and proc.popen.poll() is None, proc.stderr()[-2000:]
        probe.spin_until(Future(), 0.1)
    probe.spin_until(Future(), 0.3)
    assert torque() == law(P)

    ok, reason = set_one(probe, setter, "controller.slow.a1", [5.0, 2.0])
    assert ok, reason
    assert torque() == law(P.replace(controller__slow__a1=[5.0, 2.0]))     # live, to the bit

    ok, reason = set_one(probe, setter, "controller.slow.a2", [-1.0, 9.0])
    print(f"\ncontroller.slow.a2 := [-1, 9] refused: {reason!r}")
    assert not ok and "controller.slow.a2[0]" in reason and "outside the allowed range" in reason
    ok, reason = set_one(probe, setter, "controller.slow.a2", "fast")
    assert not ok and "controller.slow.a2" in reason and "expected a list of 2 numbers" in reason
    assert torque() == law(P.replace(controller__slow__a1=[5.0, 2.0])), "a refused value is not used"

    ok, reason = set_one(probe, setter, "arm.link_1.mass", 0.2)
    print(f"arm.link_1.mass := 0.2 refused: {reason!r}")
    assert not ok and "read-only" in reason

    names = ["controller.slow.a1", "arm.link_1.mass", "loop.rate", "joints", "rt_priority"]
    described = call(probe, describer, DescribeParameters.Request(names=names)).descriptors
    d = dict(zip(names, described))
    for name, desc in d.items():
        print(f"  {name}: {desc.description!r}; {desc.additional_constraints!r}; "
              f"read_only={desc.read_only}; range {list(desc.floating_point_range)}")
        assert desc.description, name
    assert not d["controller.slow.a1"].read_only and "1/s" in d["controller.slow.a1"].description
    assert d["arm.link_1.mass"].read_only and d["loop.rate"].read_only and d["joints"].read_only
    assert "kg" in d["arm.link_1.mass"].description
    rate = d["loop.rate"].floating_point_range[0]
    assert (rate.from_value, rate.to_value) == (1.0, 100000.0)
    assert d["rt_priority"].read_only and "SCHED_FIFO" in d["rt_priority"].description
    assert "Traceback" not in proc.stderr()


def test_safety_limits_and_the_reference_change_live(nodes):
    """The plant's watchdog takes a new joint limit at once (the arm at its initial 0.1 rad
    is then beyond 0.05 rad: tripped, ERROR); the reference plays a new offset from the window
    in play on (rig profile, realtime)."""
    env, plant, reference = nodes["limits"]
    with rosgraph.Probe(env) as probe:
        limits_change_live(probe, plant, reference)


def limits_change_live(probe, plant, reference):
    from diagnostic_msgs.msg import DiagnosticArray

    node = probe.node
    previews, statuses = [], []
    node.create_subscription(JointTrajectory, c.REFERENCE, previews.append,
                             qos.topic_qos(c.REFERENCE, "realtime", "subscriber"))
    node.create_subscription(DiagnosticArray, c.DIAGNOSTICS,
                             lambda m: statuses.extend(s for s in m.status
                                                       if s.name == "plant: watchdog"), 100)
    plant_set = node.create_client(SetParameters, f"{c.NS}/plant/set_parameters")
    ref_set = node.create_client(SetParameters, f"{c.NS}/reference/set_parameters")
    deadline = time.monotonic() + 60
    while not (previews and statuses):
        assert time.monotonic() < deadline, (plant.stderr()[-2000:], reference.stderr()[-2000:])
        probe.spin_until(Future(), 0.1)
    assert statuses[-1].message == "armed"

    ok, reason = set_one(probe, plant_set, "safety.joint_limit", [0.0, 1.0])
    assert not ok and "safety.joint_limit[0]" in reason, reason
    assert set_one(probe, plant_set, "safety.joint_limit", [0.05, 1.6])[0]
    deadline = time.monotonic() + 10
    while "tripped" not in statuses[-1].message:
        assert time.monotonic() < deadline, [s.message for s in statuses[-3:]]
        probe.spin_until(Future(), 0.1)
    level = statuses[-1].level[0] if isinstance(statuses[-1].level, bytes) else statuses[-1].level
    print(f"\nsafety.joint_limit := [0.05, 1.6] live: {statuses[-1].message!r} (level {level})")
    assert level == 2 and "joint 1 at 0.100 rad beyond ±0.050 rad" in statuses[-1].message
    assert "watchdog tripped" in plant.stderr()

    def offset_of(msg):
        start = convert.stamp_ns(msg.header.stamp)
        return start, np.array(msg.points[0].positions)

    assert set_one(probe, ref_set, "reference.offset", [0.2, -0.1])[0]
    probe.spin_until(Future(), 1.0)
    # the window in play (and the next) published again from the new trajectory: the same
    # steps, moved by the offset (the first copy of a start is the old one, the last the new)
    versions = {}
    for m in previews:
        start, first = offset_of(m)
        versions.setdefault(start, []).append(first)
    again = {start: v for start, v in versions.items() if len(v) > 1}
    assert again, "the window in play was published again"
    for start, (old, *_, new) in again.items():
        np.testing.assert_allclose(new - old, [0.2, -0.1], atol=1e-12)
    ok, reason = set_one(probe, ref_set, "reference.preset", "spiral")
    assert not ok and "reference.preset" in reason and "not one of" in reason
    for proc in (plant, reference):
        assert "Traceback" not in proc.stderr(), proc.stderr()[-2000:]
