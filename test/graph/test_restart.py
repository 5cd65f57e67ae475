"""A node that dies mid-run and is started again. Lockstep: the plant holds step k and re-sends
it until the restarted slow controller answers, and the run stays bit-identical to the
offline simulation. Realtime: without the mixer the plant applies zero voltage after
loop.command_timeout; a restarted mixer's commands are applied again, plant untouched.

The two tests run in this order (lockstep first) in one pytest process on purpose. In that
order the realtime test used to fail (27-30 % of "the plant's" samples at 0 V after a mixer
start, passing alone). The cause was the test's measurement, not the plant or the mixer: it
took the newest 500 samples the best-effort probe had received and asked that 80 % of them
be non-zero. 500 received samples is no fixed time: the plant publishes one state per timer
tick (a late tick integrates the periods that passed and publishes the newest only), and the
probe drops samples when it lags, so on a loaded machine the window reached back into the
0 V periods before the mixer's first command. The plant's own counters (/diagnostics: steps,
age_none, commands) in the same runs show the loop, not the order, varies: the plant held a
command in 57-100 % of the periods of the first second after the start, in both orders,
with the machine at a load of 7-10 on 2 cores (six users), and the test process used the same
0.1 core and 17 threads in both orders (nothing of the lockstep test outlives it). So the
realtime test now judges by the plant's counts: it waits (bounded) for a second in which the
plant held a command in HELD of its periods, after the start and after the restart; what the
probe received is printed only. The hold from the dead mixer's last command to the zero is
read from the probe's samples as a bracket (the samples just before and after each change):
the probe misses samples around the kill at times (a 1 s gap seen in 1 of 2 runs: the hold
then reads 1.5-1008 ms), and the command timeout must lie in the bracket."""
import re
import signal
import time

import numpy as np
import pytest
import yaml


convert = pytest.importorskip("tlfm_ros.ros.convert")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from tlfm_ros.core import params  # noqa: E402
from tlfm_ros.model.motor import Motor  # noqa: E402
from tlfm_ros import contract as c  # noqa: E402
from tlfm_ros.ros import qos  # noqa: E402
from tlfm_ros.ros.lifecycle_client import LifecycleClient  # noqa: E402
from tlfm_ros.ros.health_listener import values  # noqa: E402
from tlfm_ros.offline.sim import simulate  # noqa: E402

# the realtime hold is judged against the command timeout; both tests in the old order
pytestmark = [pytest.mark.graph, pytest.mark.realtime]
S = convert.NS_PER_S
#: the fraction of a second's periods in which the plant must hold a mixer's command: the
#: loop's own count; it is reached within seconds once the five processes have warmed up,
#: even at a load of 10 on 2 cores (measured 57-100 % in the first second, 89-100 % later)
HELD = 0.8
CONTROLLERS = ("reference", "slow_controller", "fast_controller", "mixer")


def write(tmp_path, p):
    path = tmp_path / f"{p['loop.mode']}.yaml"
    path.write_text(yaml.safe_dump(p.to_ros()))
    return path


def node_args(pfile, mode, *extra):
    sim = ["-p", "use_sim_time:=true"] if mode == "lockstep" else []
    # the plant and the mixer are managed nodes: started alone, they activate themselves
    return ["--ros-args", "--params-file", str(pfile), *sim, "-p", "autostart:=true", *extra]


def spin(probe, seconds):
    probe.spin_until(Future(), seconds)


def spin_until(probe, condition, timeout, procs_alive=()):
    deadline = time.monotonic() + timeout
    while not condition():
        for proc in procs_alive:
            assert proc.popen.poll() is None, proc.stderr()[-3000:]
        if time.monotonic() > deadline:
            return False
        spin(probe, 0.02)
    return True


def wait_built(probe, names, timeout=60.0):
    for name in names:
        assert probe.wait_for_node(name, timeout=timeout, topic_prefix="/tlfm"), name


def kill(proc):
    proc.snapshot_shm()  # its Fast DDS files, removed at teardown
    proc.send(signal.SIGKILL)
    proc.popen.wait(5)


