"""Start the whole node graph from one config: each node its own process, or all in one.

``tlfm up --mode lockstep --duration 20`` runs the graph until the plant has simulated 20 s
(lockstep) or run 20 s of wall time (realtime: from the plant's start), or until Ctrl-C,
then stops every process
and prints one line of the loop's health (from /diagnostics). ``--out DIR`` keeps the run
(DIR/run_bag, DIR/params.yaml: docs/cli.md). ``--without plant`` leaves a node out so a
real driver takes its place (the fast controller then runs its observer on what the driver
publishes); ``--compose`` runs all nodes in this process on
one executor; ``--rt-priority N`` runs the loop nodes under SCHED_FIFO; ``--namespace NAME``
moves the whole graph to /NAME (two rigs side by side in one domain); ``--viz`` adds the viz
node (RViz markers), ``--foxglove [PORT]`` the viz node with its Foxglove WebSocket server on
127.0.0.1:PORT (default 8765), each in a process of its own. The managed nodes (the
plant, the mixer) are configured and activated through their lifecycle services once they
appear, the mixer first.
"""
from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

from tlfm_ros import contract
from tlfm_ros.tools import launcher
from tlfm_ros.ros import health_listener, lifecycle_client
from tlfm_ros.bag import RUN_BAG
from tlfm_ros.tools.common import (add_config_options, add_storage_option, deprecated,
                                   load_params, seconds_or_zero, write_params)

NODES = contract.LOOP_NODES
MANAGED = ("mixer", "plant")   # lifecycle nodes, brought up in this order
FOXGLOVE_PORT = 8765           # Foxglove's default connection string, ws://localhost:8765


def add_arguments(p):
    add_config_options(p)
    p.add_argument("--mode", choices=("lockstep", "realtime"), default=None,
                   help="timing mode (default: loop.mode of the config)")
    p.add_argument("--duration", type=seconds_or_zero, default=0.0,
                   help="seconds to run (sim time in lockstep; realtime: wall time from the "
                        "plant's start; without a plant: wall time); 0 = until Ctrl-C")
    p.add_argument("--without", action="append", default=[], choices=NODES, metavar="NODE",
                   help="leave a node out (repeatable): " + ", ".join(NODES))
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="keep the run: record the graph into DIR/run_bag, its parameters in "
                        "DIR/params.yaml (a run directory like tlfm sim's: tlfm report DIR)")
    add_storage_option(p, "DIR/run_bag")
    p.add_argument("--record", type=Path, default=None, metavar="BAG",
                   help="deprecated: --out DIR (records into DIR/run_bag)")
    p.add_argument("--compression", choices=("zstd", "none"), default="zstd",
                   help="with --out: MCAP chunk compression of the bag (default zstd)")
    p.add_argument("--compose", action="store_true", help="all nodes in one process")
    p.add_argument("--rt-priority", type=int, default=0, metavar="N",
                   help="SCHED_FIFO priority 1-99 for the loop nodes (default 0: normal scheduling)")
    p.add_argument("--lock-memory", action="store_true",
                   help="with --rt-priority: lock the loop processes' memory (mlockall)")
    p.add_argument("--namespace", default=contract.NS.strip("/"), metavar="NAME",
                   help=f"the graph's namespace (default {contract.NS.strip('/')}): its topics "
                        "become /NAME/joint_states, …")
    p.add_argument("--viz", action="store_true",
                   help=f"also start the viz node: the arm as RViz markers on {contract.VIZ_ARM}")
    p.add_argument("--foxglove", type=int, nargs="?", const=FOXGLOVE_PORT, default=None,
                   metavar="PORT",
                   help=f"also start the viz node with the live view: a Foxglove WebSocket server "
                        f"on 127.0.0.1:PORT (default {FOXGLOVE_PORT})")
    p.add_argument("--run-dir", type=Path, default=Path("runs/up"),
                   help="without --out: where the effective parameter file is written "
                        "(default runs/up)")


#: s a realtime plant may take to start before its duration is over-run (a backstop only)
STARTUP_ALLOWANCE_S = 120.0


def ros_args(params_file: Path, extra=(), namespace: str = contract.NS) -> list[str]:
    """The --ros-args every node of the graph gets."""
    moved = ["-r", f"__ns:={namespace}"] if namespace != contract.NS else []
    return ["--ros-args", "--params-file", str(params_file), *moved, *extra]


