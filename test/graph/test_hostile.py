"""Hostile commands from a foreign node, and who can read the commands (REP 2003).

test/hostile_commander.py floods /tlfm/motor_voltage_stamped, reliable, with NaN, ±inf,
wrong lengths and names, future stamps, ±1e9 and ±1e308 V at 10 kHz for FLOOD_S = 4 s.

- The plant alone (paper profile with end stops: ideal sensors, so every state's effort
  tells the voltage applied over its period exactly): it keeps publishing finite, bounded
  states at its rate, never applies more than its rails, says so on /diagnostics, and applies
  good commands exactly as soon as they return.
- The whole loop (`tlfm up`, rig profile at its 500 Hz, watchdog off so that only the plant's
  physics bounds the arm, the reference at half amplitude): nothing dies (the fast controller's observer restarts instead of
  diverging on the garbage it also reads), the arm stays within its end stops, and the loop
  tracks the reference again after the flood; meanwhile a reliable reader (as ros2_control's
  forward_command_controller subscribes) and a best-effort one both receive /tlfm/motor_voltage
  at the loop's rate.
"""
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import rosgraph

convert = pytest.importorskip("tlfm_ros.ros.convert")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from tlfm_ros import contract as c  # noqa: E402
from tlfm_ros.core import params  # noqa: E402
from tlfm_ros.model.motor import Motor  # noqa: E402
from tlfm_ros.ros import qos  # noqa: E402
from tlfm_ros.ros.health_listener import values  # noqa: E402

# the plant's stepping rate under the flood and the loop's recovery time are judged
pytestmark = [pytest.mark.graph, pytest.mark.realtime]
COMMANDER = Path(__file__).resolve().parents[1] / "hostile_commander.py"
#: s of flood. The commander sends its 12 bad kinds one after the other, 10 messages a
#: millisecond: each kind comes ≈ 800 times a second, and the command a period applies (the
#: last one of the period) changes kind from period to period, so every second of the flood
#: shows the same thing. 4 s gives the plant's own stepping rate (/diagnostics, 1 Hz) two whole
#: flooded seconds after the first, hundreds of rejected and beyond-the-rails commands a
#: second (how much of the flood the plant takes in depends on the CPU it gets: 200-600/s seen
#: at load 9), and the loop a flood four times the 1 s windows its recovery is judged over.
#: (It was 10 s: the same behaviour, 12 s more of pytest time.)
FLOOD_S = 4.0
BEST_EFFORT = QoSProfile(depth=50000, reliability=ReliabilityPolicy.BEST_EFFORT)
#: as rclcpp's SystemDefaultsQoS, which forward_command_controller subscribes its commands with
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class Record:
    """Messages of some topics on the probe, each with its arrival (monotonic s)."""

    def __init__(self, probe, topics):
        self.node = probe.node
        self.got = {t: [] for t in topics}
        self.subs = [probe.node.create_subscription(
            msg_type, topic, lambda m, t=topic: self.got[t].append((time.monotonic(), m)),
            profile) for topic, (msg_type, profile) in topics.items()]

    def close(self):
        """Unsubscribe (the loop's probe serves several tests)."""
        for sub in self.subs:
            self.node.destroy_subscription(sub)
        self.subs = []

    def since(self, topic, t0, t1=float("inf")):
        return [m for t, m in self.got[topic] if t0 <= t < t1]

    def statuses(self, name, since=0.0):
        """(level, message, values) of every /diagnostics status called ``name`` (that came
        after ``since``, monotonic s)."""
        out = []
        for _, msg in [(t, m) for t, m in self.got[c.DIAGNOSTICS] if t >= since]:
            for s in msg.status:
                if s.name == name:
                    level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
                    out.append((level, s.message, values(s)))
        return out


def spin(probe, seconds):
    probe.spin_until(Future(), seconds)


def flood(procs, env, probe):
    """Run the hostile commander to its end, spinning the probe; returns (start, end, its
    closing line)."""
    commander = procs.start([sys.executable, str(COMMANDER), "--ros-args",
                             "-p", f"duration:={FLOOD_S}", "-p", "per_ms:=10"], env)
    assert commander.wait_for_output("hostile: start", timeout=30), commander.stderr()
    t_start = time.monotonic()
    while commander.popen.poll() is None:
        assert time.monotonic() - t_start < FLOOD_S + 30, commander.stderr()
        spin(probe, 0.1)
    line = commander.stdout().strip().splitlines()[-1]
    assert commander.popen.returncode == 0 and line.startswith("hostile: "), line
    return t_start, time.monotonic(), line[len("hostile: "):]


