"""README.md's command blocks are the tested truth: every command in them is run, as written
but with short durations, in a fresh directory (runs/ relative to it, config/ the repo's), and
each must succeed and say what the README says it does.

Two module-scoped runs serve every test here, each in a directory of its own, in phases that
keep what each command reads before it (AFTER). The offline run: the offline commands and the
lockstep graphs two at a time (two cores; no two graphs at once, they share the domain); it
meets no deadline, so `make test` runs it beside other tests. The realtime run (its tests are
marked realtime: `make test` runs them alone): the realtime graphs one at a time (they judge
their own deadlines), then what reads the realtime run, two at a time.
Reductions, all in SHORTER: durations cut, `tlfm reproduce` on the default assumption set only
(test_reproduce covers the others), the sweep on the README's spec cut to 2 x 2 cases of one
controller (same keys, same criteria). Commands the README gives without a duration (the live
view, the namespace, the driver pair) run until a Ctrl-C, as a user stops them. The Quanser
commands (quanser_driver, rig-check) run on the test double of Quanser's board
(test/hil_double), as test_quanser_driver does: quanser_driver alone until it is ready, then a
Ctrl-C (its closed loop with `tlfm up --config quanser_hil`: test_quanser_driver). `make test`
is this suite: not run from inside it. A README command this module does not know fails the
test.
"""
import re
import signal
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

import rosgraph

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
WAIT_S = 120.0   # start-up of a graph's processes on a loaded 2-core machine
ALLOWANCE_S = 60.0   # a timed graph run's start-up and stopping on top of its duration
DOUBLE = REPO / "test" / "hil_double"   # Quanser's quanser.hardware, doubled on the plant model


def readme_commands() -> list[str]:
    """Every command of README.md's shell blocks (fenced without a language), comments cut,
    `a ; b` split, the .venv/bin/ prefix dropped, in order."""
    out = []
    for lang, body in re.findall(r"```(\w*)\n(.*?)```", README.read_text(), re.S):
        if lang:
            continue   # the Python API block
        for line in body.splitlines():
            line = re.split(r"\s+#", line)[0].strip()
            out += [c.strip().removeprefix(".venv/bin/") for c in line.split(" ; ") if c.strip()]
    return out


#: README command -> the command run (durations cut, the reductions of the module docstring)
SHORTER = {
    "make demo": "tlfm demo --out runs/demo --duration 1",
    "tlfm sim --controller composite --scenario impulse --duration 20 --out runs/imp":
        "tlfm sim --controller composite --scenario impulse --duration 6 --out runs/imp",
    "tlfm sim --controller slow-only --scenario impulse --duration 20 --out runs/slow":
        "tlfm sim --controller slow-only --scenario impulse --duration 6 --out runs/slow",
    "tlfm reproduce --out runs/claims": "tlfm reproduce --out runs/claims --duration 4 --sets default",
    "tlfm up --mode realtime --duration 10 --out runs/rt":
        "tlfm up --mode realtime --duration 3 --out runs/rt",
    "tlfm up --mode realtime --duration 10 --rt-priority 50":
        "tlfm up --mode realtime --duration 2 --rt-priority 50",
    "tlfm up --mode realtime --duration 10 --compose": "tlfm up --mode realtime --duration 3 --compose",
    "tlfm up --mode lockstep --config quanser --duration 5 --out runs/q":
        "tlfm up --mode lockstep --config quanser --duration 1 --out runs/q",
}
#: run until the text appears on stderr, then SECONDS more, then Ctrl-C
UNTIL_CTRL_C = {
    "tlfm up --mode realtime --foxglove": ("the loop is closed", 2.0),
    "tlfm up --mode realtime --namespace rig2": ("the loop is closed", 2.0),
}
PAIR = ("tlfm up --mode realtime --without plant",
        "example_driver --ros-args --params-file config/rig.yaml -p loop.mode:=realtime "
        "-p autostart:=true")
NOT_RUN = {"make test": "the test suite itself"}
#: run on the board's double: until ready, then SECONDS more, then Ctrl-C (None: to the end)
ON_DOUBLE = {
    "quanser_driver --ros-args --params-file config/quanser_hil.yaml -p autostart:=true":
        ("quanser_driver: ready", 1.0),
    "tlfm rig-check --config quanser_hil": None,
}


