"""Process plumbing every node executable shares: init, spin, parameters, clean exit.

The EventsExecutor of this rclpy is the only one that keeps up with 1 kHz, and its
spin()/spin_once() without a timeout hang and ignore signals, so spin() here waits in
short slices. run() starts rclpy without its own SIGINT/SIGTERM handlers (they shut the
context down at once, under the nodes' feet: their last log lines then fail to reach
/rosout) and puts non-raising Python handlers in their place: Ctrl-C or `kill` ends the
spin at the next slice, every node sends its last /diagnostics (the run's final figures),
then the nodes are destroyed and rclpy shut down, in that order. A signal while the nodes
are still being built shuts the context down at once, so building stops.
"""
import contextlib
import faulthandler
import os
import signal
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from tlfm_ros.graph import scheduling

SPIN_SLICE_S = 0.2
FINAL_REPORT_LINGER_S = 0.2   # s for the last /diagnostics to leave before the nodes go
SHUTDOWN_GRACE_S = 3.0  # per watched teardown step; the launcher waits 8 s before SIGKILL
# Parameters rclpy gives every node; parameters_dict() leaves them out.
ROS_PARAMETERS = ("use_sim_time", "start_type_description_service")
_ARRAY_TYPES = (
    Parameter.Type.BYTE_ARRAY, Parameter.Type.BOOL_ARRAY, Parameter.Type.INTEGER_ARRAY,
    Parameter.Type.DOUBLE_ARRAY, Parameter.Type.STRING_ARRAY,
)

_signalled = threading.Event()
_building = threading.Event()
_spinning = []   # the nodes of the running spin(), for the stop watchdog
_spin_over = threading.Event()   # set once the spin has reached its teardown


def _on_signal(signum, frame):
    _signalled.set()
    if _building.is_set():   # nothing to stop cleanly yet: end the construction
        rclpy.try_shutdown()


def install_signal_handlers():
    """Make SIGINT and SIGTERM request a stop instead of raising; call before rclpy.init.

    Python runs a signal's handler only when the main thread comes back to Python: a main
    thread stuck in rclpy's C++ never would. The signal's byte on a wakeup pipe reaches
    :func:`_watch_stop`'s thread regardless, which gives the spin SPIN_SLICE_S plus
    SHUTDOWN_GRACE_S to reach its teardown."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _on_signal)
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    threading.Thread(target=_watch_stop, args=(read_fd,), name="stop-watchdog",
                     daemon=True).start()


def _watch_stop(read_fd):
    """On a signal while spinning: end the process (:func:`_exit_hung`) unless the spin
    reaches its teardown (``_spin_over``) within the allowance."""
    while os.read(read_fd, 64):
        if _spinning and not _spin_over.wait(SPIN_SLICE_S + SHUTDOWN_GRACE_S):
            _exit_hung(list(_spinning), "the spin did not end after a signal")


def spin(node_or_nodes, executor=None):
    """Spin one or many nodes until a signal, rclpy shutdown or a node's `done` future.

    A node asks to stop by completing an rclpy.task.Future kept as `node.done`.
    Always destroys the nodes and shuts rclpy down; returns None.
    """
    nodes = list(node_or_nodes) if isinstance(node_or_nodes, (list, tuple)) else [node_or_nodes]
    context = nodes[0].context
    executor = executor or EventsExecutor(context=context)
    stop = Future()

    def request_stop(_future):
        if not stop.done():
            stop.set_result(None)

    for node in nodes:
        executor.add_node(node)
        done = getattr(node, "done", None)
        if done is not None:
            done.add_done_callback(request_stop)
    _schedule(nodes)
    _spinning[:] = nodes
    _spin_over.clear()
    try:
        while context.ok() and not stop.done() and not _signalled.is_set():
            executor.spin_until_future_complete(stop, timeout_sec=SPIN_SLICE_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # A callback that was running when a signal shut the context down fails to publish
        # ("publisher's context is invalid"): that is the stop, not an error.
        if context.ok():
            raise
    finally:
        _spin_over.set()   # the teardown has its own watchdogs
        _teardown(nodes, executor, context)


def _teardown(nodes, executor, context):
    """Final reports, executor, each node's own close (a bag), then the nodes and rclpy.

    The steps that are rclpy's and Fast DDS's (the executor's shutdown, destroying the nodes'
    entities, the context) rarely block forever; a watchdog covers each of them
    (:func:`_exit_hung`). A node's ``close`` (the recorder writing its bag's last chunk and
    index) runs between them, unwatched, so it is never cut short."""
    with _watchdog(nodes):
        if any([_final_report(node) for node in nodes]):
            time.sleep(FINAL_REPORT_LINGER_S)
        executor.shutdown()
    _close(nodes)
    with _watchdog(nodes):
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _close(nodes):
    """Each node's own ``close`` where it has one (the recorder: its bag; a no-op once closed)."""
    for node in nodes:
        close = getattr(node, "close", None)
        if callable(close):
            close()


@contextlib.contextmanager
def _watchdog(nodes):
    """End the process through :func:`_exit_hung` if the block takes over SHUTDOWN_GRACE_S."""
    guard = threading.Timer(SHUTDOWN_GRACE_S, _exit_hung,
                            args=(nodes, f"shutdown did not finish in {SHUTDOWN_GRACE_S:g} s"))
    guard.daemon = True
    guard.start()
    try:
        yield
    finally:
        guard.cancel()