def stamps_s(states):
    return np.array([convert.stamp_ns(m.header.stamp) for m in states]) / 1e9


def test_the_plant_stays_physical_under_hostile_commands(tmp_path, ros_env, procs, probe):
    # a command timeout longer than a stall of this test's own process on a loaded machine
    # (≈0.2 s seen in CI), so that "resumed" checks the plant, not the probe's pace
    p = params.load(loop__mode="realtime", arm__joint_stops__enabled=True,
                    loop__command_timeout=0.4)
    motor, rate = Motor.from_params(p), p["loop.rate"]
    stops, rails = p.array("arm.joint_stops.angle"), p.array("motor.voltage_limit")
    pfile = tmp_path / "paper_with_stops.yaml"
    pfile.write_text(yaml.safe_dump(p.to_ros()))
    plant = procs.start_node("plant", ros_env, "--ros-args", "--params-file", str(pfile),
                             "-p", "autostart:=true")
    rec = Record(probe, {c.JOINT_STATES: (JointState, BEST_EFFORT),
                         c.DIAGNOSTICS: (DiagnosticArray, 100)})
    good = probe.node.create_publisher(JointState, c.MOTOR_VOLTAGE_STAMPED, RELIABLE)
    deadline = time.monotonic() + 60
    while not rec.got[c.JOINT_STATES] or not good.get_subscription_count():
        assert time.monotonic() < deadline and plant.popen.poll() is None, plant.stderr()[-2000:]
        spin(probe, 0.1)
    t_start, t_end, line = flood(procs, ros_env, probe)
    # good commands again, from a reliable publisher: applied from the next period on
    volts = [1.5, -0.75]
    t_good = time.monotonic()
    while time.monotonic() - t_good < 2.5:
        good.publish(convert.joint_state_msg(probe.node.get_clock().now().nanoseconds, c.JOINTS,
                                             None, None, volts))
        spin(probe, 0.002)

    def applied(states):   # ideal sensors: effort = gain V − emf θ̇ at the published θ̇
        return np.array([(np.array(m.effort) + motor.emf * np.array(m.velocity)) / motor.gain
                         for m in states])

    during = rec.since(c.JOINT_STATES, t_start + 0.1, t_end)
    t = stamps_s(during)
    pos, vel = np.array([m.position for m in during]), np.array([m.velocity for m in during])
    v = applied(during)
    assert np.isfinite(pos).all() and np.isfinite(vel).all() and np.isfinite(v).all()
    assert np.all(np.abs(pos) <= stops) and np.all(np.abs(v) <= rails * (1 + 1e-12))
    at_rails = np.mean(np.isclose(np.abs(v), rails, rtol=1e-9).any(axis=1))
    published = len(during) / (t[-1] - t[0])
    resumed = applied(rec.since(c.JOINT_STATES, t_good + 0.1, t_good + 2.5))
    np.testing.assert_allclose(resumed, [volts] * len(resumed), atol=1e-9)
    # the arm keeps real time (late ticks integrate every period that passed: stepping at the
    # rate); how many states go out, and reach the probe, depends on what else the two cores
    # run (seen: 77-98 % of the rate, gaps up to 160 ms with another graph test beside)
    stepping = [v["rate_hz"] for level, _, v in rec.statuses("plant: loop", t_start + 1.0)
                if "rate_hz" in v][:int(FLOOD_S) - 2]
    command = rec.statuses("plant: command")
    rejected = max(v["rejected"] for _, _, v in rec.statuses("plant: input"))
    beyond = max(v["beyond_rails"] for _, _, v in command)
    print(f"\nplant under a hostile flood ({line}): {len(during)} states in {t[-1] - t[0]:.1f} s "
          f"({published:.0f}/s, largest gap {np.diff(t).max() * 1e3:.1f} ms; stepping "
          f"{min(stepping):.0f}-{max(stepping):.0f} periods/s), all finite; "
          f"|θ| ≤ {np.abs(pos).max(axis=0).round(3).tolist()} rad (end stops {stops[0]:g}), "
          f"|θ̇| ≤ {np.abs(vel).max():.1f} rad/s, applied |V| ≤ {np.abs(v).max(axis=0).tolist()} V "
          f"(at a rail in {at_rails:.0%} of the periods); {rejected:.0f} rejected, {beyond:.0f} "
          f"beyond the rails; {len(resumed)} states after the flood apply {volts} V exactly")
    assert min(stepping) > 0.85 * rate, stepping   # seen: 900 Hz in one second under load 5
    # the loop's rate is the plant's own count (stepping); the best-effort probe only needs
    # enough states to judge them (it received 60-98 % of them; gaps printed)
    assert published > 0.1 * rate
    # counted, as many a flooded second as over the 10 s flood this was (more than 1000 each)
    assert rejected > 100 * FLOOD_S and beyond > 100 * FLOOD_S
    assert any(level == 1 and "beyond the rails" in msg for level, msg, _ in command)
    assert any(level == 1 and "rejected" in msg for level, msg, _ in rec.statuses("plant: input"))
    # good commands: OK again (the first report after them may still count the flood's end)
    after = [level for level, _, _ in rec.statuses("plant: command", t_good + 1.1)]
    assert after and not any(after), rec.statuses("plant: command", t_good)
    assert plant.popen.poll() is None and "Traceback" not in plant.stderr()