@dataclass
class Result:
    code: int
    out: str
    err: str
    wall: float


def _argv(command: str) -> list[str]:
    words = command.split()
    if words[0] == "tlfm":
        return [sys.executable, "-m", "tlfm_ros.cli", *words[1:]]
    if words[0] in ("example_driver", "quanser_driver"):
        script = Path(sys.executable).parent / words[0]
        return ([str(script)] if script.exists() else
                [sys.executable, "-c", f"import sys; from tlfm_ros.nodes.{words[0]} import "
                 "main; sys.exit(main())"]) + words[1:]
    raise AssertionError(f"README command of an unknown program: {command}")


class Runner:
    def __init__(self, cwd: Path, procs, env):
        self.cwd, self.procs, self.env = cwd, procs, env

    def start(self, command: str, env=None):
        return self.procs.start(["/bin/sh", "-c", f'cd "{self.cwd}" && exec "$@"', "sh",
                                 *_argv(command)], env or self.env)

    @staticmethod
    def result(proc, t0) -> Result:
        return Result(proc.popen.returncode, proc.stdout(), proc.stderr(), time.monotonic() - t0)

    def run(self, command: str, timeout: float = 300.0) -> Result:
        t0 = time.monotonic()
        proc = self.start(command)
        proc.popen.wait(timeout=timeout)
        return self.result(proc, t0)

    @staticmethod
    def wait_err(proc, text: str, timeout: float = WAIT_S) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.popen.poll() is None:
            if text in proc.stderr():
                return True
            time.sleep(0.1)
        return text in proc.stderr()

    def until_ctrl_c(self, command: str, text: str, seconds: float) -> Result:
        t0 = time.monotonic()
        proc = self.start(command)
        seen = self.wait_err(proc, text)
        time.sleep(seconds if seen else 0.0)
        proc.send(signal.SIGINT)
        proc.popen.wait(timeout=60)
        return self.result(proc, t0)

    def on_double(self, command: str) -> Result:
        """``command`` with the board's double importable as quanser.hardware; the double's
        record of every call it got goes to <program>_record.json."""
        env = dict(self.env, PYTHONPATH=f"{DOUBLE}:{self.env['PYTHONPATH']}",
                   QUANSER_DOUBLE_RECORD=str(self.cwd / f"{command.split()[0]}_record.json"))
        if ON_DOUBLE[command] is None:
            t0 = time.monotonic()
            proc = self.start(command, env)
            proc.popen.wait(timeout=300)
            return self.result(proc, t0)
        text, seconds = ON_DOUBLE[command]
        t0 = time.monotonic()
        proc = self.start(command, env)
        seen = proc.wait_for_output(text, timeout=WAIT_S)
        time.sleep(seconds if seen else 0.0)
        proc.send(signal.SIGINT)
        proc.popen.wait(timeout=60)
        return self.result(proc, t0)

    def pair(self) -> tuple[Result, Result]:
        """`tlfm up --without plant`, then the driver once it says what it needs; Ctrl-C to
        both once the driver has run the loop a while."""
        t0 = time.monotonic()
        up = self.start(PAIR[0])
        self.wait_err(up, "[launch] started mixer")
        driver = self.start(PAIR[1])
        driver.wait_for_output("example_driver: ready", timeout=WAIT_S)
        self.wait_err(driver, "the loop is closed")
        time.sleep(4.0)
        up.send(signal.SIGINT)
        up.popen.wait(timeout=60)
        driver.send(signal.SIGINT)
        driver.popen.wait(timeout=30)
        return self.result(up, t0), self.result(driver, t0)


