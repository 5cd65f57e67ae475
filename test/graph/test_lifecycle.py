"""The plant and the mixer are managed nodes, driven from another process through their
lifecycle services (lifecycle_msgs ChangeState / GetState), as a lifecycle manager drives them.

The plant (realtime): unconfigured publishes nothing; configure starts publishing the arm's
state at 0 V; activate applies the commands; deactivate gives 0 V from the next period on
(state still published); cleanup stops publishing; shutdown ends the process. The mixer:
commands only while active, and sends 0 V the moment it is deactivated, which the plant
applies from its next period. Ideal sensors (paper profile), so a state's effort tells the
voltage applied over its period exactly.
"""
import time

import numpy as np
import pytest
import yaml

convert = pytest.importorskip("tlfm_ros.ros.convert")
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from tlfm_ros import contract as c  # noqa: E402
from tlfm_ros.core import params  # noqa: E402
from tlfm_ros.model.motor import Motor  # noqa: E402
from tlfm_ros.ros.lifecycle_client import LifecycleClient  # noqa: E402

pytestmark = pytest.mark.graph
# a long command timeout: a hiccup of the probe's feed on this loaded machine must not zero
# the voltage, so that the zeros seen come from the transitions alone
P = params.load(loop__mode="realtime", loop__command_timeout=1.0)
PERIOD = P.dt
MOTOR = Motor.from_params(P)
BEST_EFFORT = QoSProfile(depth=20000, reliability=ReliabilityPolicy.BEST_EFFORT)


def applied(msg):
    """The voltage behind a state's effort (ideal sensors): effort = gain V − emf θ̇."""
    return (np.array(msg.effort) + MOTOR.emf * np.array(msg.velocity)) / MOTOR.gain


def share(msgs, volts):
    """The fraction of states applying ``volts``; every other one must apply 0 V."""
    v = np.array([applied(m) for m in msgs])
    driven = np.all(np.abs(v - volts) < 1e-9, axis=1)
    assert np.all(driven | np.all(np.abs(v) < 1e-9, axis=1)), v[~driven][:3]
    return driven.mean()


class Lifecycle:
    """A node's lifecycle services, called from the probe."""

    def __init__(self, probe, name):
        self.probe = probe
        self.client = LifecycleClient(probe.node, f"{c.NS}/{name}")
        deadline = time.monotonic() + 60
        while not self.client.ready():
            assert time.monotonic() < deadline, f"no lifecycle services of {name}"
            probe.spin_until(Future(), 0.1)

    def __call__(self, label):
        """Request transition ``label``: (success, system time sent, answered (ns))."""
        sent = time.time_ns()
        future = self.client.transition(label)
        assert self.probe.spin_until(future, 10)
        return future.result().success, sent, time.time_ns()

    def state(self):
        future = self.client.state()
        assert self.probe.spin_until(future, 10)
        return future.result().current_state.label