# ---- the whole loop -------------------------------------------------------------------------

#: the reference at half the paper's amplitude: the rig's current amplifier follows it within
#: 2.5 mrad rms over any second offline (the full one saturates it at its peaks: 116 mrad),
#: so "tracking again" means one thing all along the trajectory
RIG = params.load("rig500", loop__mode="realtime", safety__enabled=False,
                  reference__scale=[0.5, 0.5])
RECOVERY_S = 15.0   # s after the flood within which the loop must track again
#: rad rms over one second: tracking again (as well as before the flood, or this well;
#: undisturbed 1-3 mrad on an idle machine, tens on a loaded one)
TRACKING = 0.01


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    """The running graph: (env, `tlfm up` process, processes, a probe that has discovered the
    graph; each test subscribes what it reads and unsubscribes at its end)."""
    tmp = tmp_path_factory.mktemp("loop")
    cfg = tmp / "rig500_no_watchdog.yaml"
    cfg.write_text(yaml.safe_dump(RIG.to_ros()))
    env = rosgraph.make_env()
    procs = rosgraph.Processes(tmp)
    try:   # stopped also when the graph never comes up
        up = procs.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--mode", "realtime",
                          "--config", str(cfg), "--duration", "300", "--run-dir", str(tmp / "up")],
                         env)
        with rosgraph.Probe(env) as probe:
            rec = Record(probe, {c.MOTOR_VOLTAGE_STAMPED: (JointState, BEST_EFFORT)})
            deadline = time.monotonic() + 120
            while len(rec.since(c.MOTOR_VOLTAGE_STAMPED,
                                time.monotonic() - 1.0)) < 0.5 * RIG["loop.rate"]:
                assert time.monotonic() < deadline and up.popen.poll() is None, up.stderr()[-3000:]
                spin(probe, 0.2)
            rec.close()
            yield env, up, procs, probe
    finally:
        procs.stop_all()


