"""The acceptance check of "bring your own controller": docs/controllers.md's walkthrough ("From
an empty directory to your law in the graph") run as written, on the example plugin copied out
of the repository under a new name, with no file of tlfm_ros changed.

Each ```sh block of the walkthrough runs in bash with ``my_pid`` renamed to NAME, ``.venv/bin/``
replaced by this Python, from a stand-in checkout in tmp (holding examples/controller_plugin, so
``../`` is tmp too). The one block not run as written is the install: the copy goes in with
``pip install --no-deps --no-build-isolation --no-index --target SITE`` and SITE on the
children's PYTHONPATH (offline, and the project's environment stays as it was). Checked: the
copy is renamed in its three places; its own tests pass; ``tlfm controllers`` lists it; ``tlfm
sim`` runs it with a gain set by ``--set``; ``tlfm analyze --json`` has ``max_real`` with the
law's integrator among the states; ``tlfm up --mode lockstep --record`` gives a bag equal to the
``tlfm sim`` run's bit for bit; ``tlfm sweep`` runs it by name, and again after its code changed.
"""
import hashlib
import json
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from tlfm_ros import bag
from tlfm_ros.core import params
from tlfm_ros.model import TLFM
from tlfm_ros.sweep import store
from tlfm_ros.core.timeseries import read_bag

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = Path("examples") / "controller_plugin"
DOC = REPO / "docs" / "controllers.md"
HEADING = "## From an empty directory to your law in the graph\n"
NAME = "accept_pid"     # the walkthrough's my_pid, renamed (my_pid may be installed already)
DASHED = NAME.replace("_", "-")
STEPS = 1001            # samples of the walkthrough's 1 s runs
TIMEOUT_S = 240         # one block, on a loaded 2-core machine


def walkthrough() -> list[str]:
    """The ```sh blocks of the walkthrough, renamed and pointed at this Python."""
    section = DOC.read_text().split(HEADING, 1)[1].split("\n## ", 1)[0]
    tools = {"python": shlex.quote(sys.executable),
             "tlfm": f"{shlex.quote(sys.executable)} -m tlfm_ros.cli"}
    return [re.sub(r"(?<![\w/])\.venv/bin/(python|tlfm)\b", lambda m: tools[m.group(1)],
                   b.replace("my_pid", NAME).replace("my-pid", DASHED))
            for b in re.findall(r"```sh\n(.*?)```", section, re.S)]


def block(blocks, pattern) -> str:
    found = [b for b in blocks if re.search(pattern, b)]
    assert len(found) == 1, f"{pattern!r}: {len(found)} blocks of the walkthrough"
    return found[0]


