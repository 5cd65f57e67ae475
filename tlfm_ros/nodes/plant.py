"""plant: the emulated Quanser rig — integrates the arm and publishes what its sensors see.

A managed node (:mod:`tlfm_ros.ros.managed`): configure starts publishing the arm's state
(from the configured initial state), activate applies the commands, deactivate goes back to
0 V with the state still published, cleanup stops publishing and puts the arm back to its
initial state, shutdown gives 0 V and ends the process. Sensors (encoders, filtered velocity,
strain gauges) follow the config's profile. The amplifier applies at most its rails (and its
current limit) whatever arrives; commands beyond them are counted. The watchdog (deflection,
joint limits) and a fault (an integration that was not finite: the state is held) latch 0 V
until ~/reset_watchdog (std_srvs/Trigger).

realtime: a wall-clock timer at ``loop.rate`` steps the arm with the latest voltage held
(zero after ``loop.command_timeout``), like the hardware: a late tick integrates every period
that has passed, so the arm keeps real time; loop health goes to /diagnostics.
lockstep: the plant publishes /clock and state k, and steps only when the voltage computed
from state k arrives (matched by stamp on /tlfm/motor_voltage_stamped); on
``loop.lockstep_timeout`` it re-sends state k and says so.
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from tlfm_ros.model import scenario
from tlfm_ros.control.controllers import reads
from tlfm_ros.graph.lockstep import Resender, StartGate, parse_nodes
from tlfm_ros.graph.loop_health import LoopHealth
from tlfm_ros.model.plant import Plant
from tlfm_ros.model.sensors import Sensors
from tlfm_ros import contract as c
from tlfm_ros.ros.managed import ManagedNode
from tlfm_ros.ros import convert, qos
from tlfm_ros.ros.rig_io import SafetyLatch, VoltageInput
from tlfm_ros.ros.runtime import run


START_SETTLE_S = 0.5  # s after the expected subscribers appear before step 0 goes out
MAX_CATCH_UP = 20     # realtime: periods one late tick integrates at most
FINISH_LINGER_S = 0.3  # s the plant keeps spinning after the last step


class PlantNode(ManagedNode):
    """Publishes joint states, tip deflections and (simulation only) the modal state."""

    live = ("safety.",)
    hardware_id = "emulated"

    def __init__(self):
        super().__init__("plant", extra={
            "duration": (0.0, "s to run (steps of the loop period), 0: until stopped"),
            "wait_for": ("", "nodes that must listen before step 0 (realtime: before the clock "
                             "starts), comma-separated")})
        p = self.params
        self.plant = Plant(p)
        self.plant.arm.step(self.plant.x, np.zeros(2), p.dt)  # load the compiled RK4 now
        self.sensors = Sensors(p, self.plant.arm)
        self.safety = SafetyLatch(self, on_fault_cleared=self.plant.at_rest)
        self.disturbance = scenario.disturbance(p)
        self.dt_ns = c.period_ns(p.dt)
        self.duration_steps = round(self.extra["duration"] * p["loop.rate"])
        self.modes = tuple(c.mode_names(self.plant.arm.n))
        self.pub_joint = self.create_publisher(JointState, c.JOINT_STATES, self.qos_pub)
        self.pub_tip = self.lazy_publisher(JointState, c.TIP_DEFLECTION, self.qos_pub)
        self.pub_modal = self.lazy_publisher(JointState, c.MODAL_STATE, self.qos_pub)
        # every n-th state again for viewers, off the loop's topics (docs/interfaces.md)
        self.display_every, pubs = self.display_publishers()
        self.pub_display = dict(zip(("joint", "tip", "modal"), pubs))
        self.command = VoltageInput(self, self.on_command)
        self.on_stamped_voltage = self.command.on_message
        self.applied_peak = np.zeros(2)   # V, the largest |applied voltage| since the last report
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.finishing = False
        self.restart()
        self.gate = StartGate(parse_nodes(self.extra["wait_for"]), self.mode,
                              p["observer.enabled"], START_SETTLE_S, reads(p))
        if self.mode == "lockstep":
            self.pub_clock = self.create_publisher(ClockMsg, c.CLOCK,
                                                   qos.topic_qos(c.CLOCK, self.mode))
            self.resender = Resender(p["loop.lockstep_timeout"])
            self.create_timer(0.1, self.check_lockstep, clock=self.wall)
        else:
            self.create_timer(p.dt, self.tick, clock=self.wall)
        self.start_reporting()
        self.get_logger().info(
            f"{self.mode} at {p['loop.rate']:g} Hz, {self.plant.arm.n} modes/link; "
            f"{self.full_name(c.MODAL_STATE)} is simulation-only; {self.state}")

    def restart(self) -> None:
        """The arm at its configured initial state, step 0 (a new run)."""
        self.plant.reset()
        self.sensors.reset(self.plant)
        self.k = 0
        self.voltage = np.zeros(2)
        self.health = LoopHealth(self.params.dt)   # the run's counts, from its start
        self.started = False
        self.t_start = time.monotonic()
        self.sample()

    # --- lifecycle --------------------------------------------------------------------------
    def enter(self, state: str, previous: str) -> None:
        if state == "inactive" and previous == "unconfigured":
            self.restart()
        elif state == "unconfigured":
            self.restart()
        if state != "active":
            self.voltage = np.zeros(2)   # effective at once: the next period is stepped at 0 V

    def apply_params(self, new, changed) -> None:
        self.safety.configure(new)

    # --- publishing ------------------------------------------------------------------------
    def stamp(self) -> int:
        return self.k * self.dt_ns if self.mode == "lockstep" else self.get_clock().now().nanoseconds

    def sample(self) -> None:
        """Read the sensors once for state k and build its messages (re-sent as they are)."""
        pl = self.plant
        stamp = self.stamp()
        meas = self.sensors.measure(pl)
        self.safety.check(meas["theta"], meas["tip"])
        effort = pl.motor.torque(self.voltage, pl.theta_dot)
        self.msgs = (
            convert.clock_msg(stamp) if self.mode == "lockstep" else None,
            convert.joint_state_msg(stamp, self.joints, meas["theta"], meas["theta_dot"], effort),
        )
        # Outputs only recorders or the fast controller read are built when first published to
        # a listener (a message build + serialisation each at 1 kHz saved while nobody listens).
        self.lazy = {
            "tip": lambda: convert.joint_state_msg(stamp, c.GAUGES, meas["tip"]),
            "modal": lambda d=pl.delta.copy(), dd=pl.delta_dot.copy():
                convert.joint_state_msg(stamp, self.modes, d, dd),
        }
        self.sample_stamp = stamp

    def _publish_lazy(self, key, pub) -> None:
        if self.listened(pub):
            built = self.lazy[key]
            if callable(built):
                built = self.lazy[key] = built()
            pub.publish(built)

    def publish_state(self) -> None:
        """Publish state k (and /clock in lockstep), all with one stamp."""
        clock, joint = self.msgs
        if clock is not None:
            self.pub_clock.publish(clock)
        self.pub_joint.publish(joint)
        self._publish_lazy("tip", self.pub_tip)
        self._publish_lazy("modal", self.pub_modal)
        if self.k % self.display_every == 0:
            if self.listened(self.pub_display["joint"]):
                self.pub_display["joint"].publish(joint)
            self._publish_lazy("tip", self.pub_display["tip"])
            self._publish_lazy("modal", self.pub_display["modal"])
        self.health.published(self.sample_stamp, self.k)

    def advance(self, voltage) -> None:
        """Hold ``voltage`` over one period (zero unless active and nothing is latched), then
        sample; a latched fault holds the state."""
        volts = self.safety.gate(voltage) if self.active else np.zeros(2)
        if self.safety.fault is None:
            self.plant.step(volts, scenario.torque_at(self.disturbance, self.k))
            if self.plant.fault is not None:
                self.safety.latch_fault(self.plant.fault)
                self.plant.fault = None
                volts = np.zeros(2)
            else:
                volts = self.plant.applied
        self.voltage = volts
        self.applied_peak = np.maximum(self.applied_peak, np.abs(volts))
        self.k += 1
        self.load.step()
        self.sample()

    # --- lockstep ---------------------------------------------------------------------------
    def on_command(self, stamp, volts) -> None:
        self.health.command(stamp)
        if self.mode == "realtime" or stamp != self.k * self.dt_ns or self.finishing:
            return
        if not (self.active and self.started):
            return
        self.advance(volts)
        if self.finished():
            return
        self.publish_state()
        self.resender.sent(time.monotonic())

    def finished(self) -> bool:
        """After the configured duration (realtime: from the plant's clock start, whether
        commands come or not): stop stepping, linger, then complete ``done``."""
        if not self.duration_steps or self.k <= self.duration_steps or self.finishing:
            return self.finishing
        self.get_logger().info(f"{self.mode} run of {self.k - 1} steps done")
        self.finishing = True
        self.report()   # the run's totals, for `tlfm up`'s closing line and the benchmarks
        # Linger so that reliable retransmissions of the last state reach every reader.
        self.create_timer(FINISH_LINGER_S, lambda: self.done.done() or self.done.set_result(True),
                          clock=self.wall)
        return True

    def gate_open(self, now: float) -> bool:
        """True once the nodes named in ``wait_for`` all listen (else says what step 0 waits
        for, at most every 5 s)."""
        subscribers, publishers = self.count_in_graph, lambda t: self.count_in_graph(t, True)
        if self.gate.open(now, subscribers, publishers):
            return True
        missing = self.gate.missing(subscribers, publishers,
                                    lambda t: self.resolve_topic_name(c.relative(t)))
        if missing:
            self.get_logger().info("step 0 waits for " + ", ".join(missing),
                                   throttle_duration_sec=5.0)
        return False

    def start_when_ready(self) -> None:
        """Lockstep start: state 0 once active and the nodes named in ``wait_for`` all listen."""
        if not (self.active and self.gate_open(time.monotonic())):
            return
        self.started = True
        self.publish_state()
        self.resender.sent(time.monotonic())

    def check_lockstep(self) -> None:
        if not self.started:
            return self.start_when_ready()
        now = time.monotonic()
        if self.finishing or not self.active or not self.resender.due(now):
            return
        text = (f"no command for step {self.k} after {self.resender.timeout_s:g} s; "
                f"re-sending state")
        if self.resender.resend(self.k, now):  # the first re-send of each step always says so
            self.get_logger().warning(text)
        else:
            self.get_logger().warning(text + " (again)", throttle_duration_sec=5.0)
        self.health.resends = self.resender.count
        self.publish_state()

    # --- realtime ---------------------------------------------------------------------------
    def tick(self) -> None:
        if self.finishing or self.state in ("unconfigured", "finalized"):
            return
        now = time.monotonic()
        if not self.started:   # the clock starts once wait_for's nodes listen (a recorder)
            if not self.gate_open(now):
                return
            self.started, self.t_start = True, now
            self.health.begin()
        held = self.command.held(now)
        # The arm moves in real time whatever the timer does: a late tick integrates every
        # period that has passed (the held voltage over each), then the newest state goes out.
        due = int((now - self.t_start) / self.params.dt) + 1 - self.k
        for _ in range(min(max(due, 1), MAX_CATCH_UP)):
            self.health.tick(applied=held is not None and self.active)
            self.advance(np.zeros(2) if held is None else held)
            if self.finished():
                return
        self.health.late_ticks += due > 1
        if due > MAX_CATCH_UP:   # far behind (a stall): the schedule restarts from now
            self.t_start += (due - MAX_CATCH_UP) * self.params.dt
        self.publish_state()

    # --- health -----------------------------------------------------------------------------
    def status(self):
        level, message, values = super().status()
        values.update(self.health.snapshot())
        values.update({f"run_{k}": v for k, v in self.health.summary().items()})
        fresh = values.get("fresh_fraction")
        if level == "OK" and fresh is not None and fresh < self.params["loop.fresh_warn"]:
            return "WARN", (f"{fresh:.0%} of cycles fresh (below "
                            f"{self.params['loop.fresh_warn']:.0%})"), values
        return level, message, values

    def statuses(self):
        task, level, message, values = self.command.status()
        values["applied_peak_v"] = ", ".join(f"{v:.6g}" for v in self.applied_peak)
        self.applied_peak = np.zeros(2)
        return super().statuses() + [(task, level, message, values)] + self.safety.statuses()

    def destroy_node(self):
        if not hasattr(self, "health"):   # construction failed (a bad parameter file)
            return super().destroy_node()
        summary = self.health.summary()
        summary["rejected"] = self.rejected
        self.get_logger().info("summary: " + " ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in summary.items()))
        return super().destroy_node()


def main(args=None):
    return run(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
