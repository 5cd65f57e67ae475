"""Helpers for graph tests: an isolated ROS environment, node processes, a topic probe.

Also a script of throwaway test nodes: `python test/rosgraph.py NODE [--ros-args ...]`, and
`python test/rosgraph.py launch [--timeout S] [--duration S] [--until-exit NAME_I] NODE ...`
to drive the launcher (child i of NODE is named NODE_i).
"""
import argparse
import ast
import faulthandler
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tlfm_ros.tools import launcher

REPO = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
# The in-test probe reads these from this process's environment.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

try:
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    from tlfm_ros.ros import convert, runtime

    ROS_IMPORT_ERROR = None
except ImportError as err:  # the module still loads, so conftest can skip graph tests
    ROS_IMPORT_ERROR = err
    Node = object

TOPIC = "/rosgraph/joint_states"
NAMES = ["joint_1", "joint_2"]


#: the ROS domain IDs the tests use (1 … 232 are valid with Fast DDS's default ports on Linux)
DOMAINS = range(1, 233)


def fresh_domains(count: int = 1) -> list[int]:
    """``count`` consecutive domain IDs, at random in this pytest worker's share of DOMAINS:
    graphs of two pytest-xdist workers that run at once never meet."""
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw"))
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    width = len(DOMAINS) // workers
    first = DOMAINS[0] + worker * width
    start = random.randint(first, first + width - count)
    return list(range(start, start + count))


def make_env(domain_id=None):
    """Environment for ROS child processes: loopback discovery, a fresh domain, this repo."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id or fresh_domains()[0])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return env


def literal_assignment(tree, name):
    """The literal value assigned to a module-level name in a parsed Python file."""
    for stmt in tree.body:
        if isinstance(stmt, ast.Assign) and getattr(stmt.targets[0], "id", None) == name:
            return ast.literal_eval(stmt.value)
    raise AssertionError(f"no literal {name} = ... found")


def setup_nodes():
    """The NODES list of setup.py (the node executables), read without running setup.py."""
    return literal_assignment(ast.parse((REPO / "setup.py").read_text()), "NODES")


def node_argv(name, *args):
    """Command that runs test node `name` of this file."""
    return [PYTHON, str(Path(__file__).resolve()), name, *args]


class Proc:
    """A started process in its own session; stdout and stderr go to files."""

    def __init__(self, argv, env, logdir):
        self.argv = argv
        fd, self._out = tempfile.mkstemp(prefix="out-", dir=logdir)
        os.close(fd)
        fd, self._err = tempfile.mkstemp(prefix="err-", dir=logdir)
        os.close(fd)
        with open(self._out, "w") as out, open(self._err, "w") as err:
            self.popen = subprocess.Popen(
                argv, env=env, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        self.pid = self.popen.pid
        self.shm = set()  # Fast DDS files seen in use by it, removed by Processes.stop_all

    def snapshot_shm(self):
        self.shm |= dds_shm_files(self.pid)

    def stdout(self):
        return Path(self._out).read_text()

    def stderr(self):
        return Path(self._err).read_text()

    def wait_for_output(self, text, timeout=10.0, count=1):
        """Wait until stdout holds `text` count times; False if the process ended first."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.snapshot_shm()
            if self.stdout().count(text) >= count:
                return True
            if self.popen.poll() is not None:
                return self.stdout().count(text) >= count
            time.sleep(0.05)
        return False

    def send(self, signum):
        try:
            os.killpg(self.pid, signum)
        except ProcessLookupError:
            pass

    def stop(self, signum=signal.SIGINT, timeout=5.0):
        """Send signum, wait; SIGKILL after timeout. Returns the exit code."""
        self.interrupt(signum)
        return self.reap(timeout)

    def interrupt(self, signum=signal.SIGINT):
        """Send ``signum`` if it is still running, its Fast DDS files noted first (removed at
        teardown)."""
        if self.popen.poll() is None:
            self.snapshot_shm()
            self.send(signum)

    def reap(self, timeout):
        """Wait for the exit (SIGKILL after timeout s), then SIGKILL what it left in its group;
        the exit code."""
        try:
            self.popen.wait(max(0.0, timeout))
        except subprocess.TimeoutExpired:
            self.send(signal.SIGKILL)
            self.popen.wait()
        self.send(signal.SIGKILL)  # anything it left in its group
        return self.popen.returncode


def stop_together(procs, signum=signal.SIGINT, timeout=10.0) -> list[int]:
    """Send ``signum`` to every process at once, then wait for each (their stops overlap);
    returns their exit codes (SIGKILL for those still running after ``timeout``)."""
    for proc in procs:
        proc.interrupt(signum)
    deadline = time.monotonic() + timeout
    return [proc.reap(deadline - time.monotonic()) for proc in procs]