def bring_up(node, names, namespace: str):
    """Configure and activate the managed ones of ``names`` from ``node`` (a BringUp)."""
    targets = [f"{namespace}/{n}" for n in MANAGED if n in names]
    return lifecycle_client.BringUp(node, targets,
                                    lambda text: print(f"tlfm up: {text}", file=sys.stderr, flush=True))


def node_args(name: str, args, mode: str, others) -> list[str]:
    """The node's own parameters: the plant's duration and start gate, the recorder's bag (on
    sim time in lockstep: bag time is step time), the loop nodes' scheduling."""
    if name == contract.RECORDER:   # lockstep: sim time, every step; realtime: best effort
        compression = args.compression if args.storage == "mcap" else "none"
        return (["-p", f"out:={args.record}", "-p", f"compression:={compression}",
                 "-p", f"storage:={args.storage}"]
                + (["-p", "use_sim_time:=true"] if mode == "lockstep"
                   else ["-p", "reliability:=best_effort"]))
    out = []
    if name == "plant":
        out += ["-p", f"duration:={args.duration}"]
        # step 0 (lockstep) or the clock (realtime) waits until every other node listens: a
        # realtime duration is then the loop's, not the graph's start-up (a plant whose clock
        # started while a controller was still building ran a 2 s run with no command at all)
        if others:
            out += ["-p", f"wait_for:={','.join(others)}"]
    if args.rt_priority:
        out += ["-p", f"rt_priority:={args.rt_priority}",
                "-p", f"lock_memory:={str(args.lock_memory).lower()}"]
    return out


def run(args):
    if args.record is not None:
        deprecated("up", "--record BAG", "--out DIR (the bag goes to DIR/run_bag)")
    if args.out is not None:   # a run directory: the bag and the parameters side by side
        args.record, args.run_dir = args.out / RUN_BAG, args.out
    over = {"loop__mode": args.mode} if args.mode else {}
    viz = args.viz or args.foxglove is not None
    if viz:   # --viz alone: markers only
        over["viz__foxglove_port"] = args.foxglove or 0
    if viz and args.compose:
        print("tlfm up: the viz node runs in a process of its own, off the loop: not with "
              "--compose", file=sys.stderr)
        return 2
    params = load_params(args).replace(**over)
    mode = params["loop.mode"]
    args.run_dir.mkdir(parents=True, exist_ok=True)
    params_file = args.run_dir / "params.yaml"
    write_params(params_file, params)
    nodes = [n for n in NODES if n not in args.without]
    if mode == "lockstep" and "plant" not in nodes:
        print("tlfm up: lockstep needs the plant (it publishes /clock and steps the loop); "
              "run a driver with --mode realtime", file=sys.stderr)
        return 2
    namespace = "/" + args.namespace.strip("/")
    if "plant" not in nodes:
        params, refusal = for_a_driver(params, args.overrides, nodes, namespace)
        if refusal:
            print(f"tlfm up: {refusal}", file=sys.stderr)
            return 2
        write_params(params_file, params)
    if args.record and namespace != contract.NS:
        print(f"tlfm up: --out records the {contract.NS} namespace only (the bag readers "
              "expect its names)", file=sys.stderr)
        return 2
    if args.record and Path(args.record).exists():   # the recorder would refuse, the loop run on
        print(f"tlfm up: {args.record} exists already; not overwriting", file=sys.stderr)
        return 2
    names = ([contract.RECORDER] if args.record else []) + nodes  # recorder first: sees step 0
    # In lockstep the plant holds step 0 until every other started node listens (a recorder
    # cannot ask for a re-send of what it missed); the viz node only watches, it is not waited for.
    others = [n for n in names if n != "plant"]
    names += [contract.VIZ] if viz else []
    print(f"tlfm up: {mode}, nodes {', '.join(names)}, params {params_file}", file=sys.stderr)
    if args.compose:
        extra = [a for n in names for a in node_args(n, args, mode, others)]
        code, latest = _compose(names, ros_args(params_file, extra, namespace), namespace)
    else:
        code, latest = _processes(names, args, mode, others, params_file, namespace)
    if args.record and Path(args.record).is_dir():   # the run's parameters go with its bag
        write_params(Path(args.record) / "params.yaml", params)   # (tlfm validate, tlfm report)
    print(health_listener.summary_line(mode, latest, composed=args.compose), file=sys.stderr)
    return code