def test_lifecycle_from_another_process(tmp_path, ros_env, procs, probe):
    pfile = tmp_path / "rt.yaml"
    pfile.write_text(yaml.safe_dump(P.to_ros()))
    plant_proc = procs.start_node("plant", ros_env, "--ros-args", "--params-file", str(pfile))
    mixer_proc = procs.start_node("mixer", ros_env, "--ros-args", "--params-file", str(pfile))
    node = probe.node
    states, volts = [], []
    node.create_subscription(JointState, c.JOINT_STATES, states.append, BEST_EFFORT)
    node.create_subscription(JointState, c.MOTOR_VOLTAGE_STAMPED, volts.append, BEST_EFFORT)
    command = node.create_publisher(JointState, c.MOTOR_VOLTAGE_STAMPED, 10)
    torques = {t: node.create_publisher(JointState, t, 10) for t in (c.SLOW_TORQUE, c.FAST_TORQUE)}
    feed = {"command": None, "torque": False}

    def tick():
        now = node.get_clock().now().nanoseconds
        if feed["command"] is not None:
            command.publish(convert.joint_state_msg(now, c.JOINTS, None, None, feed["command"]))
        if feed["torque"]:   # τs + τf = 1 N m, 0.1 N m at rest: (τ / gain) V
            torques[c.SLOW_TORQUE].publish(convert.joint_state_msg(now, c.JOINTS, None, [0.0, 0.0],
                                                                   [0.8, 0.05]))
            torques[c.FAST_TORQUE].publish(convert.joint_state_msg(now, c.JOINTS, None, None,
                                                                   [0.2, 0.05]))
    node.create_timer(0.002, tick)
    plant, mixer = Lifecycle(probe, "plant"), Lifecycle(probe, "mixer")

    def spin(seconds):
        probe.spin_until(Future(), seconds)

    def stamp(m):
        return convert.stamp_ns(m.header.stamp)

    def states_after(t_ns, count, timeout=10.0):
        """Spin until ``count`` states stamped after ``t_ns`` (system time) have come: what
        the checks below judge, waited for instead of a fixed time (a best-effort probe on a
        loaded machine receives fewer a second)."""
        deadline = time.monotonic() + timeout
        while sum(stamp(m) > t_ns for m in states[-count:]) < count:
            assert time.monotonic() < deadline, f"{len(states)} states in all"
            spin(0.05)

    settle = int(0.2e9)   # ns after a transition's answer: 200 periods, the old state gone

    assert plant.state() == "unconfigured" and mixer.state() == "unconfigured"
    spin(1.0)
    assert states == [], "unconfigured: nothing published"

    # configure: the state at 0 V, whatever is commanded
    feed["command"] = [2.0, -1.0]
    ok, _, answered = plant("configure")
    assert ok and plant.state() == "inactive"
    states_after(answered, int(0.5 / PERIOD) + 1)
    assert len(states) > 0.5 / PERIOD
    assert np.allclose([applied(m) for m in states[-200:]], 0.0, atol=1e-9)

    # activate: commands applied; deactivate: 0 V from the next period, state still published
    ok, _, answered = plant("activate")
    assert ok and plant.state() == "active"
    states_after(answered + settle, 300)
    assert share(states[-300:], [2.0, -1.0]) == 1.0
    ok, sent, answered = plant("deactivate")
    states_after(answered, int(0.5 / PERIOD) + 1)
    assert ok and plant.state() == "inactive"
    # the state published right after the last driven one is at 0 V: the period after the
    # transition (and any a late tick integrates with it) is held at 0 V
    order = sorted(states, key=stamp)
    last = max(i for i, m in enumerate(order) if np.abs(applied(m)).max() > 1e-9)
    latency = (stamp(order[last + 1]) - stamp(order[last])) * 1e-9
    inactive = [m for m in order[last + 1:]]
    assert stamp(order[last]) < answered and stamp(order[last]) > sent - 20 * PERIOD * 1e9
    assert np.allclose([applied(m) for m in inactive], 0.0, atol=1e-9)
    assert len(inactive) > 0.5 / PERIOD, "inactive: the state is still published"

    # the mixer: commands only while active; deactivate sends 0 V, which the plant applies
    feed["command"] = None
    spin(0.3)
    volts.clear()   # the probe's own commands (it hears itself) are over
    feed["torque"] = True
    assert plant("activate")[0]
    spin(0.5)
    assert volts == [], "an unconfigured mixer commands nothing"
    assert mixer("configure")[0] and mixer("activate")[0] and mixer.state() == "active"
    spin(1.0)
    expected = np.array([1.0, 0.1]) / MOTOR.gain
    np.testing.assert_allclose(list(volts[-1].effort), expected, rtol=1e-12)
    assert share(states[-300:], expected) == 1.0
    n_before = len(volts)
    ok, _, mixer_answered = mixer("deactivate")
    spin(1.0)
    assert ok and mixer.state() == "inactive"
    assert [list(v.effort) for v in volts[n_before:]][-1:] == [[0.0, 0.0]]
    after = [list(v.effort) for v in volts if stamp(v) > mixer_answered]
    assert after == [], f"the inactive mixer commands nothing ({len(after)} after)"
    order = sorted(states, key=stamp)
    last = max(i for i, m in enumerate(order) if np.abs(applied(m) - expected).max() < 1e-9)
    mixer_latency = (stamp(order[last + 1]) - stamp(order[last])) * 1e-9
    assert np.allclose([applied(m) for m in order[last + 1:]], 0, atol=1e-9)
    assert stamp(order[last]) < mixer_answered
    print(f"\nlifecycle: plant deactivate -> 0 V in the next published state (stamped "
          f"{latency * 1e3:.2f} ms after the last driven one; period {PERIOD * 1e3:g} ms; the "
          f"request took {(answered - sent) * 1e-6:.1f} ms); {len(inactive)} states published "
          f"while inactive; mixer deactivate -> its 0 V command applied from the state "
          f"{mixer_latency * 1e3:.2f} ms after the last commanded one")

    # cleanup: nothing published; shutdown: the processes end, cleanly
    assert plant("deactivate")[0] and plant("cleanup")[0] and plant.state() == "unconfigured"
    spin(0.3)
    n = len(states)
    spin(0.7)
    assert len(states) == n, "unconfigured again: nothing published"
    assert plant("shutdown")[0] and mixer("shutdown")[0]
    assert plant_proc.popen.wait(10) == 0 and mixer_proc.popen.wait(10) == 0
    for proc in (plant_proc, mixer_proc):
        assert "Traceback" not in proc.stderr(), proc.stderr()[-2000:]
