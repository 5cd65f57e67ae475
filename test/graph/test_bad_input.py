"""Bad input on a live graph: every node, driven by real publishers of malformed messages
(NaN/inf, wrong lengths, wrong names, empty required fields, stamps from the future), drops
them, keeps running, answers good messages exactly as before, warns at most about once a
second, and never publishes a non-finite number. Each node runs alone in a ROS domain of its
own (all started at once), so what it publishes comes from the test's messages only.
"""
import math
import re
import time

import numpy as np
import pytest
import yaml

import rosgraph

convert = pytest.importorskip("tlfm_ros.ros.convert")
from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from tlfm_ros.core import params  # noqa: E402
from tlfm_ros.control import Controller  # noqa: E402
from tlfm_ros.control.controllers import law_input  # noqa: E402
from tlfm_ros.model.motor import Motor  # noqa: E402
from tlfm_ros.model.sensors import Amplifier  # noqa: E402
from tlfm_ros import contract as c  # noqa: E402
from tlfm_ros.ros import qos  # noqa: E402
from tlfm_ros.core.reference import for_loop as make_reference  # noqa: E402

# the nodes are realtime; the plant's command timeout to zero is judged to 30 ms
pytestmark = [pytest.mark.graph, pytest.mark.realtime]
NAN, INF = math.nan, math.inf
S = convert.NS_PER_S
REJECTED = "rejected message on"
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: the reference previews are latched (reliable, transient local): a publisher must offer that
REFERENCE_QOS = qos.topic_qos(c.REFERENCE, "realtime")
PACE_S = 0.003   # between two published messages
P_RT = params.load(loop__mode="realtime")
P_LS = params.load()
P_RIG = params.load("rig", loop__mode="realtime")
#: the plant under test: a command timeout long enough that a stall of this test's own process
#: (a loaded CI machine: ≈0.2 s seen) is not taken for the timeout
P_PLANT = params.load(loop__mode="realtime", loop__command_timeout=0.4)


# ---- the nodes under test, each alone in a domain ---------------------------------------

@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad_input")
    files = {}
    for name, p in (("realtime", P_RT), ("lockstep", P_LS), ("rig", P_RIG),
                    ("plant", P_PLANT)):
        files[name] = tmp / f"{name}.yaml"
        files[name].write_text(yaml.safe_dump(p.to_ros()))
    plan = {"mixer": ("mixer", "realtime"), "slow_controller": ("slow_controller", "realtime"),
            "fast_controller": ("fast_controller", "realtime"), "plant": ("plant", "plant"),
            "reference": ("reference", "lockstep"), "fast_rig": ("fast_controller", "rig")}
    domains = rosgraph.fresh_domains(len(plan))
    registry = rosgraph.Processes(tmp)
    out = {}
    for i, (key, (name, config)) in enumerate(plan.items()):
        env = rosgraph.make_env(domain_id=domains[i])
        args = ["--ros-args", "--params-file", str(files[config]), "-p", "autostart:=true"]
        if config == "lockstep":
            args += ["-p", "use_sim_time:=true"]
        out[key] = (registry.start_node(name, env, *args), env)
    yield out
    registry.stop_all(together=True)


class Bench:
    """A probe in one node's domain: publishers of its inputs, recorders of its outputs."""

    def __init__(self, env):
        self.probe = rosgraph.Probe(env)
        self.node = self.probe.node
        self.pubs, self.subs, self.got = {}, {}, {}

    def close(self):
        self.probe.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def publisher(self, topic, msg_type, profile=BEST_EFFORT):
        self.pubs[topic] = self.node.create_publisher(msg_type, topic, profile)

    def recorder(self, topic, msg_type, profile=BEST_EFFORT):
        self.got[topic] = []
        self.subs[topic] = self.node.create_subscription(
            msg_type, topic, lambda m, t=topic: self.got[t].append(m), profile)

    def spin_for(self, seconds):
        self.probe.spin_until(Future(), seconds)

    def spin_until(self, condition, timeout):
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.spin_for(0.01)
        return True

    def wait_matched(self, proc, timeout=60.0):
        """Until every publisher and recorder is matched with the node (it has built)."""
        def matched():
            assert proc.popen.poll() is None, proc.stderr()[-3000:]
            return (all(p.get_subscription_count() for p in self.pubs.values())
                    and all(s.get_publisher_count() for s in self.subs.values()))
        assert self.spin_until(matched, timeout), proc.stderr()[-3000:]
        self.spin_for(0.3)  # discovery on the node's side as well

    def send(self, topic, msg):
        self.pubs[topic].publish(msg)
        self.spin_for(PACE_S)

    def take(self, topic):
        msgs, self.got[topic] = self.got[topic], []
        return msgs