def unheard(probe, mixer, reports) -> str:
    """What a restarted mixer that nobody hears looks like from outside: who publishes and
    reads the mixer's topics as the probe's graph sees them (discovery), the plant's own
    command count, and the mixer's threads (its stack dump on SIGUSR1, runtime.run)."""
    def who(info):
        return sorted(f"{i.node_namespace}/{i.node_name}" for i in info)
    graph = "; ".join(
        f"{topic}: publishers {who(probe.node.get_publishers_info_by_topic(topic))}, "
        f"subscribers {who(probe.node.get_subscriptions_info_by_topic(topic))}"
        for topic in (c.SLOW_TORQUE, c.FAST_TORQUE, c.MOTOR_VOLTAGE_STAMPED))
    commands = [r["plant: command"]["commands"] for r in reports[-3:] if "plant: command" in r]
    mixer.send(signal.SIGUSR1)
    time.sleep(0.5)
    return (f"graph seen by the probe: {graph}; the plant's command count in its last reports "
            f"{commands}; mixer: {mixer.stderr()[-4000:]}")


def log_stamps(proc, text):
    """System-time stamps (ns) of the log lines containing text."""
    return [int(float(re.search(r"\] \[(\d+\.\d+)\]", ln).group(1)) * 1e9)
            for ln in proc.stderr().splitlines() if text in ln]


