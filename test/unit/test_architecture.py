"""The layout keeps its rules: no import cycles, no upward imports, the contract typed once,
small modules, and a process loads only the libraries it runs. The layout rules read the source
with ast, so they need neither ROS nor the modules to run; the load rules import the modules in
fresh interpreters."""
import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "tlfm_ros"
MAX_LINES = 400
#: what no core module may import: ROS, and the layers above the core
ROS_MODULES = ("rclpy", "rcl_interfaces", "builtin_interfaces", "sensor_msgs", "std_msgs",
               "std_srvs", "trajectory_msgs", "rosgraph_msgs", "diagnostic_msgs",
               "visualization_msgs", "geometry_msgs", "foxglove")
UPPER = ("tlfm_ros.ros", "tlfm_ros.nodes", "tlfm_ros.tools", "tlfm_ros.cli")
#: the ROS side and the command line; everything else under tlfm_ros/ is the core
NOT_CORE = UPPER


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports(path: Path) -> set[str]:
    """Every module a file imports, at any depth (function-level imports included)."""
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return found


def internal(path: Path) -> set[str]:
    """The tlfm_ros modules a file imports (a name imported from a package counts as the
    module of that name when there is one, else as the package)."""
    out = set()
    for name in imports(path):
        while name and name not in MODULES:
            name = name.rpartition(".")[0]
        if name.startswith("tlfm_ros") and name != "tlfm_ros":
            out.add(name)
    return out