def now_ns(bench):
    return bench.node.get_clock().now().nanoseconds  # system time, as the nodes' realtime clock


def js(stamp, names, pos=None, vel=None, eff=None):
    """A JointState built field by field, without convert's checks (it may be malformed)."""
    msg = JointState(name=list(names))
    msg.header.stamp = convert.to_time_msg(stamp)
    msg.position = [float(x) for x in (pos or [])]
    msg.velocity = [float(x) for x in (vel or [])]
    msg.effort = [float(x) for x in (eff or [])]
    return msg


def bad_variants(names, fields):
    """Malformed copies of a good JointState (fields: the required ones, name -> values),
    as (label, function stamp -> msg). The future stamp is 5 s ahead of the given one."""
    n = len(names)

    def with_field(field, values):
        return lambda s: js(s, names, **{**fields, field: values})

    out = []
    for field in fields:
        out += [(f"NaN {field}", with_field(field, [NAN] + [0.0] * (n - 1))),
                (f"inf {field}", with_field(field, [0.0] * (n - 1) + [INF])),
                (f"-inf {field}", with_field(field, [-INF] * n)),
                (f"short {field}", with_field(field, [0.0] * (n - 1))),
                (f"long {field}", with_field(field, [0.0] * (n + 1))),
                (f"empty {field}", with_field(field, []))]
    # read by name: any order and extra joints are fine (test_slow_controller), a missing or
    # repeated name is not
    out += [("a name missing", lambda s: js(s, [*names[:-1], "elsewhere"], **fields)),
            ("a name twice", lambda s: js(s, [*names[:-1], names[0]], **fields)),
            ("other names", lambda s: js(s, [f"x{i}" for i in range(n)], **fields)),
            ("no names", lambda s: js(s, [], **fields)),
            ("future stamp", lambda s: js(s + 5 * S, names, **fields))]
    return out


def rejected_lines(proc):
    return [ln for ln in proc.stderr().splitlines() if REJECTED in ln]


def rejected_total(proc):
    found = re.findall(r"\((\d+) so far\)", "\n".join(rejected_lines(proc)))
    return int(found[-1]) if found else 0


def flush_rejected_count(bench, proc, topic, msg, before):
    """The throttle hides the last count: wait it out, send one more bad message, read it."""
    bench.spin_for(1.1)
    bench.send(topic, msg)
    assert bench.spin_until(lambda: rejected_total(proc) > before, 5.0), proc.stderr()[-2000:]
    return rejected_total(proc)


def assert_finite(msgs, field):
    for m in msgs:
        values = list(getattr(m, field))
        assert values and all(map(math.isfinite, values)), m


def check_log(proc, sent_bad, bad_seconds, what, exact=False):
    lines = rejected_lines(proc)
    total = rejected_total(proc)
    print(f"\n{what}: {sent_bad} bad messages sent in {bad_seconds:.2f} s, {total} rejected, "
          f"{len(lines)} warning lines; e.g. {lines[0].split('] ', 2)[-1][:150]}")
    # realtime subscriptions are best effort, keep last 1: a message overwritten before the
    # node's callback ran is lost, not rejected; lockstep ones are reliable: every one counts
    assert exact and total == sent_bad or not exact and 0.8 * sent_bad <= total <= sent_bad, \
        (total, sent_bad, lines)
    # throttled to one a second: at most one per started second of bad input, plus the flush
    assert 1 <= len(lines) <= math.ceil(bad_seconds) + 2, lines
    assert "Traceback" not in proc.stderr()
    assert proc.popen.poll() is None, proc.stderr()[-2000:]