def shorter_sweep_spec(cwd: Path) -> None:
    """config/ in ``cwd``: the repo's files, the README's sweep spec cut to 2 x 2 cases; data/
    the repo's (the recorded runs `tlfm validate` reads)."""
    (cwd / "data").symlink_to(REPO / "data")
    (cwd / "config" / "sweeps").mkdir(parents=True)
    for f in (REPO / "config").glob("*.yaml"):
        (cwd / "config" / f.name).symlink_to(f)
    spec = yaml.safe_load((REPO / "config" / "sweeps" / "delay-payload.yaml").read_text())
    spec["controllers"] = spec["controllers"][:1]
    spec["grid"] = {k: v[:2] for k, v in spec["grid"].items()}
    spec["duration"] = 4.0
    (cwd / "config" / "sweeps" / "delay-payload.yaml").write_text(yaml.safe_dump(spec))


#: what a command reads that another command writes: it starts after those have ended
AFTER = {
    "tlfm report runs/imp --compare runs/slow": (
        "tlfm sim --controller composite --scenario impulse --duration 20 --out runs/imp",
        "tlfm sim --controller slow-only --scenario impulse --duration 20 --out runs/slow"),
    "tlfm view runs/imp --times 4,5,6": ("tlfm report runs/imp --compare runs/slow",),
    "tlfm sweep-report runs/dp": ("tlfm sweep config/sweeps/delay-payload.yaml --out runs/dp",),
    # not a dependency of data: two graphs in one domain would answer each other's topics
    "tlfm up --mode lockstep --config quanser --duration 5 --out runs/q": ("make demo",),
    "tlfm validate runs/q/run_bag --out runs/val-q": (
        "tlfm up --mode lockstep --config quanser --duration 5 --out runs/q",),
    "tlfm view runs/rt": ("tlfm report runs/rt",),
}
#: what reads the realtime run: run after the realtime graphs
READS_RT = ("tlfm report runs/rt", "tlfm view runs/rt", "tlfm play runs/rt/run_bag --clock",
            "tlfm export runs/rt/run_bag --out runs/csv")


def realtime(command: str) -> bool:
    """A command that starts a realtime graph or the board's driver (judged by its deadlines)."""
    return ("--mode realtime" in command or command in PAIR or command in ON_DOUBLE)


def on_the_clock(command: str) -> bool:
    """A command of the realtime run: a realtime graph, or what reads its bag."""
    return realtime(command) or command in READS_RT


def phases(commands: list[str]) -> list[list[str]]:
    """The README's commands in the three phases of the module docstring, README order in each."""
    return [[c for c in commands if not on_the_clock(c)], [c for c in commands if realtime(c)],
            [c for c in commands if c in READS_RT]]


def run_two_at_a_time(commands: list[str], one) -> dict:
    """{command: one(command)}, two at once; a command of AFTER waits for what it reads (those
    come before it in the list, so a waiting command never holds back its own dependency)."""
    futures = {}
    with ThreadPoolExecutor(max_workers=2) as pool:
        def after(command):
            for dep in AFTER.get(command, ()):
                if dep in futures:
                    futures[dep].result()
            return one(command)
        for command in commands:
            futures[command] = pool.submit(after, command)
    return {c: f.result() for c, f in futures.items()}


def run_readme(tmp_path_factory, commands: list[str]):
    """(cwd, {README command: Result}) of ``commands`` in a fresh directory, in the phases of
    the module docstring (the driver pair's second command runs with its first)."""
    cwd = tmp_path_factory.mktemp("readme")
    shorter_sweep_spec(cwd)
    procs = rosgraph.Processes(tmp_path_factory.mktemp("readme-logs"))
    runner = Runner(cwd, procs, rosgraph.make_env())

    def one(command):
        if command in UNTIL_CTRL_C:
            return runner.until_ctrl_c(command, *UNTIL_CTRL_C[command])
        if command in ON_DOUBLE:
            return runner.on_double(command)
        return runner.run(SHORTER.get(command, command))

    results = {}
    try:
        offline, rt, reads = phases([c for c in commands if c != PAIR[1]])
        results.update(run_two_at_a_time(offline, one))
        for command in rt:
            if command == PAIR[0]:
                results[PAIR[0]], results[PAIR[1]] = runner.pair()
            else:
                results[command] = one(command)
        results.update(run_two_at_a_time(reads, one))
        print("\nREADME commands, wall s: " + "; ".join(f"{r.wall:.0f} {c}"
                                                      for c, r in results.items()))
        return cwd, results
    finally:
        procs.stop_all()