def under(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_no_import_cycles():
    graph = {m: internal(p) - {m} for m, p in MODULES.items()}
    # a package's __init__ importing its own submodules is how packages re-export: not a cycle
    graph = {m: {d for d in deps if not (MODULES[m].name == "__init__.py" and d.startswith(m + "."))}
             for m, deps in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycle = stack[stack.index(d):] + [d]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if d in graph and state.get(d) is None:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if state.get(m) is None:
            visit(m)


def test_core_imports_no_ros_and_nothing_above_it():
    bad = {name: sorted(i for i in imports(MODULES[name])
                        if under(i, ROS_MODULES) or under(i, UPPER))
           for name in MODULES if not under(name, NOT_CORE)}
    assert not {k: v for k, v in bad.items() if v}, "core modules import ROS or the layers above"


def test_nodes_never_import_the_simulator_or_the_tools():
    above = ("tlfm_ros.offline", "tlfm_ros.tools", "tlfm_ros.cli")
    bad = {name: sorted(i for i in internal(MODULES[name]) if under(i, above))
           for name in MODULES if under(name, ("tlfm_ros.nodes", "tlfm_ros.ros"))}
    assert not {k: v for k, v in bad.items() if v}


def test_modules_are_small():
    lines = {str(path.relative_to(ROOT)): len(path.read_text().splitlines())
             for path in MODULES.values()}
    assert not {k: n for k, n in lines.items() if n > MAX_LINES}, f"over {MAX_LINES} lines"


# --- the contract is typed once ----------------------------------------------------------

CONTRACT = PACKAGE / "contract.py"
TOPIC = re.compile(r"(^|[\s'\"(=])/tlfm(/|$)")
SCANNED = [p for d in ("tlfm_ros", "bench", "launch") for p in sorted((ROOT / d).rglob("*.py"))
           if p != CONTRACT]


def _docstrings(tree) -> set[int]:
    """ids of the string constants that are docstrings (prose may name a topic)."""
    ids = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            ids.add(id(body[0].value))
    return ids


def contract_literals(path: Path, root: Path = ROOT) -> list[str]:
    """Topic names and the ns-per-second constant typed as literals in code."""
    tree = ast.parse(path.read_text())
    docs = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Constant) or id(node) in docs:
            continue
        v = node.value
        topic = isinstance(v, str) and (TOPIC.search(v) is not None or v in ("/clock", "/diagnostics"))
        ns = isinstance(v, (int, float)) and not isinstance(v, bool) and v == 1_000_000_000
        if topic or ns:
            found.append(f"{path.relative_to(root)}:{node.lineno}: {v!r}")
    return found


def test_contract_strings_live_in_the_contract_module():
    found = [hit for p in SCANNED for hit in contract_literals(p)]
    assert not found, "contract strings outside tlfm_ros/contract.py:\n" + "\n".join(found)


def test_the_scan_finds_literals_in_code_not_in_docstrings(tmp_path):
    f = tmp_path / "x.py"
    f.write_text('"""Doc naming /tlfm/joint_states."""\nT = "/tlfm/joint_states"\n'
                 'N = 1e9\nM = f"{T}/x"\nC = "/clock"\n')
    hits = contract_literals(f, tmp_path)
    assert [h.split(":")[1] for h in hits] == ["2", "3", "5"]


def test_subcommands_do_not_import_the_command_line_above_them():
    bad = [name for name in MODULES
           if under(name, ("tlfm_ros.tools",)) and "tlfm_ros.cli" in internal(MODULES[name])]
    assert not bad, "these import tlfm_ros.cli"


def test_ros_helpers_never_import_the_nodes():
    """ros/ is what the nodes are built from: it never reaches up into a node."""
    bad = {name: sorted(i for i in internal(MODULES[name]) if under(i, ("tlfm_ros.nodes",)))
           for name in MODULES if under(name, ("tlfm_ros.ros",))}
    assert not {k: v for k, v in bad.items() if v}


def test_the_package_root_holds_only_the_command_and_the_contract():
    """Every other module sits in the folder of its layer (core, model, control, offline,
    graph, ros, nodes, bag, report, ...), so a reader finds a piece by its folder."""
    loose = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert loose == ["__init__.py", "cli.py", "contract.py"]


# --- a process loads what it runs ----------------------------------------------------------
# Every graph start pays each node's start-up (docs/performance.md, "start-up"): numba
# (≈0.3 s of CPU, scipy.linalg with it) only where a kernel runs, scipy.linalg (≈0.2 s) where a
# Riccati equation is solved, scipy.optimize (≈0.25 s more) in no node; plotting and dataframes
# never in a node.

NEVER_IN_A_NODE = ("matplotlib", "dask", "pyarrow", "pandas")
#: process -> (what it runs, Python; the libraries it must not have loaded afterwards)
LEAN = {
    # the mixer converts torques to volts: the motor model only
    "mixer": ("import numpy as np\nimport tlfm_ros.nodes.mixer\n"
              "from tlfm_ros.core import params\nfrom tlfm_ros.model.sensors import Amplifier\n"
              "Amplifier(params.load()).mix(np.ones(2), np.ones(2), np.zeros(2))",
              ("numba", "scipy", *NEVER_IN_A_NODE)),
    # the reference node steps the generator in Python
    "reference": ("import tlfm_ros.nodes.reference\nfrom tlfm_ros.core import params, reference\n"
                  "reference.for_loop(params.load()).step()",
                  ("numba", "scipy", *NEVER_IN_A_NODE)),
    # the recorder writes a bag: not the reader, not the model
    "recorder": ("import tlfm_ros.nodes.recorder\nfrom tlfm_ros import bag\nbag.BagWriter",
                 ("numba", "scipy", "rosbags.highlevel", *NEVER_IN_A_NODE)),
    # the loop nodes that run kernels: numba, but no scipy.optimize (the modes' roots are
    # numpy's) and nothing for plots
    "kernels": ("\n".join(f"import tlfm_ros.nodes.{n}" for n in
                          ("plant", "fast_controller", "slow_controller", "player", "viz")),
                ("scipy.optimize", *NEVER_IN_A_NODE)),
    # the plant's model, built: its modes solved, its kernels dispatched
    "model": ("from tlfm_ros.core import params\nfrom tlfm_ros.model.plant import Plant\n"
              "Plant(params.load()).step(__import__('numpy').zeros(2))",
              ("scipy.optimize", *NEVER_IN_A_NODE)),
    # `tlfm` itself, before a subcommand is imported
    "cli": ("import tlfm_ros.cli", ("numba", "scipy", "rclpy", *NEVER_IN_A_NODE)),
}


def start_probe(code: str, names) -> subprocess.Popen:
    """A fresh interpreter (the test's own imports would hide what a process loads) that runs
    ``code``, then prints which of ``names`` (modules, dotted or not) are in sys.modules."""
    probe = f"{code}\nimport sys\nprint(' '.join(n for n in {tuple(names)!r} if n in sys.modules))"
    return subprocess.Popen([sys.executable, "-c", probe], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def loaded(proc: subprocess.Popen, what: str) -> list[str]:
    """The names a :func:`start_probe` printed (it must have run to the end)."""
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, f"{what}: {err}"
    return out.split()


def test_each_process_loads_only_the_libraries_it_runs():
    probes = {name: start_probe(code, banned) for name, (code, banned) in LEAN.items()}
    found = {name: names for name, proc in probes.items() if (names := loaded(proc, name))}
    assert not found, f"loaded where nothing runs them: {found}"


def test_the_load_probe_sees_a_library_that_is_loaded():
    assert "numba" in loaded(start_probe("import tlfm_ros.model.kernels", ("numba",)), "kernels")