# ---- convert: the future-stamp check ------------------------------------------------------

def test_check_stamp_rejects_only_the_future_beyond_the_tolerance():
    now = 1_800_000_000 * S
    msg = js(now + S + 1, c.JOINTS, [0.0, 0.0])
    with pytest.raises(convert.MessageError, match="ahead of the clock"):
        convert.from_joint_state(msg, c.JOINTS, now_ns=now)
    assert convert.from_joint_state(msg, c.JOINTS)[0] == now + S + 1          # lockstep: no check
    assert convert.from_joint_state(msg, c.JOINTS, now_ns=now + 1)[0] == now + S + 1  # 1 s: ok
    old = js(now - 3600 * S, c.JOINTS, [0.0, 0.0])
    assert convert.from_joint_state(old, c.JOINTS, now_ns=now)[0] == now - 3600 * S
    traj = convert.trajectory_msg(now + 2 * S, c.JOINTS, 1_000_000, [[0, 0]], [[0, 0]], [[0, 0]])
    with pytest.raises(convert.MessageError, match="ahead"):
        convert.from_trajectory(traj, c.JOINTS, 1_000_000, now_ns=now)
    with pytest.raises(convert.MessageError):
        convert.check_stamp(now + 11, now, max_ahead_ns=10)


# ---- mixer --------------------------------------------------------------------------------

def test_mixer(nodes):
    proc, env = nodes["mixer"]
    with Bench(env) as b:
        _mixer(b, proc)


def _mixer(b, proc):
    amp = Amplifier(P_RT)
    for topic in (c.SLOW_TORQUE, c.FAST_TORQUE):
        b.publisher(topic, JointState)
    b.recorder(c.MOTOR_VOLTAGE, Float64MultiArray)
    b.recorder(c.MOTOR_VOLTAGE_STAMPED, JointState)
    b.wait_matched(proc)
    b.spin_for(0.3)   # the mixer publishes the array twin once it has seen its reader
    # the slow torque carries the joint rate of its state (the back-EMF term)
    good = {c.SLOW_TORQUE: {"vel": [0.3, -0.7], "eff": [0.4, 0.05]},
            c.FAST_TORQUE: {"eff": [-0.02, 0.01]}}
    expected, _ = amp.command(np.add(good[c.SLOW_TORQUE]["eff"], good[c.FAST_TORQUE]["eff"]),
                              good[c.SLOW_TORQUE]["vel"])

    def triple(stamp, bad_topic=None, bad=None):
        for topic, fields in good.items():
            msg = bad(stamp) if topic == bad_topic else js(stamp, c.JOINTS, **fields)
            b.send(topic, msg)

    def answered(n):
        return b.spin_until(lambda: len(b.got[c.MOTOR_VOLTAGE_STAMPED]) >= n, 5.0)

    triple(now_ns(b))
    assert answered(1), proc.stderr()[-2000:]
    first = b.take(c.MOTOR_VOLTAGE)
    assert [list(m.data) for m in first] == [expected.tolist()]
    b.take(c.MOTOR_VOLTAGE_STAMPED)

    # every triple has one malformed member: none may complete, nothing may come out
    variants = [(topic, label, f) for topic, fields in good.items()
                for label, f in bad_variants(c.JOINTS, fields)]
    t0, sent = time.monotonic(), 0
    for _ in range(3):
        for topic, label, make in variants:
            triple(now_ns(b), topic, make)
            sent += 1
    bad_seconds = time.monotonic() - t0
    b.spin_for(0.2)
    assert b.take(c.MOTOR_VOLTAGE) == [] and b.take(c.MOTOR_VOLTAGE_STAMPED) == []
    sent += 1
    total = flush_rejected_count(b, proc, c.SLOW_TORQUE, js(now_ns(b), ["j"], eff=[1.0]),
                                 rejected_total(proc))
    # a triple stamped an hour ago is not malformed: answered (stamped so), then the present
    triple(now_ns(b) - 3600 * S)
    assert answered(1)
    past = b.take(c.MOTOR_VOLTAGE_STAMPED)
    assert convert.stamp_ns(past[0].header.stamp) < now_ns(b) - 3599 * S
    stamp = now_ns(b)
    triple(stamp)
    assert answered(1), proc.stderr()[-2000:]
    last = b.take(c.MOTOR_VOLTAGE_STAMPED)
    assert convert.stamp_ns(last[0].header.stamp) == stamp
    assert list(last[0].effort) == expected.tolist()
    after = b.take(c.MOTOR_VOLTAGE)
    assert [list(m.data) for m in after] == [expected.tolist()] * 2
    assert_finite(first + after, "data")
    assert_finite(past + last, "effort")
    assert total == rejected_total(proc)
    check_log(proc, sent, bad_seconds, f"mixer ({len(variants)} kinds x 3)")