def run_commands() -> list[str]:
    return list(dict.fromkeys(c for c in readme_commands() if c not in NOT_RUN))


@pytest.fixture(scope="module")
def readme_offline(tmp_path_factory):
    """The README's offline commands and lockstep graphs (no deadline to meet: they run beside
    other tests in `make test`'s first phase)."""
    return run_readme(tmp_path_factory, [c for c in run_commands() if not on_the_clock(c)])


@pytest.fixture(scope="module")
def readme_realtime(tmp_path_factory):
    """The README's realtime graphs, the board's driver, and what reads the realtime run
    (marked realtime: `make test` runs them alone)."""
    return run_readme(tmp_path_factory, [c for c in run_commands() if on_the_clock(c)])


def closing(err: str) -> str:
    found = [ln for ln in err.splitlines() if re.match(r"tlfm up: (realtime|lockstep);", ln)]
    assert found, err[-3000:]
    return found[-1]


def plant_summary(err: str) -> dict:
    found = [ln for ln in err.splitlines() if "[tlfm.plant]: summary:" in ln]
    assert found, err[-3000:]
    return dict(kv.split("=") for kv in found[-1].split("summary: ")[1].split())


# --- what each command must say (README's words in the comment after it) -----------------------

def _sim(cwd, r, name, controller):
    assert re.fullmatch(rf"{controller} / impulse: 6 s simulated in [\d.]+ s \([\d.]+x real "
                        rf"time.*\) -> runs/{name}", r.out.strip().splitlines()[-1]), r.out
    for f in ("run_bag/metadata.yaml", "params.yaml", "metrics.json", "timeseries.parquet"):
        assert (cwd / "runs" / name / f).is_file(), f


def _report(cwd, r):   # PNGs + summary.md -> runs/imp/report/
    printed = [Path(p) for p in r.out.split()]
    assert printed[-1] == Path("runs/imp/report/summary.md") and len(printed) > 5
    assert all(p.suffix == ".png" and p.parent == Path("runs/imp/report") for p in printed[:-1])
    assert "slow-only" in (cwd / printed[-1]).read_text()   # the comparison is in it


def _up_ran(r, steps_at_least):
    """The closing line of a realtime run of at least that many steps (its last state goes
    out after a late tick's catch-up: up to MAX_CATCH_UP fewer), said, stopped cleanly."""
    from tlfm_ros.nodes.plant import MAX_CATCH_UP

    line = closing(r.err)
    steps = int(re.search(r"; (\d+) steps at", line).group(1))
    assert steps >= steps_at_least - MAX_CATCH_UP and "fresh" in line, line
    assert "Traceback" not in r.err and "Failed to publish" not in r.err
    starting = r.err.split("the loop is closed")[0]   # before the first command came
    assert "the loop is closed" in r.err, r.err[-3000:]
    assert "no valid command" not in starting, "a timeout said while the graph was starting"
    return line


