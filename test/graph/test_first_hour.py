"""A new user's first hour: each command as typed behaves as README.md and its --help say.

Each test starts from a command line (tlfm_ros.cli.main, or a subprocess for the graph).
"""
import re
import sys
import time
from pathlib import Path

import pytest

from tlfm_ros import cli, contract

ALLOWANCE_S = 60.0   # start-up and stopping of the graph's processes on a loaded 2-core machine


def tlfm(procs, env, *args, timeout=ALLOWANCE_S + 30):
    """Run `tlfm ARGS` as a subprocess; returns (exit code, stdout, stderr, wall s)."""
    t0 = time.monotonic()
    proc = procs.start([sys.executable, "-m", "tlfm_ros.cli", *args], env)
    proc.popen.wait(timeout=timeout)
    return proc.popen.returncode, proc.stdout(), proc.stderr(), time.monotonic() - t0


def refused(capsys, argv) -> str:
    """The one error line argparse gives for ``argv`` (exit code 2)."""
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "error:" in ln]
    assert len(lines) == 1, lines
    return lines[0]


# --- item 2: durations -------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [["sim", "--out", "{out}"], ["demo", "--out", "{out}"],
                                  ["reproduce", "--out", "{out}"]])
@pytest.mark.parametrize("value", ["-5", "0", "nan"])
def test_a_run_of_no_or_negative_time_is_refused_and_leaves_no_directory(argv, value, tmp_path,
                                                                       capsys):
    out = tmp_path / "run"
    line = refused(capsys, [a.format(out=out) for a in argv] + ["--duration", value])
    assert f"argument --duration: {value}" in line and "expected" in line
    assert not out.exists()


@pytest.mark.parametrize("command", ["up", "record"])
def test_a_negative_graph_duration_is_refused(command, capsys, tmp_path):
    line = refused(capsys, [command, "--duration", "-5", "--out", str(tmp_path / "x")])
    assert "argument --duration: -5: expected a duration >= 0 s (0: until Ctrl-C)" in line
    assert not (tmp_path / "x").exists()


@pytest.mark.realtime   # the run's wall time is judged
def test_a_realtime_duration_ends_a_graph_that_never_closes_the_loop(tmp_path, ros_env, procs):
    """No mixer, so no command ever comes: the duration still counts from the plant's start."""
    code, _, err, wall = tlfm(procs, ros_env, "up", "--mode", "realtime", "--without", "mixer",
                              "--duration", "2", "--run-dir", str(tmp_path / "up"))
    assert code == 0, err[-3000:]
    assert wall < 2 + ALLOWANCE_S
    found = re.search(r"tlfm up: realtime; (\d+) steps", err)
    from tlfm_ros.nodes.plant import MAX_CATCH_UP   # the last state goes out after a catch-up
    assert found and 2000 - MAX_CATCH_UP <= int(found.group(1)) <= 2000, err[-2000:]


# item 3 (a realtime bag reported and viewed in run time): test_readme_commands, on the
# README's realtime run


# --- item 1: a driver in the plant's place closes the loop ----------------------------------

