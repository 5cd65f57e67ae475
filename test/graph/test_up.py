"""Every documented way of starting the graph with `tlfm up` runs the loop and ends on time.

mode × compose × record (a pairwise cover in `make test`, all eight in `make test-all`), and
--without plant (lockstep: refused with one line; realtime: a driver, here the stand-in,
takes the plant's place). Each run's closing health line says how
many steps the loop made; a recording holds them.
"""
import re
import signal
import sys
import time
from pathlib import Path

import pytest

import rosgraph
from tlfm_ros import contract

pytestmark = pytest.mark.graph

STANDIN = Path(__file__).resolve().parents[1] / "standin_driver.py"
DURATION = {"lockstep": 1.0, "realtime": 2.0}   # s: simulated (lockstep) or wall (realtime)
#: start-up of five Python processes on a loaded 2-core machine, and their stopping
ALLOWANCE_S = 60.0
SUMMARY = re.compile(r"tlfm up: (\w+); (\d+) steps at ([\d.]+) Hz")


def up(procs, env, tmp_path, *args):
    """Run `tlfm up ARGS`; returns (exit code, stderr, wall s)."""
    t0 = time.monotonic()
    proc = procs.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--run-dir",
                        str(tmp_path / "up"), *args], env)
    proc.popen.wait(timeout=ALLOWANCE_S + 30)
    return proc.popen.returncode, proc.stderr(), time.monotonic() - t0


def combination(mode, compose, record, slow=False):
    ids = "-".join(filter(None, [mode, "compose" if compose else "processes",
                                 "record" if record else ""]))
    return pytest.param(mode, compose, record, id=ids,   # realtime: steps and wall time judged
                        marks=([pytest.mark.slow_e2e] if slow else [])
                        + ([pytest.mark.realtime] if mode == "realtime" else []))


#: mode x compose x record: `make test` runs a pairwise cover (every pair of two options'
#: values started together once: four graph starts). Two of the four are README commands that
#: test_readme_commands runs and checks the same way (steps, fresh commands, wall time, the
#: states the bag holds): realtime-processes-record is `tlfm up --mode realtime --duration 10
#: --out runs/rt`, realtime-compose is `... --compose`; here they are slow_e2e like the other
#: four, which add no pair: all eight run under `make test-all`
COMBINATIONS = [combination("lockstep", False, False), combination("lockstep", True, True),
                combination("realtime", False, True, slow=True),
                combination("realtime", True, False, slow=True),
                combination("lockstep", False, True, slow=True),
                combination("lockstep", True, False, slow=True),
                combination("realtime", False, False, slow=True),
                combination("realtime", True, True, slow=True)]


@pytest.mark.parametrize("mode, compose, record", COMBINATIONS)
def test_up_runs_the_loop_and_ends_on_time(mode, compose, record, tmp_path, ros_env, procs):
    from tlfm_ros import bag

    duration = DURATION[mode]
    args = ["--mode", mode, "--duration", str(duration)]
    args += ["--compose"] if compose else []
    # the README's example records to runs/rt.bag: a rosbag2 directory named like a ROS 1 bag
    rec = tmp_path / ("rt.bag" if mode == "realtime" else "rec")
    args += ["--record", str(rec)] if record else []
    code, err, wall = up(procs, ros_env, tmp_path, *args)
    assert code == 0, err[-3000:]
    assert wall < duration + ALLOWANCE_S, f"{wall:.1f} s"
    found = SUMMARY.search(err)
    assert found, err[-3000:]
    steps = int(found.group(2))
    expected = round(duration * 1000)
    if mode == "lockstep":
        assert steps == expected, err[-2000:]          # exactly the duration, no more
    else:
        # the duration counts from the plant's start (commands or not);
        # the plant keeps real time (late ticks integrate every period that passed)
        assert steps >= expected, err[-2000:]
        assert "fresh" in found.string[found.start():].splitlines()[0], "commands came"
    print(f"\n{' '.join(args)}: {wall:.1f} s wall; {found.string[found.start():].splitlines()[0]}")
    if record:
        arrays = bag.read_arrays(rec, {contract.JOINT_STATES})
        recorded = len(set(arrays[contract.JOINT_STATES]["stamp_ns"].tolist()))
        if mode == "lockstep":
            assert recorded == expected + 1               # states 0 … duration
        else:   # the plant's clock waited for the recorder: the bag holds the run from its start
            assert recorded > 0.7 * expected