CHECKS = {
    "make demo": lambda cwd, r: [(cwd / "runs/demo" / f).exists() or pytest.fail(f)
                                 for f in ("run_bag/metadata.yaml", "params.yaml",
                                           "report/summary.md", "report/fig06_tracking.png")],
    "tlfm sim --controller composite --scenario impulse --duration 20 --out runs/imp":
        lambda cwd, r: _sim(cwd, r, "imp", "composite"),
    "tlfm sim --controller slow-only --scenario impulse --duration 20 --out runs/slow":
        lambda cwd, r: _sim(cwd, r, "slow", "slow-only"),
    "tlfm report runs/imp --compare runs/slow": _report,
    "tlfm view runs/imp --times 4,5,6":
        lambda cwd, r: r.out.strip() == "runs/imp/report/arm_3d.png" or pytest.fail(r.out),
    "tlfm analyze --controller paper":   # the findings: the paper's law as printed is unstable
        lambda cwd, r: r.out.splitlines()[-1].startswith("UNSTABLE") or pytest.fail(r.out),
    "tlfm analyze --controller paper --set arm.rotor_2_coupling=opposite":
        lambda cwd, r: r.out.splitlines()[-1].startswith("STABLE") or pytest.fail(r.out),
    "tlfm reproduce --out runs/claims":
        lambda cwd, r: ((cwd / "runs/claims/claims.md").is_file()
                        and (cwd / "runs/claims/claims.json").is_file()) or pytest.fail(r.err),
    "tlfm lyapunov": lambda cwd, r: (re.match(r"reference paper p = .*: largest Lyapunov "
                                              r"exponent [-+][\d.]+ 1/s -> ", r.out)
                                     and re.search(r"\n  period: [\d.]+ s\n", r.out))
                                    or pytest.fail(r.out),
    "tlfm up --mode realtime --duration 10 --out runs/rt":
        lambda cwd, r: (_up_ran(r, 3000), (cwd / "runs/rt/run_bag/metadata.yaml").is_file()
                        or pytest.fail("no bag"), (cwd / "runs/rt/params.yaml").is_file()
                        or pytest.fail("no params")),
    "tlfm report runs/rt": lambda cwd, r: (cwd / "runs/rt/report/summary.md").is_file()
                                          or pytest.fail(r.err),
    "tlfm view runs/rt": lambda cwd, r: r.out.strip() == "runs/rt/report/arm_3d.png"
                                        or pytest.fail(r.out + r.err),
    "tlfm up --mode realtime --duration 10 --rt-priority 50":
        lambda cwd, r: (_up_ran(r, 2000), re.search(r"SCHED_FIFO|normal scheduling", r.err)
                        or pytest.fail(r.err[-2000:])),
    "tlfm up --mode realtime --duration 10 --compose":
        lambda cwd, r: "callback CPU per loop step" in _up_ran(r, 3000) or pytest.fail(r.err),
    "tlfm up --mode realtime --foxglove":
        lambda cwd, r: ("ws://127.0.0.1:8765" in r.err or pytest.fail(r.err[-2000:]),
                        _up_ran(r, 1000)),
    "tlfm up --mode realtime --namespace rig2":
        lambda cwd, r: (_up_ran(r, 1000), "/rig2/sim/modal_state is simulation-only" in r.err
                        or pytest.fail(r.err[-3000:]),
                        "/tlfm/" not in r.err or pytest.fail("a /tlfm/ name under --namespace")),
    PAIR[0]: lambda cwd, r: "tlfm up: realtime; no plant" in closing(r.err) or pytest.fail(r.err),
    PAIR[1]: lambda cwd, r: "example_driver: ready" in r.out or pytest.fail(r.out + r.err),
    "quanser_driver --ros-args --params-file config/quanser_hil.yaml -p autostart:=true":
        lambda cwd, r: _quanser_driver(cwd, r),
    "tlfm rig-check --config quanser_hil":   # the rig's wiring and board watchdog
        lambda cwd, r: (len(re.findall(r"  PASS  ", r.out)) >= 5 and "FAIL" not in r.out)
                       or pytest.fail(r.out + r.err),
    "tlfm play runs/rt/run_bag --clock": lambda cwd, r: None,
    "tlfm export runs/rt/run_bag --out runs/csv":
        lambda cwd, r: any((cwd / "runs/csv").rglob("*.csv")) or pytest.fail(r.out),
    "tlfm sweep config/sweeps/delay-payload.yaml --out runs/dp":
        lambda cwd, r: re.search(r"^sweep: 4 cases run \(", r.out, re.M) or pytest.fail(r.out),
    "tlfm sweep-report runs/dp":
        lambda cwd, r: (cwd / "runs/dp/report/summary.md").is_file() or pytest.fail(r.out),
    "tlfm validate data/quanser-2dsfl --tag fsf --config quanser-identified --out runs/val":
        lambda cwd, r: (r.out.strip().endswith("-> runs/val")
                        and len(re.findall(r"^\w+ +NRMSE [\d.]+ ", r.out, re.M)) == 6
                        and (cwd / "runs/val/validation.json").is_file()) or pytest.fail(r.out),
    "tlfm up --mode lockstep --config quanser --duration 5 --out runs/q":
        lambda cwd, r: (cwd / "runs/q/run_bag/metadata.yaml").is_file() or pytest.fail(r.err),
    "tlfm validate runs/q/run_bag --out runs/val-q":   # the emulator against its own bag
        lambda cwd, r: _against_itself(cwd / "runs/val-q"),
}