# ---- slow controller ----------------------------------------------------------------------

def test_slow_controller(nodes):
    proc, env = nodes["slow_controller"]
    with Bench(env) as b:
        _slow(b, proc)


def _traj(stamp, names, pos, vel, acc, points=1):
    """A JointTrajectory of `points` equal points, unchecked (it may be malformed)."""
    msg = JointTrajectory(joint_names=list(names))
    msg.header.stamp = convert.to_time_msg(stamp)
    msg.points = [JointTrajectoryPoint(positions=[float(x) for x in pos],
                                       velocities=[float(x) for x in vel],
                                       accelerations=[float(x) for x in acc])
                  for _ in range(points)]
    return msg


def _slow(b, proc):
    ctrl = Controller(P_RT)
    b.publisher(c.JOINT_STATES, JointState)
    b.publisher(c.REFERENCE, JointTrajectory, REFERENCE_QOS)
    b.recorder(c.SLOW_TORQUE, JointState)
    b.wait_matched(proc)
    ref = ([0.1, 0.12], [0.05, -0.02], [0.3, 0.1])
    state = {"pos": [0.09, 0.13], "vel": [0.0, 0.01]}
    expected = ctrl.slow(law_input(0.0, P_RT.dt, np.array(state["pos"]), np.array(state["vel"]),
                                   tuple(map(np.array, ref))))

    def ask(stamp):
        b.send(c.JOINT_STATES, js(stamp, c.JOINTS, **state))
        assert b.spin_until(lambda: b.got[c.SLOW_TORQUE], 5.0), proc.stderr()[-2000:]
        (msg,) = b.take(c.SLOW_TORQUE)
        assert convert.stamp_ns(msg.header.stamp) == stamp
        return list(msg.effort)

    b.send(c.REFERENCE, _traj(now_ns(b), c.JOINTS, *ref))
    assert ask(now_ns(b)) == expected.tolist()
    # a JointState is read by name: other joints and any order give the same answer
    stamp = now_ns(b)
    b.send(c.JOINT_STATES, js(stamp, ["gripper", "joint_2", "joint_1"], [9.0, *state["pos"][::-1]],
                              [0.0, *state["vel"][::-1]]))
    assert b.spin_until(lambda: b.got[c.SLOW_TORQUE], 5.0), proc.stderr()[-2000:]
    assert list(b.take(c.SLOW_TORQUE)[0].effort) == expected.tolist()

    bad_parts = {"NaN positions": ([NAN, 0.0], ref[1], ref[2]),
                 "inf velocities": (ref[0], [INF, 0.0], ref[2]),
                 "short accelerations": (ref[0], ref[1], [0.0]),
                 "empty positions": ([], ref[1], ref[2])}
    bad_refs = [(label, lambda s, p=parts: _traj(s, c.JOINTS, *p))
                for label, parts in bad_parts.items()]
    bad_refs += [("reversed names", lambda s: _traj(s, c.JOINTS[::-1], *ref)),
                 ("no points", lambda s: _traj(s, c.JOINTS, *ref, points=0)),
                 ("two points", lambda s: _traj(s, c.JOINTS, *ref, points=2)),
                 ("future stamp", lambda s: _traj(s + 5 * S, c.JOINTS, *ref))]
    bad_states = bad_variants(c.JOINTS, state)
    t0, sent = time.monotonic(), 0
    for _ in range(4):
        for _, make in bad_refs:     # none of them may replace the reference
            b.send(c.REFERENCE, make(now_ns(b)))
            sent += 1
        for _, make in bad_states:   # none of them may be answered
            b.send(c.JOINT_STATES, make(now_ns(b)))
            sent += 1
    bad_seconds = time.monotonic() - t0
    b.spin_for(0.2)
    assert b.take(c.SLOW_TORQUE) == []
    sent += 1
    flush_rejected_count(b, proc, c.JOINT_STATES, js(now_ns(b), c.JOINTS, [NAN, 0], [0, 0]),
                         rejected_total(proc))
    assert ask(now_ns(b)) == expected.tolist(), "a rejected reference was used"
    assert ask(now_ns(b) - 3600 * S) == expected.tolist()   # an old stamp is no reason to refuse
    check_log(proc, sent, bad_seconds,
              f"slow_controller ({len(bad_refs)} + {len(bad_states)} kinds x 4)")