def test_without_the_plant_an_observer_turned_off_is_refused_naming_the_flag(tmp_path, capsys):
    code = cli.main(["up", "--mode", "realtime", "--without", "plant", "--set",
                     "observer.enabled=false", "--run-dir", str(tmp_path / "up")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert contract.MODAL_STATE in err and "drop --set observer.enabled=false" in err


def test_without_the_plant_up_says_what_the_fast_controller_reads(capsys):
    from tlfm_ros.core import params
    from tlfm_ros.tools import up

    p, refusal = up.for_a_driver(params.load().replace(loop__mode="realtime"), [],
                                 list(up.NODES[:-1]), "/rig2")
    assert refusal is None and p["observer.enabled"] is True
    err = capsys.readouterr().err
    for topic in ("/rig2/joint_states", "/rig2/reference", "/rig2/tip_deflection",
                  "/rig2/motor_voltage_stamped"):
        assert topic in err
    assert "sim/modal_state" not in err


def test_a_mixer_that_answers_no_state_is_warned_about_once_per_quiet_spell():
    from tlfm_ros.ros.health_listener import QuietMixerWarning

    reports, said = [{}], []
    watch = QuietMixerWarning(lambda: reports[-1], said.append, quiet_s=10.0, every_s=3600)
    watch.stop()
    watch.check(0.0)                                   # no mixer report yet: nothing to judge
    reports.append({"mixer: loop": {"steps_per_s": 0.0}})
    for now in (1.0, 10.9):
        watch.check(now)
    assert said == []
    watch.check(11.0)
    watch.check(30.0)
    assert len(said) == 1 and "answered no state for 10 s" in said[0]
    reports.append({"mixer: loop": {"steps_per_s": 950.0}})
    watch.check(31.0)
    reports.append({"mixer: loop": {"steps_per_s": 0.0}})
    watch.check(32.0)
    watch.check(42.0)
    assert len(said) == 2


HELP_FLAGS = ("--help", "-h")
#: (argv, the first line of stderr) of `tlfm play` and `tlfm record` refusing; {tmp}: a fresh
#: folder
REFUSALS = [
    (["play", "{tmp}/nosuch.bag"], "tlfm play: error: {tmp}/nosuch.bag: no such bag"),
    (["record", "--out", "{tmp}", "--duration", "1"], "tlfm record: error: {tmp} exists already"),
]


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """The short subprocesses of test_a_node_executable_prints_its_help and
    test_play_and_record_errors_name_their_command, all started at once when the first of them
    runs (each is ≈1-2 CPU-s of imports): key -> (Proc, its folder); keys: a help flag, or the
    index of a REFUSALS case."""
    import rosgraph

    root = tmp_path_factory.mktemp("short_runs")
    registry = rosgraph.Processes(root)
    env = rosgraph.make_env()
    runs = {}
    for flag in HELP_FLAGS:
        runs[flag] = (registry.start(
            [sys.executable, "-c", "import sys; from tlfm_ros.nodes.example_driver import main; "
             "sys.argv[0] = 'example_driver'; sys.exit(main())", flag], env), None)
    for i, (argv, _) in enumerate(REFUSALS):
        tmp = tmp_path_factory.mktemp(f"refusal{i}")
        runs[i] = (registry.start([sys.executable, "-m", "tlfm_ros.cli",
                                   *[a.format(tmp=tmp) for a in argv]], env), tmp)
    yield runs
    registry.stop_all()


@pytest.mark.parametrize("flag", HELP_FLAGS)
def test_a_node_executable_prints_its_help(flag, short_runs):
    proc, _ = short_runs[flag]
    assert proc.popen.wait(timeout=60) == 0, proc.stderr()
    assert proc.stdout().startswith("usage: example_driver") and "loop.mode" in proc.stdout()
    assert proc.stderr() == ""


# --- item 4: a fast first run, and the speed it prints is the loop's ---------------------------

FIRST_SIM = """
import sys, time
t0 = time.perf_counter()
from tlfm_ros import cli
code = cli.main(["sim", "--duration", "20", "--out", sys.argv[1]])
wall = time.perf_counter() - t0
from numba.core.registry import CPUDispatcher
import gc
compiled = [d.py_func.__qualname__ for d in gc.get_objects() if isinstance(d, CPUDispatcher)
            and sum(d.stats.cache_misses.values())]
print(code, wall, ",".join(compiled))
"""


def test_after_make_venv_the_first_sim_compiles_nothing_and_prints_the_loops_speed(tmp_path):
    import json
    import subprocess

    makefile = (Path(__file__).resolve().parents[2] / "Makefile").read_text()
    assert "$(PY) -m tlfm_ros.offline.precompile" in makefile.split("\ndemo:")[0]   # in `make venv`
    r = subprocess.run([sys.executable, "-m", "tlfm_ros.offline.precompile"], capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run([sys.executable, "-c", FIRST_SIM, str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    code, wall, compiled = (r.stdout.strip().splitlines()[-1].split(" ") + [""])[:3]
    assert code == "0" and compiled == "", f"compiled in the first run: {compiled}"
    print(f"\nfirst `tlfm sim --duration 20` after precompile: {float(wall):.2f} s wall")
    line = r.stdout.strip().splitlines()[-2]
    found = re.fullmatch(r"composite / paper: 20 s simulated in ([\d.]+) s \((\d+)x real time"
                         r"(; building the controller and loading its kernels took [\d.]+ s "
                         r"first)?\) -> .*", line)
    assert found, line
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert float(found.group(1)) == pytest.approx(m["wall_s"], abs=0.005)
    assert int(found.group(2)) == round(20 / m["wall_s"])
    assert m["prepare_s"] > 0 and m["wall_s"] + m["prepare_s"] < float(wall)


# --- items 5, 8: progress that a log can hold -------------------------------------------------

def test_progress_into_a_log_is_a_line_every_tenth_not_a_redrawn_bar():
    import io

    from tlfm_ros.core.progress import Progress

    log = io.StringIO()   # not a terminal: what `tlfm reproduce 2> log` writes into
    with Progress(1000, "reproduce", stream=log, force=True, min_seconds=0.0) as bar:
        for k in range(1, 1001):
            bar.update(k)
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue()
    assert [ln.split(":")[1].split("%")[0].strip() for ln in lines] == \
        [str(10 * i) for i in range(1, 11)]


# --- item 7: figures from one source ----------------------------------------------------------

def test_a_stopped_runs_summary_is_the_same_whenever_it_is_asked():
    from tlfm_ros.graph.loop_health import LoopHealth

    health = LoopHealth(0.001)
    for k in range(50):
        health.published(k * 1_000_000, k)
        time.sleep(0.001)
    first = health.summary()
    time.sleep(0.05)                              # the plant's log line comes later than its report
    assert health.summary() == first and first["steps"] == 49


def test_under_compose_each_node_is_charged_its_own_callbacks():
    import threading

    from tlfm_ros.graph.loop_health import NodeLoad
    from tlfm_ros.ros.health_listener import summary_line

    def burn(seconds):
        t0 = time.thread_time()
        while time.thread_time() - t0 < seconds:
            pass
    busy, idle = NodeLoad(), NodeLoad()
    other = threading.Thread(target=burn, args=(0.2,))   # the rest of the process: not theirs
    other.start()
    busy.timed(burn, 0.05)
    idle.timed(burn, 0.005)
    other.join()
    b, i = busy.snapshot(), idle.snapshot()
    span_b = 0.05 / b["callback_cpu_load"]
    assert b["callback_cpu_load"] * span_b == pytest.approx(0.05, rel=0.05)
    assert i["callback_cpu_load"] < b["callback_cpu_load"] / 5
    latest = {"plant: loop": {"run_steps": 10, "run_rate_hz": 1000.0, "rate_hz": 1000.0,
                              "cpu_load": 0.6, "callback_cpu_load": 0.1},
              "mixer: loop": {"cpu_load": 0.6, "callback_cpu_load": 0.03}}
    assert summary_line("realtime", latest, composed=True).endswith(
        "callback CPU per loop step (µs, one process): mixer 30, plant 100")
    assert summary_line("realtime", latest).endswith("CPU per loop step (µs): mixer 600, plant 600")


# --- item 8: messages that point the right way -----------------------------------------------

def test_a_bad_set_is_reported_against_the_command_line_with_the_nearest_key(capsys):
    assert cli.main(["analyze", "--set", "arm.link_1.mas=2"]) == 2
    err = capsys.readouterr().err
    assert err == ("tlfm analyze: error: --set arm.link_1.mas=2: unknown parameter "
                   "arm.link_1.mas (did you mean arm.link_1.mass?)\n")
    assert cli.main(["analyze", "--set", "arm.link_1.mass=-1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tlfm analyze: error: --set arm.link_1.mass=-1: arm.link_1.mass: ")
    assert "tlfm.yaml" not in err


def test_an_unknown_config_name_lists_the_shipped_ones(capsys):
    from tlfm_ros.core import params

    assert cli.main(["analyze", "--config", "nosuch"]) == 2
    err = capsys.readouterr().err
    shipped = sorted(f.stem for f in params.config_dir().glob("*.yaml"))
    assert "rig" in shipped and err == ("tlfm analyze: error: nosuch: no such config file (a "
                                        f"path, or a shipped name: {', '.join(shipped)})\n")


def test_the_top_level_help_is_for_users(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "Emulate the Quanser 2 DOF Serial Flexible Link" in out
    assert "tlfm sim --out runs/x" in out and "module" not in out
    for name in cli.COMMANDS:
        assert f"    {name}" in out


@pytest.mark.parametrize("case", range(len(REFUSALS)),
                         ids=[argv[0] for argv, _ in REFUSALS])
def test_play_and_record_errors_name_their_command(case, short_runs, ros_env):
    proc, tmp = short_runs[case]
    code, err = proc.popen.wait(timeout=60), proc.stderr()
    assert code == 2 and err.startswith(REFUSALS[case][1].format(tmp=tmp)), err


class _Log:
    def __init__(self):
        self.lines = []

    def warning(self, text, **_):
        self.lines.append(("WARN", text))

    def info(self, text, **_):
        self.lines.append(("INFO", text))


class _Node:
    """What VoltageInput needs of a node."""

    def __init__(self):
        from tlfm_ros.core import params

        self.params, self.log, self.qos_sub = params.load(), _Log(), None

    def create_subscription(self, *args, **kwargs):
        pass

    def get_logger(self):
        return self.log


def test_no_command_timeout_is_said_while_the_graph_is_starting():
    from tlfm_ros.ros import rig_io

    node = _Node()
    command = rig_io.VoltageInput(node)
    t0 = command._created
    for dt in (0.1, 5.0, rig_io.STARTUP_GRACE_S - 0.5):      # starting: nothing said
        assert command.held(t0 + dt) is None
    assert node.log.lines == []
    command.held(t0 + rig_io.STARTUP_GRACE_S + 0.1)          # then once: none has come yet
    assert node.log.lines == [("WARN", f"no command yet after {rig_io.STARTUP_GRACE_S:g} s: "
                                       "zero voltage")]

    node = _Node()
    command = rig_io.VoltageInput(node)
    command.commands, command.last = 1, command._created + 1.0   # the first command came
    assert command.held(command.last + 0.01) is not None
    assert node.log.lines == [("INFO", rig_io.CLOSED)]
    node.log.lines.clear()
    command.held(command.last + 2.0)                              # then a timeout is said
    assert node.log.lines == [("WARN", "no valid command for 0.05 s: zero voltage")]


# --- item 9: one convention for outputs ---------------------------------------------------------

def test_sim_writes_its_bag_in_the_storage_asked_and_the_old_spelling_still_works(tmp_path, capsys):
    run = tmp_path / "run"
    assert cli.main(["sim", "--duration", "0.01", "--storage", "sqlite3", "--out", str(run)]) == 0
    assert [f.suffix for f in (run / "run_bag").glob("run_bag_0.*")] == [".db3"]
    assert cli.main(["sim", "--duration", "0.01", "--no-bag", "--out", str(tmp_path / "nb")]) == 0
    assert not (tmp_path / "nb" / "run_bag").exists()
    capsys.readouterr()
    assert cli.main(["sim", "--duration", "0.01", "--bag", "none", "--out", str(tmp_path / "old")]) == 0
    err = capsys.readouterr().err
    assert err == ("tlfm sim: --bag none is deprecated and goes in the next release: use "
                   "--no-bag (docs/cli.md)\n")
    assert not (tmp_path / "old" / "run_bag").exists()


def test_up_out_is_a_run_directory_and_record_an_alias(tmp_path, capsys):
    import argparse

    from tlfm_ros.tools import up

    parser = argparse.ArgumentParser()
    up.add_arguments(parser)
    for argv, bag, notice in ((["--out", str(tmp_path / "rt"), "--storage", "sqlite3"],
                               tmp_path / "rt" / "run_bag", ""),
                              (["--record", str(tmp_path / "old.bag")], tmp_path / "old.bag",
                               "tlfm up: --record BAG is deprecated")):
        args = parser.parse_args(argv + ["--mode", "lockstep", "--without", "plant"])
        assert up.run(args) == 2                 # refused (lockstep without the plant) before a start
        err = capsys.readouterr().err
        assert err.startswith(notice) and "lockstep needs the plant" in err
        assert args.record == bag
        recorder = up.node_args(contract.RECORDER, args, "lockstep", [])
        assert f"out:={bag}" in recorder
        assert ("storage:=sqlite3" if "--storage" in argv else "storage:=mcap") in recorder
    assert (tmp_path / "rt" / "params.yaml").is_file()    # the run directory's parameters


def test_every_command_names_its_outputs_and_inputs_the_same_way(capsys):
    """--out DIR for directories (the PNG for view, the bag for record), RUN/BAG/SPEC/SWEEP."""
    usage = {}
    for name in cli.COMMANDS:
        with pytest.raises(SystemExit):
            cli.main([name, "--help"])
        usage[name] = capsys.readouterr().out
    for name, text in usage.items():
        if "--out" in text:
            want = {"view": "--out PNG", "record": "--out BAG"}.get(name, "--out DIR")
            assert want in text, name
    for name in ("report", "view"):
        assert f"tlfm {name} [-h]" in usage[name] and " RUN" in usage[name].split("\n\n")[0]
    for name in ("play", "export"):
        assert " BAG" in usage[name].split("\n\n")[0], name
    assert " SPEC" in usage["sweep"].split("\n\n")[0]
    assert " SWEEP" in usage["sweep-report"].split("\n\n")[0]
    for name in ("sim", "up", "record"):
        assert "--storage {mcap,sqlite3}" in usage[name], name


# --- item 6: which Foxglove clients the live view's server lets in -------------------------------

def _upgrade(port: int, offer: str | None) -> tuple[int, str, str]:
    """(HTTP status, selected subprotocol, body) of a WebSocket handshake offering ``offer``."""
    import base64
    import os
    import socket

    key = base64.b64encode(os.urandom(16)).decode()
    lines = [f"GET / HTTP/1.1", f"Host: 127.0.0.1:{port}", "Upgrade: websocket",
             "Connection: Upgrade", f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13"]
    if offer is not None:
        lines.append(f"Sec-WebSocket-Protocol: {offer}")
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        reply = b""
        while b"\r\n\r\n" not in reply:
            chunk = sock.recv(4096)
            if not chunk:
                break
            reply += chunk
        head, _, body = reply.partition(b"\r\n\r\n")
        if b" 400 " in head.split(b"\r\n")[0] and not body:
            body = sock.recv(4096)
    status = int(head.split(b" ")[1])
    chosen = [ln.split(b":", 1)[1].strip().decode() for ln in head.split(b"\r\n")[1:]
              if ln.lower().startswith(b"sec-websocket-protocol:")]
    return status, (chosen or [""])[0], body.decode(errors="replace")


def test_the_live_view_speaks_foxglove_sdk_v1_only_as_documented():
    pytest.importorskip("foxglove")
    from tlfm_ros.ros.foxglove_view import LiveView

    view = LiveView(0)
    try:
        assert _upgrade(view.port, "foxglove.sdk.v1")[:2] == (101, "foxglove.sdk.v1")
        assert _upgrade(view.port, "foxglove.websocket.v1, foxglove.sdk.v1")[:2] == \
            (101, "foxglove.sdk.v1")          # a client offering both gets the new one
        for offer in ("foxglove.websocket.v1", None):   # older Studio and Lichtblick builds
            status, chosen, body = _upgrade(view.port, offer)
            assert (status, chosen) == (400, "") and "sec-websocket-protocol" in body.lower()
    finally:
        view.close()
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    assert "foxglove.websocket.v1" in readme and "foxglove.sdk.v1" in readme