def _against_itself(out):
    import json
    signals = json.loads((out / "validation.json").read_text())["signals"]
    assert len(signals) == 6 and all(v["nrmse"] < 1e-9 for v in signals.values()), signals


def _quanser_driver(cwd, r):
    """Ready, then stopped by the Ctrl-C: it sampled the board, had no command (no graph), and
    left zero outputs, the amplifiers disabled and the card closed (the double's record)."""
    import json

    assert "quanser_driver: ready" in r.out, r.out + r.err[-2000:]
    found = re.search(r"quanser_driver: (\d+) samples, \d+ writes, 0 commands, 0 rejected", r.out)
    assert found and int(found.group(1)) > 0, r.out
    calls = json.loads((cwd / "quanser_driver_record.json").read_text())["calls"]
    assert calls[-1]["call"] == "close" and not calls[-1]["enabled"], calls[-3:]
    assert calls[-1]["ao"][:2] == [0.0, 0.0], calls[-1]


def test_this_module_knows_every_readme_command_and_no_other():
    listed = readme_commands()
    assert set(listed) == set(CHECKS) | set(NOT_RUN), (
        f"README commands without a check here: {sorted(set(listed) - set(CHECKS) - set(NOT_RUN))}; "
        f"checks of commands no longer in README: {sorted(set(CHECKS) | set(NOT_RUN) - set(listed))}")
    assert set(SHORTER) | set(UNTIL_CTRL_C) | set(PAIR) <= set(listed)
    assert set(AFTER) | {d for deps in AFTER.values() for d in deps} | set(READS_RT) <= set(listed)
    order = [c for phase in phases(listed) for c in phase]
    for command, deps in AFTER.items():   # what a command reads runs before it
        assert all(order.index(d) < order.index(command) for d in deps), command


@pytest.mark.parametrize("command", [
    pytest.param(c, marks=[pytest.mark.realtime] if on_the_clock(c) else []) for c in run_commands()])
def test_every_readme_command_does_what_it_says(command, request, ros_env):
    cwd, results = request.getfixturevalue("readme_realtime" if on_the_clock(command)
                                           else "readme_offline")
    r = results[command]
    assert r.code == 0, f"{command}: exit {r.code}\n{r.out[-1500:]}\n{r.err[-3000:]}"
    assert "Traceback" not in r.err, r.err[-3000:]
    CHECKS[command](cwd, r)


# --- the items of the first-hour issue, on the same runs ------------------------------------------

@pytest.mark.realtime
def test_readme_driver_pair_closes_the_loop(readme_realtime, ros_env):
    _, results = readme_realtime
    up, driver = results[PAIR[0]], results[PAIR[1]]
    assert "the fast controller runs its observer" in up.err and "/tlfm/tip_deflection" in up.err
    states = float(re.search(r"mixer answering (\d+) states/s", closing(up.err)).group(1))
    found = re.search(r"example_driver: (\d+) samples, (\d+) commands, 0 rejected", driver.out)
    assert found and int(found.group(2)) > 100 and states > 0, (driver.out, closing(up.err))
    print(f"\ndriver pair: {found.group(0)}; tlfm up: mixer answering {states:g} states/s")