def _final_report(node) -> bool:
    report = getattr(node, "final_report", None)
    try:
        return bool(report()) if callable(report) else False
    except _rclpy.RCLError:   # the context went meanwhile: nothing more to say
        return False


def _schedule(nodes):
    """SCHED_FIFO for this process when a node asks for it (its ``rt_priority`` parameter)."""
    wanted = [n for n in nodes if getattr(n, "rt_priority", 0)]
    if not wanted:
        return
    priority = max(n.rt_priority for n in wanted)
    why_not = scheduling.set_realtime(priority, any(n.lock_memory for n in wanted))
    logger = wanted[0].get_logger()
    if why_not:
        logger.warning(f"{why_not}; running with normal scheduling")
    else:
        logger.info(f"{scheduling.policy()} on {len(scheduling.threads())} threads"
                    + (", memory locked" if any(n.lock_memory for n in wanted) else ""))


def _exit_hung(nodes, what: str):
    """rclpy or Fast DDS did not come back (from the spin after a signal, or from a teardown
    step): say where every thread stands (stderr, for the bug report), close what must be
    closed (a recorder's bag; a no-op once closed) and end the process, rather than leave it
    for the launcher to kill."""
    print(f"warning: {what}; exiting; threads:", file=sys.stderr, flush=True)
    faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
    _close(nodes)
    os._exit(0)


def asks_for_help(argv) -> bool:
    """-h / --help before any --ros-args (after it, ROS owns the arguments)."""
    own = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    return any(a in ("-h", "--help") for a in own)


def usage(factory) -> str:
    """The executable's help: how to pass parameters, then its module's docstring."""
    module = sys.modules.get(getattr(factory, "__module__", ""), None)
    name = getattr(factory, "__module__", "node").rsplit(".", 1)[-1]
    return (f"usage: {name} [-h] [--ros-args --params-file FILE [-p NAME:=VALUE ...]]\n\n"
            + ((module.__doc__ or "").strip() if module else "")
            + "\n\nParameters: config/*.yaml (ros__parameters); docs/interfaces.md.")


def run(node_factory, args=None, label: str = ""):
    """Body of an executable's main(): init, build the node(s), spin; returns the exit code.

    node_factory is a callable returning a Node, or a list of them (one process, one executor).
    A bad command line or a ValueError while building (parameter validation) prints
    `<label>error: <message>` (``label`` e.g. "tlfm play: ") and gives 2. A signal while building (the handler then shuts the
    context down, so building fails) exits cleanly with 0. After spinning, the largest ``exit_code``
    a node sets (e.g. the player's 1 on a bag that fails mid-way), else 0.
    """
    factories = node_factory if isinstance(node_factory, (list, tuple)) else [node_factory]
    if asks_for_help(sys.argv[1:] if args is None else args):
        print(usage(factories[0]))
        return 0
    install_signal_handlers()
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # the launcher's "where do you hang?"
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as err:  # bad --ros-args
        print(f"{label}error: {str(err).split(', at /')[0].strip()}", file=sys.stderr)
        return 2
    nodes = []
    _building.set()
    try:
        for factory in factories:
            nodes.append(factory())
        _building.clear()   # from here a signal ends the spin (spin() sees it at once)
    except Exception as err:
        _building.clear()
        stopped = not rclpy.ok()
        code = 0 if stopped else 2
        if isinstance(err, ValueError) and not stopped:
            print(f"{label}error: {err}", file=sys.stderr, flush=True)
        # the nodes are not built: nothing to save, and nothing may keep the process
        guard = threading.Timer(SHUTDOWN_GRACE_S, os._exit, args=(code,))
        guard.daemon = True
        guard.start()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        guard.cancel()
        if stopped or isinstance(err, ValueError):
            return code
        raise
    spin(nodes)
    return max((getattr(node, "exit_code", 0) for node in nodes), default=0)


def parameters_dict(node, skip=ROS_PARAMETERS):
    """All parameters of a node as a nested dict (dotted names split), rclpy's own left out."""
    tree = {}
    for name, param in sorted(node.get_parameters_by_prefix("").items()):
        if name in skip or name.startswith("qos_overrides."):
            continue
        value = param.value
        if param.type_ in _ARRAY_TYPES:
            value = list(value)
        *parents, leaf = name.split(".")
        branch = tree
        for key in parents:
            branch = branch.setdefault(key, {})
            if not isinstance(branch, dict):
                raise ValueError(f"parameter {name}: {key} is both a value and a group")
        if isinstance(branch.get(leaf), dict):
            raise ValueError(f"parameter {name} is both a value and a group")
        branch[leaf] = value
    return tree


def declare_defaults(node, defaults, prefix=""):
    """Declare every leaf of a nested dict as a parameter unless overrides already set it.

    Declared dynamically typed, so `ros2 param set` accepts 2 where 2.0 was the default;
    the pure-Python validator checks types.
    """
    for key, value in defaults.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            declare_defaults(node, value, f"{name}.")
        elif not node.has_parameter(name):
            node.declare_parameter(
                name, _parameter_value(name, value), ParameterDescriptor(dynamic_typing=True)
            )


def _parameter_value(name, value):
    """A YAML-like value as rclpy accepts it: mixed int/float lists become floats."""
    if isinstance(value, (list, tuple)):
        if any(isinstance(v, (list, tuple, dict)) for v in value):
            raise ValueError(f"parameter {name}: nested lists are not ROS parameters")
        if any(isinstance(v, float) for v in value) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            return [float(v) for v in value]
        return list(value)
    return value