class Processes:
    """Starts processes for a test and, as its finaliser, stops every one of them by PID."""

    def __init__(self, logdir):
        self._logdir = logdir
        self.started = []

    def start(self, argv, env):
        proc = Proc(argv, env, self._logdir)
        self.started.append(proc)
        return proc

    def start_node(self, name, env, *ros_args):
        """Run tlfm_ros.nodes.<name> (its main()) with this Python."""
        return self.start(launcher.node_argv(name, ros_args), env)

    def stop_all(self, together=False):
        """Stop every process, then remove the Fast DDS files they left that nobody uses.

        together: SIGINT to all first, so their stops (≈1.5 s each) overlap; those still
        running 3 s later get SIGKILL."""
        if together:
            stop_together(self.started, timeout=3.0)
        else:
            for proc in self.started:
                proc.stop(timeout=3.0)
        launcher.remove_stale_shm(set().union(*(proc.shm for proc in self.started)))


class Probe:
    """An in-test rclpy node on its own context in the domain of `env` (a context manager)."""

    def __init__(self, env):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = rclpy.create_node("rosgraph_probe", context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def spin_until(self, future, timeout):
        """Spin in slices (this EventsExecutor needs a timeout) until future is done or timeout."""
        deadline = time.monotonic() + timeout
        while not future.done() and (left := deadline - time.monotonic()) > 0:
            self.executor.spin_until_future_complete(future, timeout_sec=min(left, 0.5))
        return future.done()

    def wait_for_topic(self, topic, timeout=10.0):
        """True once some process publishes or subscribes topic."""
        topics = self.node.get_topic_names_and_types
        return self._wait_for(lambda: topic in dict(topics()), timeout)

    def wait_for_node(self, name, timeout=10.0, topic_prefix=None):
        """True once a node called name (in any namespace: the tlfm nodes are in /tlfm) is in
        the graph; with topic_prefix, once it also publishes or subscribes a topic under that
        prefix (i.e. it finished building)."""
        def ready():
            namespaces = [ns for n, ns in self.node.get_node_names_and_namespaces() if n == name]
            if not namespaces:
                return False
            if topic_prefix is None:
                return True
            endpoints = self.node.get_publisher_names_and_types_by_node(name, namespaces[0])
            endpoints += self.node.get_subscriber_names_and_types_by_node(name, namespaces[0])
            return any(topic.startswith(topic_prefix) for topic, _ in endpoints)

        return self._wait_for(ready, timeout)

    def _wait_for(self, condition, timeout):
        found = Future()

        def check():
            if not found.done() and condition():
                found.set_result(True)

        timer = self.node.create_timer(0.05, check)
        try:
            return self.spin_until(found, timeout)
        finally:
            self.node.destroy_timer(timer)

    def collect(self, msg_type, topic, n, timeout=10.0, qos=10):
        """The first n messages on topic (fewer if timeout passes first)."""
        got = []
        enough = Future()

        def on_message(msg):
            got.append(msg)
            if len(got) >= n and not enough.done():
                enough.set_result(True)

        sub = self.node.create_subscription(msg_type, topic, on_message, qos)
        try:
            self.spin_until(enough, timeout)
        finally:
            self.node.destroy_subscription(sub)
        return got[:n]


def reference_points(previews):
    """(t (s), yd (n, 2) rad) of every point of reference previews (JointTrajectory
    messages), sorted by time: point i of a message is at its stamp + time_from_start."""
    stamps = [(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
               + p.time_from_start.sec * 10**9 + p.time_from_start.nanosec, p.positions)
              for m in previews for p in m.points]
    stamps.sort(key=lambda point: point[0])
    return (np.array([ns for ns, _ in stamps]) / 1e9,
            np.array([list(pos) for _, pos in stamps]).reshape(-1, 2))


def tracking_error(states, previews, t_from, t_to):
    """(rms, peak) per joint (rad) of joint states against the reference over [t_from, t_to]
    (s, stamps), and how many states that window held."""
    t_ref, yd = reference_points(previews)
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in states])
    theta = np.array([list(m.position) for m in states]).reshape(-1, 2)
    window = (t >= t_from) & (t <= t_to)
    error = theta[window] - np.c_[np.interp(t[window], t_ref, yd[:, 0]),
                                  np.interp(t[window], t_ref, yd[:, 1])]
    return np.sqrt(np.mean(error ** 2, axis=0)), np.abs(error).max(axis=0), int(window.sum())


def dds_shm_files(pid):
    """/dev/shm Fast DDS files that process pid maps or holds open (independent of launcher)."""
    try:
        maps = Path(f"/proc/{pid}/maps").read_text().splitlines()
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except (FileNotFoundError, ProcessLookupError):
        return set()
    paths = [line.split(None, 5)[-1] for line in maps]
    for fd in fds:
        try:
            paths.append(os.readlink(fd))
        except OSError:  # closed meanwhile
            pass
    prefixes = ("/dev/shm/fastdds_", "/dev/shm/fastrtps_")
    return {p for p in paths if p.startswith(prefixes)}


def pid_alive(pid):
    """True if pid still exists (zombies count: they were not reaped)."""
    return Path(f"/proc/{pid}").exists()


# ---- throwaway test nodes, run in child processes by the tests ----------------------------