# ---- fast controller ----------------------------------------------------------------------

def test_fast_controller(nodes):
    proc, env = nodes["fast_controller"]
    with Bench(env) as b:
        _fast(b, proc)


def _fast(b, proc):
    ctrl = Controller(P_RT)
    modes = c.mode_names(P_RT["arm.n_modes"])
    for topic in (c.JOINT_STATES, c.MODAL_STATE):
        b.publisher(topic, JointState)
    b.publisher(c.REFERENCE, JointTrajectory, REFERENCE_QOS)
    b.recorder(c.FAST_TORQUE, JointState)
    b.wait_matched(proc)
    good = {c.JOINT_STATES: (c.JOINTS, {"pos": [0.1, 0.3], "vel": [0.2, -0.1]}),
            c.MODAL_STATE: (modes, {"pos": [1e-3, -2e-4, 5e-4, 1e-4], "vel": [0.01, 0, -0.02, 0]})}
    ref = ([0.1, 0.12], [0.05, -0.02], [0.3, 0.1])
    b.send(c.REFERENCE, _traj(now_ns(b), c.JOINTS, *ref))   # held past its one point
    arr = {t: {k: np.array(v) for k, v in f.items()} for t, (_, f) in good.items()}
    theta, theta_dot = arr[c.JOINT_STATES]["pos"], arr[c.JOINT_STATES]["vel"]
    # the fast controller evaluates the slow law itself (δ̄ needs τs of the same state)
    ref = tuple(map(np.array, ref))
    tau_s = ctrl.slow(law_input(0.0, P_RT.dt, theta, theta_dot, ref, modes=len(modes)))
    expected = ctrl.fast(law_input(0.0, P_RT.dt, theta, theta_dot, ref, arr[c.MODAL_STATE]["pos"],
                                   arr[c.MODAL_STATE]["vel"], tau_s=tau_s))

    def triple(stamp, bad_topic=None, bad=None):
        for topic, (names, fields) in good.items():
            b.send(topic, bad(stamp) if topic == bad_topic else js(stamp, names, **fields))

    def answer(stamp):
        triple(stamp)
        assert b.spin_until(lambda: b.got[c.FAST_TORQUE], 5.0), proc.stderr()[-2000:]
        (msg,) = b.take(c.FAST_TORQUE)
        assert convert.stamp_ns(msg.header.stamp) == stamp
        assert all(map(math.isfinite, msg.effort))
        return list(msg.effort)

    assert answer(now_ns(b)) == expected.tolist()
    variants = [(topic, make) for topic, (names, fields) in good.items()
                for _, make in bad_variants(names, fields)]
    t0, sent = time.monotonic(), 0
    for _ in range(3):
        for topic, make in variants:
            triple(now_ns(b), topic, make)
            sent += 1
    bad_seconds = time.monotonic() - t0
    b.spin_for(0.2)
    assert b.take(c.FAST_TORQUE) == []
    sent += 1
    flush_rejected_count(b, proc, c.MODAL_STATE, js(now_ns(b), modes[:2], [0, 0], [0, 0]),
                         rejected_total(proc))
    assert answer(now_ns(b)) == expected.tolist()
    check_log(proc, sent, bad_seconds, f"fast_controller ({len(variants)} kinds x 3)")