#: the starts refused before anything starts ({tmp}: the fixture's folder, holding old.bag)
REFUSED = {"existing_bag": ["--mode", "realtime", "--duration", "1", "--record", "{tmp}/old.bag"],
           "lockstep_without_plant": ["--mode", "lockstep", "--without", "plant",
                                      "--duration", "1"]}


@pytest.fixture(scope="module")
def refused(tmp_path_factory):
    """name -> (exit code, stderr, wall s) of each REFUSED `tlfm up`, all started at once
    (each is ≈2-3 CPU-s of imports before it refuses; wall: from the start to its end seen)."""
    tmp = tmp_path_factory.mktemp("refused")
    (tmp / "old.bag").mkdir()
    registry = rosgraph.Processes(tmp)
    env = rosgraph.make_env()
    t0 = time.monotonic()
    started = {name: registry.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--run-dir",
                                     str(tmp / name), *[a.format(tmp=tmp) for a in args]], env)
               for name, args in REFUSED.items()}
    results = {}
    try:
        for name, proc in started.items():
            proc.popen.wait(timeout=ALLOWANCE_S + 30)
            results[name] = (proc.popen.returncode, proc.stderr(), time.monotonic() - t0)
    finally:
        registry.stop_all()
    return results


def test_record_into_an_existing_bag_is_refused_before_anything_starts(refused):
    code, err, wall = refused["existing_bag"]
    assert code == 2 and "exists already" in err and "[launch] started" not in err
    assert wall < 30


def test_lockstep_without_the_plant_is_refused_in_one_line(refused):
    code, err, wall = refused["lockstep_without_plant"]
    assert code == 2
    assert "lockstep needs the plant" in err and wall < 30


@pytest.mark.realtime
@pytest.mark.slow_e2e   # make test: test_readme_commands' driver pair (the README's `tlfm up
# --without plant` and example_driver: > 100 commands, 0 rejected) and test_quanser_driver
def test_realtime_without_the_plant_drives_a_driver(tmp_path, ros_env, procs, probe):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.task import Future

    from tlfm_ros.ros import qos
    from tlfm_ros.ros.health_listener import values

    driver = procs.start([sys.executable, str(STANDIN), "--ros-args", "-p", "rate:=1000.0"],
                         ros_env)
    assert driver.wait_for_output("standin: ready", timeout=30), driver.stderr()
    # Without the plant nothing ends the run but a Ctrl-C: it comes once the mixer, by its own
    # count (/diagnostics), has sent the driver 200 commands (was: a fixed 25 s run, long
    # enough for the rig profile's nodes, observer gains, to start on a loaded machine)
    mixer = []
    probe.node.create_subscription(
        DiagnosticArray, contract.DIAGNOSTICS,
        lambda msg: mixer.extend(values(s)["commands"] for s in msg.status
                                 if s.name == "mixer: amplifier limit"),
        qos.topic_qos(contract.DIAGNOSTICS, "realtime"))
    t0 = time.monotonic()
    up_proc = procs.start([sys.executable, "-m", "tlfm_ros.cli", "up", "--run-dir",
                           str(tmp_path / "up"), "--mode", "realtime", "--without", "plant",
                           "--config", "rig"], ros_env)
    while not (mixer and mixer[-1] > 200):
        assert up_proc.popen.poll() is None, up_proc.stderr()[-3000:]
        assert time.monotonic() - t0 < 25 + ALLOWANCE_S, up_proc.stderr()[-3000:]
        probe.spin_until(Future(), 0.2)
    up_proc.send(signal.SIGINT)
    assert up_proc.popen.wait(timeout=ALLOWANCE_S) == 0, up_proc.stderr()[-3000:]
    print(f"\nrealtime --without plant: the mixer had sent {mixer[-1]:.0f} commands "
          f"{time.monotonic() - t0:.1f} s after `tlfm up` started")
    assert driver.stop() == 0, driver.stderr()[-2000:]
    summary = driver.stdout().strip().splitlines()[-1]
    found = re.fullmatch(r"standin: (\d+) samples, (\d+) commands, 0 rejected; .*", summary)
    assert found and int(found.group(2)) > 100, summary


def test_up_record_hands_the_compression_to_the_recorder():
    import argparse

    from tlfm_ros.tools import up as up_tool

    parser = argparse.ArgumentParser()
    up_tool.add_arguments(parser)
    for flags, want in (([], "zstd"), (["--compression", "none"], "none")):
        args = parser.parse_args(["--record", "runs/x", *flags])
        argv = up_tool.node_args(contract.RECORDER, args, "lockstep", [])
        assert f"compression:={want}" in argv