def tree_digest(root: Path) -> str:
    """A hash of tlfm_ros's sources and configs (no caches)."""
    h = hashlib.sha256()
    for path in sorted([*(root / "tlfm_ros").rglob("*.py"), *(root / "config").rglob("*.yaml"),
                        root / "setup.py"]):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def bits(a):
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def test_the_walkthrough_installs_a_renamed_example_and_runs_it_everywhere(tmp_path, ros_env,
                                                                           procs):
    before = tree_digest(REPO)
    work = tmp_path / "checkout"                  # where the walkthrough's commands run
    shutil.copytree(REPO / EXAMPLE, work / EXAMPLE, ignore=shutil.ignore_patterns(
        "build", "*.egg-info", "__pycache__", ".pytest_cache"))
    site, pkg = tmp_path / "site", tmp_path / DASHED
    env = {**ros_env, "PYTHONPATH": f"{site}:{ros_env['PYTHONPATH']}"}

    def start(script):
        """Start a block in bash from ``work``."""
        return procs.start(["bash", "-euo", "pipefail", "-c", f"cd {work}\n{script}"], env)

    def finish(proc, timeout=TIMEOUT_S):
        """Wait for a started block; (exit code, stdout, stderr)."""
        t0 = time.monotonic()
        proc.popen.wait(timeout=timeout)
        wall.append((proc.argv[-1].splitlines()[1][:70], time.monotonic() - t0))
        return proc.popen.returncode, proc.stdout(), proc.stderr()

    def sh(script):
        return finish(start(script))

    wall = []   # (the block's first line, s waited for it)

    blocks = walkthrough()
    assert len(blocks) == 8, blocks

    # 1. the copy, renamed in the three places the registry needs
    code, out, err = sh(block(blocks, r"^mkdir "))
    assert code == 0, err
    project = (pkg / "pyproject.toml").read_text()
    assert f'name = "tlfm-{DASHED}"' in project, project
    assert f'{NAME} = "tlfm_{NAME}.law:JointPid"' in project, project
    assert f'name = "{NAME}"' in (pkg / f"tlfm_{NAME}" / "law.py").read_text()
    assert not list(pkg.rglob("*joint_pid*")) and "joint_pid" not in project

    # 2. installed (offline, into SITE: see the module docstring)
    assert re.fullmatch(rf"\S+ -m pip install -e \.\./{DASHED}\n", block(blocks, "pip install"))
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--no-build-isolation", "--no-index", "--target", str(site),
                           str(pkg)], env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-3000:]

    # 3.-6. started together, checked in turn: the blocks after the install do not depend on
    # each other but for runs/ (sim makes it; the sweep block writes its file there, so it
    # starts once the sim is done) and the sweep's second run (after the first); lockstep gives
    # the same bits however loaded the machine is
    up = start(block(blocks, "cli up "))
    own_tests = start(block(blocks, "-m pytest"))
    listed = start(block(blocks, "cli controllers"))
    simulated = start(block(blocks, "cli sim "))
    analyzed = start(block(blocks, "cli analyze "))

    # 3. its own tests
    code, out, err = finish(own_tests)
    assert code == 0 and re.search(r"\b\d+ passed in\b", out) and "failed" not in out, \
        out[-3000:] + err[-2000:]

    # 4. listed, with its parameters under its new name, nothing left out
    code, out, err = finish(listed)
    assert code == 0, err[-2000:]
    assert f"  {NAME} (whole, reads delta) tlfm_{NAME}.law.JointPid [{NAME}:" in out, out
    for key in ("kp", "kd", "ki", "torque_limit"):
        assert f"controller.{NAME}.{key} = " in out, key
    assert "left out" not in out + err, out + err

    # 5. offline, with a gain set on the command line; linearised with its integrator
    code, out, err = finish(simulated)
    assert code == 0 and f"{NAME} / paper: 1 s simulated" in out, err[-3000:]
    sweep_block = block(blocks, "cli sweep ")
    swept = start(sweep_block)
    sim = work / "runs" / NAME
    effective = yaml.safe_load((sim / "params.yaml").read_text())["/**"]["ros__parameters"]
    assert effective["controller"][NAME]["ki"] == [50.0, 10.0]
    code, out, err = finish(analyzed)
    assert code == 0, err[-3000:]
    result = json.loads(out)
    assert result["controller"] == NAME and isinstance(result["max_real"], float)
    N = TLFM(params.load()).N
    assert all(len(row["sampled"]) == 2 * N + 2 for row in result["grid"])
    assert result["stable"] and result["max_real"] < 0.0

    # 6. the lockstep graph, recorded: the bag equals the tlfm sim run bit for bit
    code, out, err = finish(up)
    assert code == 0 and "tlfm up: lockstep; 1000 steps" in err, err[-3000:]
    graph = read_bag(work / "runs" / f"{NAME}_up.bag")
    offline = read_bag(sim / bag.RUN_BAG)
    common = set(graph) & set(offline) - {"t"}
    assert {"theta_1", "theta_dot_2", "tau_f_1", "tau_f_2", "v_1", "v_2", "tip_2"} <= common
    assert len(graph["t"]) == len(offline["t"]) == STEPS
    for column in sorted(common):
        assert np.array_equal(bits(graph[column]), bits(offline[column])), column
    assert np.abs(graph["tau_f_1"]).max() > 0.1 and not np.any(graph["tau_s_1"])  # τ: the law's

    # 7. a sweep by name (started above); once the law's code changes, the same command
    # computes it anew
    code, out, err = finish(swept)
    assert code == 0 and "2 cases run (2 ok), 0 already done" in out, out + err[-3000:]
    out_dir = work / "runs" / f"{NAME}_sweep"
    first = store.read(out_dir)
    assert list(first["controller"]) == [NAME] * 2 and list(first["outcome"]) == ["ok"] * 2
    assert all(first["stable"])
    installed = site / f"tlfm_{NAME}" / "law.py"
    installed.write_text(installed.read_text() + "# edited\n")
    code, out, err = sh(sweep_block)
    assert code == 0 and "2 cases run (2 ok), 0 already done" in out, out + err[-3000:]
    again = store.read(out_dir)
    new = [k for k, i in enumerate(again["case_id"]) if i not in set(first["case_id"])]
    assert len(set(again["case_id"])) == 4 and len(new) == 2
    old = np.argsort(first["loop.command_delay"])
    new = np.array(new)[np.argsort(again["loop.command_delay"][new])]
    for key in ("rms_error_1_rad", "max_error_2_rad", "max_real"):   # the same law's numbers
        assert np.array_equal(again[key][new], first[key][old]), key

    assert tree_digest(REPO) == before, "a file of tlfm_ros changed"
    print("\n" + "\n".join(f"{s:6.1f} s  {what}" for what, s in wall))