# ---- plant (realtime): garbage voltage, then zero voltage after the command timeout ----

def test_plant_realtime_rejects_garbage_voltage_and_times_out_to_zero(nodes):
    proc, env = nodes["plant"]
    with Bench(env) as b:
        _plant(b, proc)


def _implied_voltage(motor, msg):
    """The voltage behind a joint state's effort: effort = gain·V − emf·θ̇."""
    return (np.array(msg.effort) + motor.emf * np.array(msg.velocity)) / motor.gain


def _plant(b, proc):
    motor = Motor.from_params(P_PLANT)
    timeout = P_PLANT["loop.command_timeout"]
    b.publisher(c.MOTOR_VOLTAGE_STAMPED, JointState)
    b.recorder(c.JOINT_STATES, JointState)
    b.wait_matched(proc)
    good = [1.5, -0.8]

    def command(values, seconds, period=0.005):
        """Publish values (a list, or a list of lists cycled) every period for seconds."""
        cycle = values if isinstance(values[0], list) else [values]
        t_end, i = time.monotonic() + seconds, 0
        while time.monotonic() < t_end:
            b.pubs[c.MOTOR_VOLTAGE_STAMPED].publish(
                js(now_ns(b), c.JOINTS, eff=cycle[i % len(cycle)]))
            sent_at = now_ns(b)
            i += 1
            b.spin_for(period)
        return i, sent_at

    _, t_last_good = command(good, 0.5)
    held = b.take(c.JOINT_STATES)
    v_held = np.array([_implied_voltage(motor, m) for m in held[-200:]])
    np.testing.assert_allclose(v_held, [good] * len(v_held), atol=1e-9)

    garbage = [[NAN, 1.0], [1.0, 2.0, 3.0], [INF, 0.0], [], [0.0, -INF], [5.0]]
    t0 = time.monotonic()
    sent, _ = command(garbage, timeout + 0.3)
    bad_seconds = time.monotonic() - t0
    during = b.take(c.JOINT_STATES)
    volts = np.array([_implied_voltage(motor, m) for m in during])
    stamps = np.array([convert.stamp_ns(m.header.stamp) for m in during])
    zero = np.all(np.abs(volts) < 1e-9, axis=1)
    assert zero[-100:].all(), "the plant must apply zero voltage after the command timeout"
    first_zero = stamps[np.flatnonzero(zero)[0]]
    to_zero = (first_zero - t_last_good) / S
    assert np.all(np.abs(volts[~zero] - good) < 1e-9), "only the good voltage or zero"
    print(f"\nplant: garbage on {c.MOTOR_VOLTAGE_STAMPED}; zero voltage {to_zero * 1e3:.1f} ms after the "
          f"last good command (command_timeout {timeout * 1e3:g} ms)")
    assert timeout - 0.005 < to_zero < timeout + 0.03
    def said_zero():  # at once, or within the second after the plant's last such line
        warn = [ln for ln in proc.stderr().splitlines() if "zero voltage" in ln]
        return any(int(float(re.search(r"\] \[(\d+\.\d+)\]", ln).group(1)) * 1e9) > t_last_good
                   for ln in warn)
    assert b.spin_until(said_zero, 3.0), proc.stderr()[-2000:]

    sent += 1
    flush_rejected_count(b, proc, c.MOTOR_VOLTAGE_STAMPED, js(now_ns(b), c.JOINTS, eff=[NAN, NAN]),
                         rejected_total(proc))
    command([0.5, 0.25], 0.5)
    resumed = b.take(c.JOINT_STATES)[-100:]
    np.testing.assert_allclose([_implied_voltage(motor, m) for m in resumed],
                               [[0.5, 0.25]] * len(resumed), atol=1e-9)
    assert b.spin_until(lambda: "commands resumed" in proc.stderr()[-3000:], 3.0)
    assert_finite(held + during + resumed, "effort")
    assert_finite(held + during + resumed, "position")
    check_log(proc, sent, bad_seconds, "plant (realtime) motor_voltage")