@pytest.mark.realtime
def test_readme_realtime_run_is_reported_and_viewed_in_run_time(readme_realtime, ros_env):
    from tlfm_ros.core import timeseries

    cwd, results = readme_realtime
    from tlfm_ros import bag, contract

    run_bag = cwd / "runs/rt/run_bag"
    cols = timeseries.read_bag(run_bag)
    assert cols["t"][0] == 0.0 and 2.0 < cols["t"][-1] < 4.0       # run time, not epoch seconds
    # the reference between its preview points, as the reference node streamed it
    ref = bag.read_arrays(run_bag, {contract.REFERENCE})[contract.REFERENCE]
    states = bag.read_arrays(run_bag, {contract.JOINT_STATES})[contract.JOINT_STATES]["stamp_ns"]
    stamps, first = np.unique(ref["stamp_ns"], return_index=True)
    _, keep = np.unique(states, return_index=True)
    states = states[np.sort(keep)]
    inside = (states >= stamps[0]) & (states <= stamps[-1])
    assert inside.mean() > 0.9 and np.all(np.isfinite(cols["ref_1"][inside]))
    # the plant's clock waited for the recorder: the bag holds the run from its start to its
    # end, 3 s of plant time (its last state may come after a late tick's catch-up) (was
    # test_up's realtime-processes-record combination, judged there by a count of states that
    # a loaded machine's late ticks lower: 1886 of 3000 seen at load 5.6)
    from tlfm_ros.nodes.plant import MAX_CATCH_UP
    span_s = (states[-1] - states[0]) / 1e9
    assert 3.0 - (MAX_CATCH_UP + 1) * 1e-3 <= span_s < 3.0 + 0.01, span_s
    want = np.interp(states[inside] - stamps[0], stamps - stamps[0], ref["positions"][first, 0])
    np.testing.assert_allclose(cols["ref_1"][inside], want, rtol=0, atol=1e-12)
    summary = (cwd / "runs/rt/report/summary.md").read_text()
    length = float(re.search(r"run length ([\d.]+) s", summary).group(1))
    # in run time (the last states may lack a torque); summary.md prints 6 significant digits
    assert 2.0 < length <= cols["t"][-1] + 1e-5
    assert (cwd / "runs/rt/report/arm_3d.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.realtime
def test_readme_timed_realtime_runs_end_on_time(readme_realtime, ros_env):
    """A timed realtime run ends within its allowance (was test_up's realtime combinations)."""
    _, results = readme_realtime
    for command, duration in (("tlfm up --mode realtime --duration 10 --out runs/rt", 3.0),
                              ("tlfm up --mode realtime --duration 10 --compose", 3.0),
                              ("tlfm up --mode realtime --duration 10 --rt-priority 50", 2.0)):
        assert results[command].wall < duration + ALLOWANCE_S, (command, results[command].wall)


@pytest.mark.realtime
def test_readme_figures_agree(readme_realtime, ros_env):
    """The plant's own summary and tlfm up's closing line give the same steps and rate, also
    after a Ctrl-C; composed, every node is charged its own CPU."""
    _, results = readme_realtime
    for command in ("tlfm up --mode realtime --duration 10 --out runs/rt",
                    "tlfm up --mode realtime --foxglove"):
        err = results[command].err
        plant, line = plant_summary(err), closing(err)
        steps, rate = re.search(r"; (\d+) steps at ([\d.]+) Hz", line).groups()
        assert plant["steps"] == steps and float(plant["rate_hz"]) == pytest.approx(
            float(rate), rel=6e-4), (plant, line)   # printed with 4 digits and with 1 decimal
    line = closing(results["tlfm up --mode realtime --duration 10 --compose"].err)
    cpu = dict(item.split() for item in line.split("(µs, one process): ")[1].split(", "))
    assert len(cpu) == 5 and len(set(cpu.values())) > 1, line


def test_readme_sweep_is_quiet_and_shows_progress(readme_offline, ros_env):
    _, results = readme_offline
    r = results["tlfm sweep config/sweeps/delay-payload.yaml --out runs/dp"]
    for noise in ("Traceback", "ERROR", "CommClosedError", "heartbeat"):
        assert noise not in r.err + r.out, (r.err + r.out)[-3000:]
    progress = re.findall(r"^sweep delay-payload: +(\d+)%", r.out + r.err, re.M)
    assert progress[-1:] == ["100"] and len(progress) >= 2, r.err


def test_readme_reproduce_into_a_log_writes_lines_not_a_bar(readme_offline, ros_env):
    _, results = readme_offline
    err = results["tlfm reproduce --out runs/claims"].err
    assert "\r" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("reproduce:")]
    assert len(lines) <= 10, err   # one per 10 % at most (none for a run under 2 s)
