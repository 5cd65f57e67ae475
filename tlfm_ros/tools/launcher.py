"""Engine of `tlfm up`: each node in its own OS process (launch), or all in one (compose).

launch() starts every executable in a session (and process group) of its own, so a terminal
Ctrl-C reaches only the launcher, which forwards SIGINT to each group, waits, and SIGKILLs
what is still running after a timeout. It reaps every child and reports the ones that failed.

Fast DDS shared memory: each participant creates /dev/shm/fastdds_<random id> (its segment)
with a lock file fastdds_<id>_el, maps fastdds_port<N> (+ _el, + a named semaphore
sem.fastdds_port<N>_mutex) for every port it listens on, and names none of them after its
PID (fastrtps_* in Fast DDS 2.x). A child killed hard leaves them behind. So the launcher
notes which of these files each child maps or holds open while it runs (/proc/<pid>/maps and
/proc/<pid>/fd) and, once all children are gone, removes those that no live process on the
machine still maps or holds; files of other processes are never touched.
"""
import os
import signal
import subprocess
import sys
import time

POLL_S = 0.05
SNAPSHOT_EVERY = 10  # polls between looks at the children's shared-memory files
SHM_DIR = "/dev/shm"
SHM_PREFIXES = ("fastdds_", "fastrtps_")
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# Before SIGKILL, SIGUSR1: a tlfm node prints every thread's Python stack on it (runtime.run
# registers faulthandler), so a hang is reported with where it stood.
DUMP_SIGNAL = signal.SIGUSR1
DUMP_WAIT_S = 0.3
# A node's own teardown watchdogs end it within 2 x runtime.SHUTDOWN_GRACE_S plus its bag's close.
STOP_TIMEOUT_S = 8.0


def _log(message):
    print(f"[launch] {message}", file=sys.stderr, flush=True)


def node_argv(name, ros_args=()):
    """Command running node tlfm_ros.nodes.<name> with this Python (needs no console script)."""
    code = f"import sys; from tlfm_ros.nodes.{name} import main; sys.exit(main())"
    return [sys.executable, "-c", code, *ros_args]


class Child:
    """One started executable and the shared-memory files it was seen using."""

    def __init__(self, name, argv, env):
        self.name = name
        self.proc = subprocess.Popen(argv, env=env, start_new_session=True)
        self.shm = set()
        self.signalled = None  # the signal we sent to stop it
        self.killed = False

    @property
    def pid(self):
        return self.proc.pid

    def running(self):
        return self.proc.poll() is None

    def send(self, signum):
        """Signal the child's whole process group (it leads it)."""
        if signum != signal.SIGKILL:
            self.signalled = signum
        try:
            os.killpg(self.pid, signum)
        except ProcessLookupError:
            pass

    def failed(self):
        """True if it ended in any way but exit 0 (or death by the signal we sent)."""
        rc = self.proc.returncode
        return self.killed or not (rc == 0 or (self.signalled and rc == -self.signalled))

    def describe(self):
        rc = self.proc.returncode
        if self.killed:
            return f"{self.name} (pid {self.pid}) killed: did not stop in time"
        if rc < 0:
            return f"{self.name} (pid {self.pid}) died of {signal.Signals(-rc).name}"
        return f"{self.name} (pid {self.pid}) exited with code {rc}"

    def snapshot_shm(self):
        self.shm |= shm_files_of(self.pid)


def launch(executables, env=None, duration_s=None, stop_on_failure=True, timeout_s=STOP_TIMEOUT_S,
           until_exit=()):
    """Run [(name, argv), ...] as separate processes; returns 0 if all ended cleanly, else 1.

    Stops them all on SIGINT/SIGTERM, after duration_s, when a child named in until_exit
    ends (e.g. a lockstep plant that ran its duration), or (stop_on_failure) as soon as one
    fails; any other child that exits 0 on its own just finishes. A second signal while
    stopping kills at once. Call from the main thread.
    """
    requested = []
    previous = {s: signal.signal(s, lambda signum, _frame: requested.append(signum))
                for s in STOP_SIGNALS}
    children = []
    started = True
    try:
        for name, argv in executables:
            try:
                children.append(Child(name, argv, env))
            except OSError as err:
                _log(f"cannot start {name}: {err}")
                started = False
                break
            _log(f"started {name} (pid {children[-1].pid})")
        if started:
            _supervise(children, requested, duration_s, stop_on_failure, until_exit)
        _stop(children, timeout_s, requested)
    finally:
        for child in children:  # only still running if supervising itself raised
            if child.running():
                child.send(signal.SIGKILL)
                child.proc.wait()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    removed = remove_stale_shm(set().union(*(c.shm for c in children)))
    if removed:
        _log(f"removed {len(removed)} stale Fast DDS shared-memory files")
    failed = [c for c in children if c.failed()]
    if failed:
        _log("failed: " + "; ".join(c.describe() for c in failed))
    return 0 if started and not failed else 1


