"""colcon builds the package the way `ros2 run` and `ros2 launch` expect (ament_python)."""
import configparser
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import rosgraph

pytestmark = [pytest.mark.graph, pytest.mark.slow]

REPO = rosgraph.REPO
COLCON = Path(sys.executable).parent / "colcon"
SOURCES = ["setup.py", "setup.cfg", "package.xml", "resource", "tlfm_ros", "config", "launch",
           "layouts"]
STARTUP_S = 120.0
PYLIB = f"lib/python{sys.version_info.major}.{sys.version_info.minor}/site-packages"


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    """A workspace with a copy of the package in src/tlfm_ros, built by colcon."""
    if not COLCON.exists():
        pytest.skip(f"no colcon at {COLCON}")
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / "tlfm_ros"
    src.mkdir(parents=True)
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(REPO / name, src / name)
    env = dict(os.environ, PATH=f"{COLCON.parent}{os.pathsep}{os.environ['PATH']}")
    started = time.monotonic()
    build = subprocess.run(
        [str(COLCON), "build", "--base-paths", "src"],
        cwd=ws, env=env, capture_output=True, text=True, timeout=600,
    )
    print(f"colcon build: {time.monotonic() - started:.1f} s")
    assert build.returncode == 0, build.stdout + build.stderr
    return ws


def prefix(ws):
    """colcon's default isolated layout: install/<package>/."""
    return ws / "install" / "tlfm_ros"


def console_scripts(ws):
    """The console_scripts colcon installed, from the installed egg-info."""
    (info,) = (prefix(ws) / PYLIB).glob("tlfm_ros-*.egg-info")
    entry_points = configparser.ConfigParser()
    entry_points.read(info / "entry_points.txt")
    return dict(entry_points["console_scripts"])


def test_ament_index_finds_package(ws, monkeypatch):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    assert (prefix(ws) / "share/ament_index/resource_index/packages/tlfm_ros").is_file()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix(ws)))
    assert Path(get_package_prefix("tlfm_ros")) == prefix(ws)
    assert Path(get_package_share_directory("tlfm_ros")) == prefix(ws) / "share/tlfm_ros"


def test_every_console_script_is_an_executable(ws):
    scripts = console_scripts(ws)
    assert set(rosgraph.setup_nodes()) <= set(scripts)
    for name in scripts:
        exe = prefix(ws) / "lib/tlfm_ros" / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe


def test_data_files_installed(ws):
    share = prefix(ws) / "share/tlfm_ros"
    assert (share / "package.xml").is_file()
    for pattern in ("config/*.yaml", "launch/*.py", "layouts/*.json", "layouts/*.xml"):
        for source in REPO.glob(pattern):
            installed = share / source.relative_to(REPO)
            assert installed.read_bytes() == source.read_bytes(), installed
    assert (share / "config/tlfm.yaml").is_file()


def _own_parameters(name, ws):
    """What the bag nodes need besides the config: a bag to write, or one to play (looped)."""
    if name == "recorder":
        return f" -p out:={ws}/recorded"
    if name == "player":
        from tlfm_ros import bag
        path = ws / "to_play"
        if not path.exists():
            with bag.BagWriter(path) as writer:
                writer.add_topic("/tlfm/joint_states", bag.JOINT_STATE)
                for k in range(100):
                    writer.write("/tlfm/joint_states", k * 10_000_000,
                                 bag.joint_state(k * 10_000_000, ["joint_1", "joint_2"], [0.0, 0.0]))
        return f" -p bag:={path} -p loop:=true"
    if name in ("example_driver", "quanser_driver"):   # hardware keeps real time
        return " -p loop.mode:=realtime"
    return ""


#: started from the installed copy in `make test`: the managed plant (its numba kernels, loaded
#: for the installed copy), the player (a bag) and the viz node (its Foxglove server); the others
#: run the same installed wrapper and package code (test_every_console_script_is_an_executable
#: checks each is installed), so their start is under `make test-all` (slow_e2e)
STARTED_IN_MAKE_TEST = ("plant", "player", "viz")
UP_S = 2.0   # s each node must stay up after joining