# ---- reference (lockstep): stray /clock ticks ----------------------------------------------

def test_reference_lockstep_rejects_stray_clock(nodes):
    proc, env = nodes["reference"]
    with Bench(env) as b:
        _reference(b, proc)


def _reference(b, proc):
    gen = make_reference(P_LS)
    dt_ns = round(1e9 * P_LS.dt)
    b.publisher(c.CLOCK, Clock, qos.RELIABLE)
    b.recorder(c.REFERENCE, JointTrajectory, RELIABLE)
    b.wait_matched(proc)

    n = P_LS["loop.reference_preview"]

    def tick(k, windows=(0, 1)):
        """/clock k (a window start: the node's content filter passes only those); the window
        of k and the next come unless already sent (or the run restarted)."""
        b.send(c.CLOCK, convert.clock_msg(k * dt_ns))
        if not windows:
            b.spin_for(0.3)
            assert b.take(c.REFERENCE) == []
            return
        assert b.spin_until(lambda: len(b.got[c.REFERENCE]) >= len(windows), 5.0), \
            proc.stderr()[-2000:]
        for w, msg in zip(windows, b.take(c.REFERENCE)):
            stamp, pos, vel, acc = convert.from_trajectory(msg, c.JOINTS, dt_ns)
            assert stamp == w * n * dt_ns and len(pos) == n
            for i in (0, n - 1):
                assert [pos[i].tolist(), vel[i].tolist(), acc[i].tolist()] == \
                    [a.tolist() for a in gen.at_step(w * n + i)]

    tick(0)
    # wall-clock time as /clock (1.8e9 s) used to keep the node stepping RK4 for days
    stray = [Clock(clock=Time(sec=1_800_000_000)), Clock(clock=Time(sec=10_000)),
             Clock(clock=Time(sec=2_000_000_000, nanosec=900_000_000))]
    t0 = time.monotonic()
    for _ in range(20):
        for msg in stray:
            b.send(c.CLOCK, msg)
    bad_seconds = time.monotonic() - t0
    sent = 20 * len(stray)
    b.spin_for(0.3)
    assert b.take(c.REFERENCE) == []
    tick(n, windows=(2,))
    sent += 1
    flush_rejected_count(b, proc, c.CLOCK, stray[0], rejected_total(proc))
    tick(2 * n, windows=(3,))
    tick(0)  # the plant started over: replayed from step 0
    check_log(proc, sent, bad_seconds, "reference (lockstep) /clock", exact=True)


# ---- fast controller on the observer (rig profile): samples before any voltage ------------

def test_fast_controller_observer_before_any_voltage(nodes):
    """Realtime: the first states reach the fast controller before the mixer has sent any
    voltage (it needs τf first). The observer then predicts with the 0 V the plant holds;
    it used to be handed None, and the process died on the second sample."""
    proc, env = nodes["fast_rig"]
    with Bench(env) as b:
        for topic in (c.JOINT_STATES, c.TIP_DEFLECTION):
            b.publisher(topic, JointState)
        b.publisher(c.REFERENCE, JointTrajectory, REFERENCE_QOS)
        b.recorder(c.FAST_TORQUE, JointState)
        b.wait_matched(proc)
        b.send(c.REFERENCE, _traj(now_ns(b), c.JOINTS, [0.1, 0.1], [0.0, 0.0], [0.0, 0.0]))
        for k in range(5):
            stamp = now_ns(b)
            b.send(c.JOINT_STATES, js(stamp, c.JOINTS, [0.1, 0.1], [0.0, 0.0]))
            b.send(c.TIP_DEFLECTION, js(stamp, c.GAUGES, [1e-5, -2e-5]))
            assert b.spin_until(lambda: len(b.got[c.FAST_TORQUE]) > k, 5.0), proc.stderr()[-3000:]
        assert_finite(b.got[c.FAST_TORQUE], "effort")
        assert proc.popen.poll() is None and "Traceback" not in proc.stderr()
        assert "modal observer" in proc.stderr()
