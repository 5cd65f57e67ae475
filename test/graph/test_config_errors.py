"""A bad parameter file stops every node executable and the tools at once: exit code 2, one
`error:` line on stderr naming the file and the key, no traceback, nothing left running."""
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import rosgraph
from tlfm_ros.tools import launcher


NODES = ("plant", "reference", "slow_controller", "fast_controller", "mixer")
BIN = Path(sys.executable).parent
WAVE = 10  # processes started at once


def node_command(node, args):
    """The installed console script (setup.py), else the command `tlfm up` runs."""
    exe = BIN / node
    return [str(exe), *args] if exe.is_file() else launcher.node_argv(node, args)

# name -> (file body or None for a missing file, what the error line must name)
BAD = {
    "negative_mass": ("arm:\n  link_1:\n    mass: -0.15\n",
                      ("arm.link_1.mass", "-0.15", "outside the allowed range")),
    "unknown_key": ("arm:\n  link_2:\n    colour: red\n",
                    ("unknown parameter arm.link_2.colour",)),
    "wrong_type": ("loop:\n  rate: fast\n", ("loop.rate", "expected a number", "'fast'")),
    "missing_file": (None, ("Couldn't parse params file",)),
}


def write_bad(tmp_path, case):
    body, _ = BAD[case]
    path = tmp_path / f"{case}.yaml"
    if body is not None:
        indented = "".join(f"    {line}\n" for line in body.splitlines())
        path.write_text("/**:\n  ros__parameters:\n" + indented)
    return path


def check_failure(rc, stderr, path, needles, what):
    """rc 2, no traceback, exactly one `error:` line naming the file and the key."""
    assert rc == 2, f"{what}: exit code {rc}, stderr {stderr[-2000:]!r}"
    assert "Traceback" not in stderr, f"{what}: {stderr}"
    errors = [ln for ln in stderr.splitlines() if "error:" in ln]
    assert len(errors) == 1, f"{what}: {stderr!r}"
    line = errors[0]
    assert str(path) in line, f"{what}: file not named in {line!r}"
    for needle in needles:
        assert needle in line, f"{what}: {needle!r} not in {line!r}"
    # anything else on stderr is rcl's own log line for a file it cannot open
    others = [ln for ln in stderr.splitlines() if ln.strip() and ln != line]
    assert all(ln.startswith("[ERROR] [") and "[rcl]" in ln for ln in others), f"{what}: {others}"
    return line


#: every node with one bad file, the plant with every bad file (the validation is one, in
#: params.py: every case of it reaches each node the same way); every node with every file
#: (20 processes) under `make test-all`
SOME = [(case, node) for case in BAD for node in NODES if case == "negative_mass" or node == "plant"]
ALL = [(case, node) for case in BAD for node in NODES]


@pytest.mark.parametrize("pairs", [pytest.param(SOME, id="each-node-each-case"),
                                   pytest.param(ALL, id="all", marks=pytest.mark.slow_e2e)])
def test_every_node_exits_2_on_a_bad_params_file(tmp_path, procs, pairs):
    runs = [(case, node, write_bad(tmp_path, case)) for case, node in pairs]
    lines = {}
    for first in range(0, len(runs), WAVE):  # a wave at a time: each start costs ~2 CPU-s
        started = []
        domains = rosgraph.fresh_domains(WAVE)   # each alone in a domain: they never meet
        for i, (case, node, path) in enumerate(runs[first:first + WAVE]):
            argv = ["--ros-args", "--params-file", str(path), "-p", "use_sim_time:=true"]
            env = rosgraph.make_env(domain_id=domains[i])
            started.append((case, node, path, procs.start(node_command(node, argv), env)))
        for case, node, path, proc in started:
            try:
                rc = proc.popen.wait(timeout=120)
            except subprocess.TimeoutExpired:
                proc.stop(signal.SIGKILL)
                pytest.fail(f"{node}/{case} still running after 120 s: {proc.stderr()[-2000:]!r}")
            lines[case, node] = check_failure(rc, proc.stderr(), path, BAD[case][1],
                                              f"{node}/{case}")
            assert proc.stdout() == "", proc.stdout()
    for case in BAD:
        print(f"\n{case}: {lines[case, 'plant']}", end="")
    print()


#: `tlfm sim` with every bad file; `tlfm up` (the same validation, params.py, before anything
#: starts) with a bad value and a missing file in `make test`, the other two under slow_e2e
TOOL_RUNS = [("sim", case) for case in BAD] + [("up", "negative_mass"), ("up", "missing_file")]
MORE_TOOL_RUNS = [("up", "unknown_key"), ("up", "wrong_type")]
SYNTAX = "syntax"   # a YAML syntax error, for `tlfm sim`


def tool_argv(tmp_path, command, case):
    """(argv of `tlfm COMMAND` on the bad file of case, the file, its output folder)."""
    if case == SYNTAX:
        path = tmp_path / "syntax.yaml"
        path.write_text("/**:\n  ros__parameters:\n    loop: [rate: 3\n")
    else:
        path = write_bad(tmp_path / command, case)
    out = tmp_path / command / f"{case}-out"
    extra = ["--out", str(out)] if command == "sim" else ["--run-dir", str(out)]
    return ([sys.executable, "-m", "tlfm_ros.cli", command, "--config", str(path),
             "--duration", "0.1", *extra], path, out)


@pytest.mark.parametrize("runs", [
    pytest.param(TOOL_RUNS + [("sim", SYNTAX)], id="make-test"),
    pytest.param(MORE_TOOL_RUNS, id="more", marks=pytest.mark.slow_e2e)])
def test_tlfm_tools_exit_2_on_a_bad_config(tmp_path, procs, runs):
    """Every run started at once (a process each, ≈1.5 CPU-s of imports), each judged on its
    own exit code and line; a YAML syntax error is one line naming the file and the line."""
    (tmp_path / "sim").mkdir()
    (tmp_path / "up").mkdir()
    started = []
    for command, case in runs:
        argv, path, out = tool_argv(tmp_path, command, case)
        started.append((command, case, path, out, procs.start(argv, dict(os.environ))))
    for command, case, path, out, proc in started:
        what = f"tlfm {command}/{case}"
        try:
            rc = proc.popen.wait(timeout=120)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{what} still running after 120 s: {proc.stderr()[-2000:]!r}")
        if case == SYNTAX:
            needles = ("not valid YAML", "line 3")
        else:
            needles = BAD[case][1] if BAD[case][0] is not None else ("no such config file",)
        line = check_failure(rc, proc.stderr(), path, needles, what)
        assert line.startswith(f"tlfm {command}: error: {path}: "), what
        assert not out.exists(), f"{what}: nothing is written for a config that does not validate"