def test_lockstep_slow_controller_killed_and_restarted(tmp_path, ros_env, procs, probe):
    duration = 2.0
    p = params.load()
    pfile = write(tmp_path, p)
    states = {}

    def on_state(msg):
        stamp = convert.stamp_ns(msg.header.stamp)
        states.setdefault(stamp, (list(msg.position), list(msg.velocity)))

    sub = probe.node.create_subscription(
        JointState, c.JOINT_STATES, on_state,
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    nodes = {n: procs.start_node(n, ros_env, *node_args(pfile, "lockstep")) for n in CONTROLLERS}
    wait_built(probe, CONTROLLERS)
    # step 0 goes out once the four controllers listen to the joint states, and the plant is
    # activated only once the probe's reader is matched to its writer: the plant's gate counts
    # listeners in the graph, which can show the probe before its reader is matched, and a
    # state 0 sent then never reaches the probe (the controllers get it again from the
    # plant's re-send, the probe does not: seen once in six runs on a loaded machine)
    args = node_args(pfile, "lockstep", "-p", f"duration:={duration}",
                     "-p", "wait_for:=reference,slow_controller,fast_controller,mixer")
    plant = procs.start_node("plant", ros_env, *[
        "autostart:=false" if a == "autostart:=true" else a for a in args])
    assert spin_until(probe, lambda: sub.get_publisher_count() > 0, 60, [plant]), plant.stderr()
    lifecycle = LifecycleClient(probe.node, f"{c.NS}/plant")
    assert spin_until(probe, lifecycle.ready, 30, [plant]), plant.stderr()
    for label in ("configure", "activate"):
        done = lifecycle.transition(label)
        assert probe.spin_until(done, 30) and done.result().success, (label, plant.stderr())
    newest = lambda: max(states, default=-1)  # noqa: E731
    assert spin_until(probe, lambda: newest() >= S, 60, [plant]), plant.stderr()[-3000:]

    kill(nodes["slow_controller"])
    t_kill = time.monotonic()
    spin(probe, 0.2)  # what was in flight
    held = newest()
    resent = f"no command for step {held // 1_000_000} after 1 s; re-sending state"
    assert spin_until(probe, lambda: resent in plant.stderr(), 10, [plant]), plant.stderr()[-2000:]
    spin(probe, 0.2)
    assert newest() == held, "the plant must not step without the slow torque"

    t_restart = time.monotonic()
    nodes["slow_controller"] = procs.start_node("slow_controller", ros_env,
                                                *node_args(pfile, "lockstep"))
    assert spin_until(probe, lambda: newest() > held, 30, [plant]), plant.stderr()[-3000:]
    resumed = time.monotonic() - t_restart
    assert spin_until(probe, lambda: plant.popen.poll() is not None, 120)  # keep reading
    assert plant.popen.returncode == 0, plant.stderr()[-3000:]
    steps = round(duration * p["loop.rate"])
    assert f"lockstep run of {steps} steps done" in plant.stderr()
    spin(probe, 0.2)
    resends = re.findall(r"resends=(\d+)", plant.stderr())
    print(f"\nlockstep: slow_controller killed at step {held // 1_000_000} "
          f"(t = {held / S:.3f} s); the plant held it {t_restart - t_kill:.1f} s and re-sent it "
          f"({resends[-1] if resends else '?'} re-sends in all); restarted node built and the "
          f"loop resumed {resumed:.1f} s after the restart")
    assert resumed < 15

    # the run is still the offline one, to the bit
    assert sorted(states) == [k * 1_000_000 for k in range(steps + 1)]
    offline = simulate(p, duration)
    theta = np.array([states[s][0] for s in sorted(states)])
    theta_dot = np.array([states[s][1] for s in sorted(states)])
    assert np.array_equal(theta, np.c_[offline["theta_1"], offline["theta_2"]])
    assert np.array_equal(theta_dot, np.c_[offline["theta_dot_1"], offline["theta_dot_2"]])
    for name in CONTROLLERS:
        assert "Traceback" not in nodes[name].stderr(), nodes[name].stderr()[-2000:]


def test_realtime_mixer_killed_zero_voltage_then_restarted(tmp_path, ros_env, procs, probe):
    p = params.load(loop__mode="realtime")
    motor = Motor.from_params(p)
    timeout = p["loop.command_timeout"]
    pfile = write(tmp_path, p)
    states, volts = [], set()

    def on_voltage(msg):
        volts.add(tuple(np.round(msg.effort, 9)))

    best_effort = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
    probe.node.create_subscription(JointState, c.JOINT_STATES, states.append, best_effort)
    probe.node.create_subscription(JointState, c.MOTOR_VOLTAGE_STAMPED, on_voltage, best_effort)
    reports = []   # the plant's own /diagnostics reports: {status name: values}, in order
    probe.node.create_subscription(
        DiagnosticArray, c.DIAGNOSTICS,
        lambda msg: reports.append({s.name: values(s) for s in msg.status
                                    if s.name in ("plant: loop", "plant: command")}) if any(
            s.name == "plant: loop" for s in msg.status) else None,
        qos.topic_qos(c.DIAGNOSTICS, "realtime"))

    def wait_commands_held(timeout=30.0):
        """Wait (bounded) for a report interval (1 s) in which the plant held a command in at
        least HELD of the periods it stepped, by its own counters (age_none: periods stepped
        at 0 V for want of a command). Returns the fraction of each interval seen."""
        first, seen = len(reports), []

        def held_enough():
            while len(reports) > first + len(seen) + 1:
                a, b = reports[first + len(seen)], reports[first + len(seen) + 1]
                periods = b["plant: loop"]["step"] - a["plant: loop"]["step"]
                zero = b["plant: loop"]["age_none"] - a["plant: loop"]["age_none"]
                commands = b["plant: command"]["commands"] - a["plant: command"]["commands"]
                seen.append((1 - zero / max(periods, 1), periods, commands))
            return bool(seen) and seen[-1][0] >= HELD and seen[-1][2] > 0

        assert spin_until(probe, held_enough, timeout, [plant]), f"(held, periods, commands) " \
            f"per second: {seen}; plant: {plant.stderr()[-1500:]}"
        return seen

    def show(seen):
        return ", ".join(f"{h:.0%} of {p:.0f} ({n:.0f} commands)" for h, p, n in seen)
    nodes = {n: procs.start_node(n, ros_env, *node_args(pfile, "realtime")) for n in CONTROLLERS}
    plant = procs.start_node("plant", ros_env, *node_args(pfile, "realtime"))
    wait_built(probe, CONTROLLERS + ("plant",))

    def implied(msgs):
        stamps = np.array([convert.stamp_ns(m.header.stamp) for m in msgs])
        v = np.array([(np.array(m.effort) + motor.emf * np.array(m.velocity)) / motor.gain
                      for m in msgs])
        return stamps, v

    def commands_applied():
        """The newest samples hold a non-zero voltage (a mixer's command)."""
        if len(states) < 100:
            return False
        _, v = implied(states[-50:])
        return np.mean(np.any(np.abs(v) > 1e-9, axis=1)) > 0.9

    assert spin_until(probe, commands_applied, 60, [plant]), plant.stderr()[-3000:]
    started = wait_commands_held()   # the loop runs on the mixer's voltage

    wait_commands_held()   # right before the kill too: its last command is a recent one
    t_healthy = probe.node.get_clock().now().nanoseconds
    kill(nodes["mixer"])
    t_kill = probe.node.get_clock().now().nanoseconds
    # read on until samples 0.3 s past the kill (the probe may lag behind the 1 kHz stream)
    assert spin_until(probe, lambda: convert.stamp_ns(states[-1].header.stamp) > t_kill + 0.3 * S,
                      10, [plant])
    # From the plant's own samples: the dead mixer's last command is held from the first
    # sample that shows it until the timeout, then the voltage is zero for good.
    stamps, v = implied(states)
    zero = np.all(np.abs(v) < 1e-12, axis=1)
    first_zero = np.flatnonzero(~zero)[-1] + 1
    # the zero run began after the second the plant last reported running on the mixer's
    # commands (a report comes up to 1 s after its second; on a loop starved by a loaded
    # machine the mixer's last command may come a few 100 ms before the kill: printed)
    assert first_zero < len(states) and stamps[first_zero] > t_healthy - 1.1 * S, \
        "zero voltage from a timeout after the kill on"
    held = first_zero - 1
    while held > 0 and np.allclose(v[held - 1], v[first_zero - 1], rtol=0, atol=1e-9):
        held -= 1
    t_last = stamps[held]
    # What the probe received brackets each change: the last command began after the sample
    # before ``held`` and the zero after the sample before ``first_zero`` (a best-effort probe
    # that lagged drops samples: once a 1 s gap at the kill made a 50 ms hold read 1.003 s).
    # The command timeout must lie in the bracket, within the tolerances.
    shortest = (stamps[first_zero - 1] - t_last) / S
    longest = (stamps[first_zero] - stamps[max(held - 1, 0)]) / S
    print(f"\nrealtime: the dead mixer's last command was applied {(t_kill - t_last) / 1e6:.0f} ms "
          f"before the kill returned; held {shortest * 1e3:.1f} to {longest * 1e3:.1f} ms by the "
          f"probe's samples")
    assert shortest < timeout + 0.03 and longest > timeout - 0.01, (shortest, longest)
    warning = f"no valid command for {timeout:g} s: zero voltage"
    # the plant says a change of the command state at most once a second, and keeps what it
    # said: so its newest such line must be this warning, said at once or within the second
    # after the last such line (on a starved loop the warning may predate the last command:
    # the commands' brief return within that second is not said, so neither is their end)
    def says_zero():
        said = log_stamps(plant, warning), log_stamps(plant, "commands resumed")
        return said[0] and max(said[0]) > max(said[1], default=0)

    assert spin_until(probe, says_zero, 3), plant.stderr()[-2000:]

    states.clear()
    volts.clear()
    t_restart = time.monotonic()
    nodes["mixer"] = procs.start_node("mixer", ros_env, *node_args(pfile, "realtime"))
    assert spin_until(probe, commands_applied, 30, [plant]), (
        f"probe heard {len(volts)} voltages; {unheard(probe, nodes['mixer'], reports)}; "
        f"plant: {plant.stderr()[-1500:]}")
    resumed = time.monotonic() - t_restart
    # compare from when the probe, too, hears the new mixer (its discovery may come later)
    assert spin_until(probe, lambda: volts, 10), "the probe never heard the new mixer"
    t_heard = probe.node.get_clock().now().nanoseconds
    assert spin_until(probe, lambda: convert.stamp_ns(states[-1].header.stamp) > t_heard + S, 10)
    restarted = wait_commands_held()   # the new mixer's commands are applied again
    # what the best-effort probe received, for the record only (see the module docstring)
    stamps, v = implied(states)
    late = v[stamps > t_heard + 20_000_000]
    heard = np.mean([tuple(np.round(x, 9)) in volts for x in late]) if len(late) else 0.0
    print(f"\nrealtime: the plant held a command in {show(started)} periods per second after "
          f"the start; mixer SIGKILLed; zero voltage {shortest * 1e3:.1f}-{longest * 1e3:.1f} ms "
          f"after its last command was applied (command_timeout {timeout * 1e3:g} ms); new "
          f"mixer's commands "
          f"applied {resumed:.1f} s after its start, then held in {show(restarted)} periods per "
          f"second; of the {len(late)} samples the probe received since, {heard:.1%} hold a "
          f"voltage it also received from the new mixer")
    t_restart_ns = t_heard - round((time.monotonic() - t_restart) * S)
    assert spin_until(probe, lambda: [t for t in log_stamps(plant, "commands resumed")
                                      if t > t_restart_ns], 3), plant.stderr()[-2000:]
    assert plant.popen.poll() is None and "Traceback" not in plant.stderr()
    assert plant.stderr().count("realtime at") == 1, "the same plant process throughout"