class Ticker(Node):
    """Counts a timer at `rate` Hz; completes `done` after `duration` s when duration > 0.

    build_delay (s) stands for a node that takes long to build (prints "building" first).
    """

    def __init__(self, context=None):
        super().__init__(
            "ticker", context=context, automatically_declare_parameters_from_overrides=True
        )
        runtime.declare_defaults(self, {"rate": 1000.0, "duration": 0.0, "build_delay": 0.0})
        rate = self.get_parameter("rate").value
        if rate <= 0:
            raise ValueError(f"rate must be positive, got {rate}")
        self.duration = self.get_parameter("duration").value
        self.count = 0
        self.started = None
        self.elapsed = None
        self.done = Future()
        if self.get_parameter("build_delay").value > 0:
            print("building", flush=True)
            time.sleep(self.get_parameter("build_delay").value)
        self.create_timer(1.0 / rate, self.tick)
        print("ready", flush=True)

    def tick(self):
        now = time.monotonic()
        if self.started is None:
            self.started = now
            return
        self.count += 1
        if self.duration > 0 and now - self.started >= self.duration and not self.done.done():
            self.elapsed = now - self.started
            self.done.set_result(None)


class Talker(Node):
    """Publishes JointState on TOPIC at 100 Hz."""

    def __init__(self):
        super().__init__("talker")
        self.pub = self.create_publisher(JointState, TOPIC, 10)
        self.k = 0
        self.create_timer(0.01, self.tick)
        print("ready", flush=True)

    def tick(self):
        self.k += 1
        msg = convert.joint_state_msg(self.k * 10_000_000, NAMES, [self.k, -self.k])
        self.pub.publish(msg)


class Listener(Node):
    """Counts JointState on TOPIC; completes `done` after `count` messages when count > 0."""

    def __init__(self):
        super().__init__("listener", automatically_declare_parameters_from_overrides=True)
        runtime.declare_defaults(self, {"count": 0})
        self.count = self.get_parameter("count").value
        self.got = 0
        self.done = Future()
        self.create_subscription(JointState, TOPIC, self.on_message, 10)
        print("ready", flush=True)

    def on_message(self, msg):
        self.got += 1
        if self.got == self.count:
            print(f"listener got {self.got}", flush=True)
            self.done.set_result(None)


class HangsInTeardown(Talker):
    """A Talker whose destroy_node never returns, as rclpy's or Fast DDS's teardown rarely
    does; its bag-like ``close`` says when it runs."""

    def close(self):
        print("closed", flush=True)

    def destroy_node(self):
        time.sleep(120)


class StuckInCallback(HangsInTeardown):
    """A Talker whose callback, once it has published a while, never returns (a main thread
    stuck in a callback, or in rclpy's C++ with the GIL released): Python's handler of a
    signal then never gets the spin to its end."""

    def tick(self):
        super().tick()
        if self.k == 20:
            print("stuck", flush=True)
            time.sleep(120)   # a signal interrupts it, its handler runs, the sleep goes on


def brief():
    """A Ticker that completes `done` (so its process exits 0) after 1 s."""
    node = Ticker()
    node.duration = 1.0
    return node


def stubborn():
    """A participant that ignores SIGINT and SIGTERM: only SIGKILL ends it. Like a tlfm node,
    it prints its threads' stacks on SIGUSR1 (the launcher asks so before killing)."""
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy.init()
    node = Talker()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)
    time.sleep(120)
    node.destroy_node()


def crash():
    """A participant that dies with exit code 3 after 1.5 s, without any cleanup."""
    rclpy.init()
    Talker()
    time.sleep(1.5)
    os._exit(3)


def _launch(argv):
    parser = argparse.ArgumentParser(prog="rosgraph.py launch")
    parser.add_argument("--timeout", type=float, default=5.0)
    parser.add_argument("--duration", type=float)
    parser.add_argument("--until-exit", action="append", default=[])
    parser.add_argument("nodes", nargs="+")
    opts = parser.parse_args(argv)
    executables = [
        (f"{name}_{i}", node_argv(name, "--ros-args", "-r", f"__node:={name}_{i}"))
        for i, name in enumerate(opts.nodes)
    ]
    return launcher.launch(executables, dict(os.environ), opts.duration, timeout_s=opts.timeout,
                           until_exit=opts.until_exit)


def main():
    name, rest = sys.argv[1], sys.argv[2:]
    if name == "launch":
        return _launch(rest)
    if name == "compose":
        return launcher.compose([Talker, Listener])
    if name in ("stubborn", "crash"):
        return globals()[name]()
    factories = {"ticker": Ticker, "brief": brief, "talker": Talker, "listener": Listener,
                 "hangs_in_teardown": HangsInTeardown, "stuck_in_callback": StuckInCallback}
    return runtime.run(factories[name])


if __name__ == "__main__":
    sys.exit(main())


def fifo_allowed() -> bool:
    """Whether this process may use SCHED_FIFO (root or CAP_SYS_NICE): tried, then undone."""
    try:
        param = os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, param)
        return True
    except OSError:
        return False
