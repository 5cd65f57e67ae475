"""Listen to /diagnostics: the newest status of every node, for `tlfm up`'s closing line and
the benchmarks (which read the loop's health here, not from log text)."""
from __future__ import annotations

import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from tlfm_ros import contract
from tlfm_ros.ros import qos


def values(status) -> dict:
    """A DiagnosticStatus's key/values, numbers as floats."""
    out = {}
    for kv in status.values:
        try:
            out[kv.key] = float(kv.value)
        except ValueError:
            out[kv.key] = kv.value
    return out


class HealthListener(Node):
    """Keeps the newest status per name ("plant: loop", …) and every status seen; with a
    ``graph_namespace`` ("/rig2"), only those of the nodes in it (/diagnostics is shared by
    every graph of a domain)."""

    def __init__(self, name: str = "tlfm_health", graph_namespace: str | None = None, **kwargs):
        super().__init__(name, **kwargs)
        self.prefix = graph_namespace.rstrip("/") + "/" if graph_namespace else None
        self.latest: dict[str, dict] = {}
        self.levels: dict[str, int] = {}
        self.messages: dict[str, str] = {}
        self.history: list[tuple[str, float, int, dict]] = []  # name, arrival, stamp ns, values
        self.lock = threading.Lock()
        self.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self.on_diagnostics,
                                 qos.topic_qos(contract.DIAGNOSTICS, "realtime"))

    def on_diagnostics(self, msg) -> None:
        arrival = time.monotonic()
        stamp = msg.header.stamp.sec * contract.NS_PER_S + msg.header.stamp.nanosec
        with self.lock:
            for status in msg.status:
                v = values(status)
                if self.prefix and not str(v.get("node", "")).startswith(self.prefix):
                    continue
                self.latest[status.name] = v
                self.levels[status.name] = int.from_bytes(status.level, "little") \
                    if isinstance(status.level, bytes) else int(status.level)
                self.messages[status.name] = status.message
                self.history.append((status.name, arrival, stamp, v))

    def snapshot(self) -> dict[str, dict]:
        with self.lock:
            return {k: dict(v) for k, v in self.latest.items()}

    def reports(self, name: str) -> list[dict]:
        """Every status of ``name`` received, oldest first, its values plus 't_mono' (arrival,
        monotonic s) and 't_ros' (the report's stamp, s)."""
        with self.lock:
            return [{**v, "t_mono": arrival, "t_ros": stamp / contract.NS_PER_S}
                    for n, arrival, stamp, v in self.history if n == name]


class Background:
    """A HealthListener spinning in a thread on a context of its own (start/stop)."""

    def __init__(self, args=None, graph_namespace: str | None = None):
        self.context = rclpy.Context()
        rclpy.init(args=args, context=self.context)
        self.node = HealthListener(context=self.context, graph_namespace=graph_namespace)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.2)
            except Exception:  # the context was shut down under the spin
                break

    def stop(self) -> dict[str, dict]:
        """Stop listening; returns the newest status per name."""
        latest = self.node.snapshot()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        return latest


class QuietMixerWarning:
    """Warns (once per quiet spell, from a thread of its own) when the mixer has reported
    answering no state for ``quiet_s``: nothing closes the loop (no states from a plant or
    driver, or a controller waiting for an input nobody publishes)."""

    def __init__(self, snapshot, warn, quiet_s: float = 10.0, every_s: float = 1.0):
        self.snapshot, self.warn, self.quiet_s, self.every_s = snapshot, warn, quiet_s, every_s
        self.quiet_since = None
        self.warned = False
        self.stopped = threading.Event()
        self.thread = threading.Thread(target=self._watch, daemon=True)
        self.thread.start()

    def check(self, now: float) -> None:
        mixer = self.snapshot().get("mixer: loop")
        if mixer is None:
            return
        if mixer.get("steps_per_s", 0) > 0:
            self.quiet_since, self.warned = None, False
            return
        self.quiet_since = now if self.quiet_since is None else self.quiet_since
        if not self.warned and now - self.quiet_since >= self.quiet_s:
            self.warned = True
            self.warn(f"warning: the mixer has answered no state for {self.quiet_s:g} s: "
                      "nothing closes the loop (is the plant or driver publishing joint states? "
                      "are the controllers getting every input they need?)")

    def _watch(self) -> None:
        while not self.stopped.wait(self.every_s):
            self.check(time.monotonic())

    def stop(self) -> None:
        self.stopped.set()
        self.thread.join(timeout=2.0)


def summary_line(mode: str, latest: dict[str, dict], composed: bool = False) -> str:
    """One line: the loop's rate, fresh fraction and latency (the plant's final report), and
    each node's CPU per step: its process's (every thread: rclpy, DDS, the node), or, with
    all nodes in one process (``composed``), the thread CPU time of its own callbacks."""
    plant = latest.get("plant: loop", {})
    parts = [f"tlfm up: {mode}"]
    if "run_steps" in plant:
        parts.append(f"{int(plant['run_steps'])} steps at {plant.get('run_rate_hz', 0):.1f} Hz")
    if "run_fresh_fraction" in plant:
        parts.append(f"fresh {100 * plant['run_fresh_fraction']:.1f} %")
    if "run_latency_p50_ms" in plant:
        parts.append(f"command latency p50 {plant['run_latency_p50_ms']:.2f} / p99 "
                     f"{plant['run_latency_p99_ms']:.2f} / max {plant['run_latency_max_ms']:.1f} ms")
    if not plant and latest:   # the run's mean: the final report's own window may hold no step
        mixer = latest.get("mixer: loop", {})
        parts.append(f"no plant (a driver in its place?): mixer answering "
                     f"{mixer.get('run_steps_per_s', 0):.0f} states/s")
    # loop steps per second: the plant's, else the mixer's commands (a driver in the plant's place)
    rate = plant.get("rate_hz") or latest.get("mixer: loop", {}).get("steps_per_s")
    key = "callback_cpu_load" if composed else "cpu_load"
    cpu = [f"{name.split(':')[0]} {1e6 * v[key] / rate:.0f}"
           for name, v in sorted(latest.items()) if key in v and rate]
    if cpu:
        parts.append(("callback CPU per loop step (µs, one process): " if composed
                      else "CPU per loop step (µs): ") + ", ".join(cpu))
    if len(parts) == 1:
        parts.append("no health report received")
    return "; ".join(parts)