def _supervise(children, requested, duration_s, stop_on_failure, until_exit):
    """Wait until a stop is due: signal, deadline, a failure, or every child finished."""
    deadline = None if duration_s is None else time.monotonic() + duration_s
    reported = set()
    polls = 0
    while not requested:
        if polls % SNAPSHOT_EVERY == 0:
            for child in children:
                if child.running():
                    child.snapshot_shm()
        polls += 1
        for child in children:
            if child.pid in reported or child.running():
                continue
            reported.add(child.pid)
            if child.failed():
                _log(f"unexpected: {child.describe()}")
                if stop_on_failure or child.name in until_exit:
                    _log("stopping the others")
                    return
            elif child.name in until_exit:
                _log(f"{child.name} finished: stopping the others")
                return
            else:
                _log(f"{child.name} finished")
        if len(reported) == len(children):
            return
        if deadline is not None and time.monotonic() >= deadline:
            _log(f"duration {duration_s} s reached")
            return
        time.sleep(POLL_S)
    _log(f"{signal.Signals(requested[0]).name}: stopping")


def _stop(children, timeout_s, requested):
    """SIGINT every running child; after timeout_s, SIGUSR1 (stack dump) then SIGKILL those
    still running; reap all."""
    running = [c for c in children if c.running()]
    for child in running:
        child.snapshot_shm()
        child.send(signal.SIGINT)
    deadline = time.monotonic() + timeout_s
    signals_before = len(requested)
    while any(c.running() for c in running) and time.monotonic() < deadline:
        if len(requested) > signals_before:
            _log("second signal: killing")
            break
        time.sleep(POLL_S)
    hung = [c for c in running if c.running()]
    for child in hung:
        _log(f"{child.name} (pid {child.pid}) still running: its threads' stacks follow")
        try:
            os.kill(child.pid, DUMP_SIGNAL)
        except ProcessLookupError:
            pass
    if hung:
        time.sleep(DUMP_WAIT_S)
    for child in hung:
        child.killed = True
        child.send(signal.SIGKILL)
    for child in children:
        child.proc.wait()
        child.send(signal.SIGKILL)  # whatever it left in its group


def compose(node_factories, args=None):
    """Run several nodes in this process on one EventsExecutor; returns the exit code."""
    from tlfm_ros.ros import runtime  # rclpy only here: launch() itself needs no ROS

    return runtime.run(list(node_factories), args)


def _is_dds_shm(path):
    name = os.path.basename(path)
    return os.path.dirname(path) == SHM_DIR and name.startswith(SHM_PREFIXES)


def shm_base(path):
    """The segment or port file a lock file belongs to."""
    return path[:-3] if path.endswith("_el") else path


def shm_files_of(pid):
    """Fast DDS segment and port files that process pid maps or holds open now."""
    paths = []
    try:
        with open(f"/proc/{pid}/maps") as maps:
            fields = (line.rstrip("\n").split(None, 5) for line in maps)
            paths += [f[5] for f in fields if len(f) == 6]
        fds = os.listdir(f"/proc/{pid}/fd")
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return set()
    for fd in fds:
        try:
            paths.append(os.readlink(f"/proc/{pid}/fd/{fd}"))
        except OSError:  # closed meanwhile
            pass
    return {shm_base(path) for path in paths if _is_dds_shm(path)}


def shm_in_use():
    """Fast DDS files any live process on the machine maps or holds open."""
    used = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            used |= shm_files_of(int(entry))
    return used


def remove_stale_shm(candidates):
    """Remove the candidate files (with their lock and semaphore) that nobody uses any more.

    Returns the paths removed. Only files of this user are touched.
    """
    removed = []
    uid = os.getuid()
    for base in sorted({shm_base(path) for path in candidates} - shm_in_use()):
        name = os.path.basename(base)
        companions = [base, f"{base}_el", os.path.join(SHM_DIR, f"sem.{name}_mutex")]
        for path in companions:
            try:
                if os.stat(path).st_uid == uid:
                    os.unlink(path)
                    removed.append(path)
            except FileNotFoundError:
                pass
    return removed