def seeded_numba_cache(ws, tmp):
    """A NUMBA_CACHE_DIR holding this checkout's compiled kernels (`make venv`'s precompile)
    under the installed copy's names: numba keys a kernel's cache by its source file's folder
    and checks it against the file's content (sha256), so the installed copy of the same
    sources loads them instead of compiling from scratch (≈15 s for the plant; compiling is
    covered by tlfm_ros.offline.precompile and test_first_hour's first-sim test). Also keeps
    every run from adding a folder per workspace to the venv's cache. A kernel not found there
    is compiled as before, into this folder."""
    from numba.core.caching import UserProvidedCacheLocator as Locator

    cache = tmp / "numba-cache"
    cache.mkdir()
    source = Path(os.environ.get("NUMBA_CACHE_DIR", ""))
    installed = prefix(ws) / PYLIB / "tlfm_ros"
    for folder in (REPO / "tlfm_ros", *(REPO / "tlfm_ros").rglob("*/")):
        marker = folder / "__init__.py"
        have = source / Locator.get_suitable_cache_subpath(str(marker))
        if source.name and have.is_dir():
            twin = installed / folder.relative_to(REPO / "tlfm_ros") / "__init__.py"
            shutil.copytree(have, cache / Locator.get_suitable_cache_subpath(str(twin)))
    return cache


def start_installed_nodes(ws, ros_env, procs, probe, tmp_path, names):
    """What `ros2 run tlfm_ros <name>` runs, for each of names started at once: each joins the
    graph, stays up UP_S, exits 0 on SIGINT with no traceback (each judged on its own)."""
    env = dict(ros_env, NUMBA_CACHE_DIR=str(seeded_numba_cache(ws, tmp_path)))
    params = prefix(ws) / "share/tlfm_ros/config/tlfm.yaml"
    started = {}
    for name in names:
        module = prefix(ws) / PYLIB / "tlfm_ros/nodes" / name
        assert module.with_suffix(".py").is_file() or (module / "__init__.py").is_file(), name
        command = (
            f"source {ws}/install/setup.bash && exec {prefix(ws)}/lib/tlfm_ros/{name}"
            f" --ros-args --params-file {params}{_own_parameters(name, ws)}"
        )
        node_env = env
        if name == "quanser_driver":   # its board: the test double of quanser.hardware
            node_env = dict(env, PYTHONPATH=f"{REPO / 'test/hil_double'}:{env['PYTHONPATH']}")
        started[name] = procs.start([str(REPO / "scripts/private-net"), "bash", "-c", command],
                                    node_env)
    deadline = time.monotonic() + STARTUP_S
    for name, proc in started.items():
        joined = probe.wait_for_node(name, timeout=max(0.0, deadline - time.monotonic()),
                                     topic_prefix="/tlfm/")
        assert proc.popen.poll() is None, f"{name} exited early:\n{proc.stderr()}"
        assert joined, f"{name} has no /tlfm topic after {STARTUP_S} s:\n{proc.stderr()}"
    time.sleep(UP_S)   # each has joined: now it must stay up
    for name, proc in started.items():
        assert proc.popen.poll() is None, f"{name} exited:\n{proc.stderr()}"
    for proc in started.values():
        proc.send(signal.SIGINT)
    for name, proc in started.items():
        assert proc.popen.wait(30) == 0, f"{name}: {proc.stderr()}"
        assert "Traceback" not in proc.stderr(), f"{name}: {proc.stderr()}"


def test_installed_nodes_start(ws, ros_env, procs, probe, tmp_path):
    """The plant, the player and the viz node as installed, started together."""
    start_installed_nodes(ws, ros_env, procs, probe, tmp_path, STARTED_IN_MAKE_TEST)


@pytest.mark.slow_e2e   # the same wrapper and code as test_installed_nodes_start's
def test_the_other_installed_nodes_start(ws, ros_env, procs, probe, tmp_path):
    others = [name for name in rosgraph.setup_nodes() if name not in STARTED_IN_MAKE_TEST]
    start_installed_nodes(ws, ros_env, procs, probe, tmp_path, others)