def test_reliable_and_best_effort_readers_both_get_the_commands(loop):
    _, up, _, probe = loop
    rate = RIG["loop.rate"]
    rec = Record(probe, {c.MOTOR_VOLTAGE: (Float64MultiArray, RELIABLE),
                         c.JOINT_STATES: (JointState, RELIABLE),
                         c.MOTOR_VOLTAGE_STAMPED: (JointState, BEST_EFFORT)})
    best = []
    best_sub = probe.node.create_subscription(Float64MultiArray, c.MOTOR_VOLTAGE,
                                              lambda m: best.append(time.monotonic()), BEST_EFFORT)
    try:
        deadline = time.monotonic() + 30
        while not (rec.got[c.MOTOR_VOLTAGE] and best and rec.got[c.JOINT_STATES]):
            assert time.monotonic() < deadline, up.stderr()[-3000:]
            spin(probe, 0.1)
        spin(probe, 0.5)   # both matched and flowing
        t0 = time.monotonic()
        spin(probe, 3.0)
        t1 = time.monotonic()
    finally:
        rec.close()
        probe.node.destroy_subscription(best_sub)
    reliable = len(rec.since(c.MOTOR_VOLTAGE, t0, t1)) / (t1 - t0)
    best_effort = len([t for t in best if t0 <= t < t1]) / (t1 - t0)
    states = len(rec.since(c.JOINT_STATES, t0, t1)) / (t1 - t0)
    sent = len(rec.since(c.MOTOR_VOLTAGE_STAMPED, t0, t1)) / (t1 - t0)
    print(f"\n{c.MOTOR_VOLTAGE} (the mixer commanding {sent:.0f}/s, loop rate {rate:g} Hz): "
          f"reliable reader {reliable:.0f}/s, best-effort reader {best_effort:.0f}/s; "
          f"{c.JOINT_STATES} to a reliable reader {states:.0f}/s")
    # REP 2003: the mixer's writer keeps the last 5 commands, so a reliable reader that lags
    # more than 5 periods (this test's Python probe, on a loaded machine) loses samples instead
    # of slowing the loop (seen: 422/s of 472/s reliable, 472/s best effort, in CI)
    assert reliable > 0.8 * sent and best_effort > 0.8 * sent
    # the loop runs (a loaded machine: not every state answered; seen 134/s of 500 under load 5)
    assert sent > 0.2 * rate and states > 0.5 * rate


def test_the_loop_recovers_from_hostile_commands(loop):
    env, up, procs, probe = loop
    stops = RIG.array("arm.joint_stops.angle")
    count = 2 * np.pi / (RIG.array("sensors.encoder.counts_per_rev") * RIG.array("motor.gear_ratio"))
    rec = Record(probe, {c.JOINT_STATES: (JointState, BEST_EFFORT),
                         c.REFERENCE: (JointTrajectory,
                                       qos.topic_qos(c.REFERENCE, "realtime", "subscriber")),
                         c.DIAGNOSTICS: (DiagnosticArray, 100)})
    try:
        deadline = time.monotonic() + 60   # the reference's latched preview, 2 s of states
        while len(rec.got[c.JOINT_STATES]) < 2 * RIG["loop.rate"] or not rec.got[c.REFERENCE]:
            assert time.monotonic() < deadline and up.popen.poll() is None, up.stderr()[-3000:]
            spin(probe, 0.2)
        before = rec.since(c.JOINT_STATES, 0.0)
        rms_before, _, _ = rosgraph.tracking_error(before, [m for _, m in rec.got[c.REFERENCE]],
                                                   *stamps_s(before)[[0, -1]])
        t_start, t_end, line = flood(procs, env, probe)
        recovered, errors = None, []
        while recovered is None and time.monotonic() - t_end < RECOVERY_S:
            spin(probe, 1.0)
            last = rec.since(c.JOINT_STATES, time.monotonic() - 1.0)
            t = stamps_s(last)
            rms, _, _ = rosgraph.tracking_error(last, [m for _, m in rec.got[c.REFERENCE]],
                                                t[0], t[-1])
            errors.append(rms.max())
            if rms.max() < max(TRACKING, 1.5 * rms_before.max()):
                recovered = time.monotonic() - t_end
    finally:
        rec.close()
    during = rec.since(c.JOINT_STATES, t_start, t_end)
    pos = np.array([m.position for m in during])
    restarts = max([v.get("observer_restarts", 0) for _, _, v in
                    rec.statuses("fast_controller: loop")], default=0)
    print(f"\nloop under a hostile flood ({line}): before {(rms_before * 1e3).round(1).tolist()} "
          f"mrad rms; during, {len(during)} states, |θ| ≤ {np.abs(pos).max():.3f} rad; the "
          f"fast controller's observer restarted {restarts:.0f} times; after, rms per second "
          f"{[round(e * 1e3) for e in errors]} mrad: tracking as before again "
          f"{recovered if recovered is None else round(recovered, 1)} s after the flood")
    assert np.isfinite(pos).all() and np.all(np.abs(pos) <= stops + count * 1.01)
    assert recovered is not None, errors
    assert up.popen.poll() is None and "Traceback" not in up.stderr(), up.stderr()[-3000:]