def for_a_driver(params, overrides, nodes, namespace=contract.NS):
    """(params, refusal): the graph's wiring for a driver in the plant's place. A driver
    publishes what a rig measures, never the simulation-only modal state, so the fast
    controller runs its observer (observer.enabled := true, said in one line with the inputs
    it needs); refused (a line naming the flag) when the command line turned the observer off."""
    if "fast_controller" not in nodes:
        return params, None
    if not params["observer.enabled"]:
        if any(o.partition("=")[0].strip() == "observer.enabled" for o in overrides):
            return params, (f"without the plant nothing publishes {contract.MODAL_STATE} "
                            "(simulation-only), so the fast controller needs its observer: "
                            "drop --set observer.enabled=false")
        params = params.replace(observer__enabled=True)

    def full(topic):
        return contract.in_namespace(topic, namespace)
    needs = contract.graph(params["loop.mode"], True)["fast_controller"].subscribes
    print("tlfm up: without the plant the fast controller runs its observer "
          "(observer.enabled: true) on " + ", ".join(map(full, needs)) + ": the driver "
          f"publishes {full(contract.JOINT_STATES)} and {full(contract.TIP_DEFLECTION)}",
          file=sys.stderr)
    return params, None


def _processes(names, args, mode, others, params_file, namespace):
    """Each node its own process; returns (exit code, newest health per node)."""
    execs = [(n, launcher.node_argv(n, ros_args(params_file, node_args(n, args, mode, others),
                                                namespace)))
             for n in names]
    if "plant" in names:   # the plant ends the run; a wall deadline only as a backstop
        wall = args.duration + STARTUP_ALLOWANCE_S if args.duration and mode == "realtime" else None
        until = ("plant",) if args.duration or mode == "lockstep" else ()
    else:
        wall, until = (args.duration or None), ()
    # Each node's small matrices gain nothing from BLAS threads; five processes on two
    # cores lose a lot to them (start-up 0.8 s -> 0.2 s with one thread).
    env = {"OPENBLAS_NUM_THREADS": "1", **os.environ}
    listener = health_listener.Background(graph_namespace=namespace)
    bring_up(listener.node, names, namespace)
    quiet = health_listener.QuietMixerWarning(listener.node.snapshot, say)
    try:
        code = launcher.launch(execs, env=env, duration_s=wall, stop_on_failure=False,
                               until_exit=until)
    finally:
        ignore_stop_signals()
        quiet.stop()
        latest = listener.stop()
    return code, latest


def say(text: str) -> None:
    print(f"tlfm up: {text}", file=sys.stderr, flush=True)


def ignore_stop_signals() -> None:
    """The graph has stopped: a Ctrl-C now (the user's, or a test's racing the --duration)
    must not cut the closing health line short nor turn a clean run into a failed one."""
    for signum in launcher.STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def node_class(name: str):
    """The Node subclass of executable ``name`` (plant -> tlfm_ros.nodes.plant.PlantNode)."""
    import importlib

    module = importlib.import_module(f"tlfm_ros.nodes.{name}")
    return getattr(module, "".join(w.title() for w in name.split("_")) + "Node")


def _compose(names, argv, namespace):
    """All nodes and a health listener (which brings the managed nodes up) on one executor;
    returns (exit code, newest health)."""
    listener, built = [], {}

    def listen():
        listener.append(health_listener.HealthListener(graph_namespace=namespace))
        listener[0].bring_up = bring_up(listener[0], names, namespace)
        return listener[0]

    def kept(name):   # the node, also kept here: its final figures need no DDS round trip
        def build():
            built[name] = node_class(name)()
            return built[name]
        return build
    # The plant last, so that in lockstep its state 0 finds the others already listening.
    order = sorted(names, key=lambda n: n == "plant")
    quiet = health_listener.QuietMixerWarning(
        lambda: listener[0].snapshot() if listener else {}, say)
    try:
        code = launcher.compose([listen] + [kept(n) for n in order], ["tlfm", *argv])
    finally:
        quiet.stop()
    ignore_stop_signals()
    latest = listener[0].snapshot() if listener else {}
    plant = built.get("plant")
    if plant is not None and hasattr(plant, "health") and "plant: loop" in latest:
        latest["plant: loop"].update(
            {f"run_{k}": v for k, v in plant.health.summary().items()})
    return code, latest
