"""Sweeps on Dask: a LocalCluster (resume, determinism) and a separately started cluster with a
worker killed mid-sweep (no case lost or duplicated). Everything binds to 127.0.0.1; run under
./scripts/private-net, as `make test` does."""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from tlfm_ros import cli
from tlfm_ros.sweep import cases as cases_mod
from tlfm_ros.sweep import distribute, run as run_mod, spec as spec_mod, store

BIN = Path(sys.executable).parent
VOLATILE = ("wall_s", "worker")

SPEC = """
name: tiny
controllers: [slow-only, composite]
duration: 1.0
grid:
  loop.command_delay: [0, 2]
  loop.command_loss: [0.0, 0.2]
criteria: {settle: 0.5}
batch: 2
"""


def raw_ids(out):
    """Every case id of every part file, duplicates included."""
    return [i for p in store.parts(out) for i in pq.read_table(p).column("case_id").to_pylist()]


def same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if k in VOLATILE:
            continue
        x, y = a[k], b[k]
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), k
        else:
            assert list(x) == list(y), k


def test_local_sweep_writes_resumes_and_repeats(tmp_path, capsys):
    spec_path = tmp_path / "tiny.yaml"
    spec_path.write_text(SPEC)
    out = tmp_path / "a"
    assert cli.main(["sweep", str(spec_path), "--out", str(out), "--workers", "2"]) == 0
    assert "8 cases run (8 ok)" in capsys.readouterr().out
    ids = sorted(raw_ids(out))
    assert len(ids) == 8 == len(set(ids))
    first = store.read(out)
    assert set(first["outcome"]) == {"ok"} and list(first["stable"]) == [True] * 8
    assert sorted(first["loop.command_delay"]) == [0, 0, 0, 0, 2, 2, 2, 2]

    spec = spec_mod.load(spec_path)
    again = distribute.run(spec, out, workers=1, log=lambda *_: None)
    assert (again.ran, again.skipped) == (0, 8)

    store.parts(out)[0].unlink()                 # as if interrupted before that batch
    resumed = distribute.run(spec, out, workers=1, log=lambda *_: None)
    assert (resumed.ran, resumed.skipped) == (2, 6)
    assert sorted(raw_ids(out)) == ids
    same(store.read(out), first)

    other = tmp_path / "b"                        # the same spec gives the same dataset
    distribute.run(spec, other, workers=2, batch=3, log=lambda *_: None)
    same(store.read(other), first)


def wait_for(predicate, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def worker_process(nanny_pid):
    """The worker process a `dask worker` nanny spawned (not multiprocessing's tracker)."""
    for task in Path(f"/proc/{nanny_pid}/task").iterdir():
        for pid in (task / "children").read_text().split():
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
            if b"spawn_main" in cmd and b"resource_tracker" not in cmd:
                return int(pid)
    return None


def stop(proc, grace=10.0):
    """Stop a process we started, by its PID: SIGTERM, then SIGKILL."""
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(5)


def test_cluster_of_separate_processes_survives_a_killed_worker(tmp_path):
    spec_path = tmp_path / "kill.yaml"
    spec_path.write_text("""
name: kill
controllers: [composite]
duration: 8.0
grid:
  loop.command_delay: [0, 1, 2]
  arm.payload_mass: [0.0, 0.09, 0.18, 0.27]
batch: 2
""")
    expected = sorted(c.case_id for c in cases_mod.expand(spec_mod.load(spec_path)))
    env = {**os.environ, **run_mod.SINGLE_THREAD_ENV, "PYTHONUNBUFFERED": "1"}
    sched_file, out = tmp_path / "scheduler.json", tmp_path / "out"
    logs = {n: open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "w1", "w2", "sweep")}
    started = []

    def start(name, argv):
        proc = subprocess.Popen(argv, env=env, stdout=logs[name], stderr=subprocess.STDOUT,
                                start_new_session=True)
        started.append(proc)
        return proc

    try:
        start("scheduler", [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                            "--scheduler-file", str(sched_file), "--no-dashboard"])
        wait_for(sched_file.exists, 60, "the scheduler file")
        workers = [start(n, [str(BIN / "dask"), "worker", "--nthreads", "1", "--host", "127.0.0.1",
                             "--scheduler-file", str(sched_file), "--no-dashboard"])
                   for n in ("w1", "w2")]
        sweep = start("sweep", [str(BIN / "tlfm"), "sweep", str(spec_path), "--out", str(out),
                                "--scheduler", str(sched_file)])
        wait_for(lambda: len(store.parts(out)) >= 1 or sweep.poll() is not None, 180,
                 "the first batches")
        victim = worker_process(workers[0].pid)
        done_before = len(raw_ids(out))
        assert sweep.poll() is None and victim and done_before < len(expected)
        os.kill(victim, signal.SIGKILL)                 # a worker dies mid-sweep
        assert sweep.wait(240) == 0, (tmp_path / "sweep.log").read_text()[-3000:]
    finally:
        for proc in reversed(started):
            stop(proc)
        for f in logs.values():
            f.close()
    text = (tmp_path / "sweep.log").read_text()
    assert f"{len(expected)} cases run" in text and "LOST" not in text, text[-2000:]
    ids = raw_ids(out)
    assert sorted(ids) == expected                      # none lost, none twice
    workers_seen = set(store.read(out)["worker"])
    assert len(workers_seen) >= 2 and not math.isnan(len(workers_seen))


def test_a_closing_clusters_nanny_records_are_unsaid_only_while_it_closes():
    """A nanny whose worker exits while our LocalCluster closes logs an ERROR with the traceback
    of its cancelled rpc close (once, with the machine loaded, under `tlfm sweep`'s output);
    the same logger's records outside the closing are said."""
    import logging

    said = []
    handler = logging.Handler()
    handler.emit = said.append
    nanny = logging.getLogger("distributed.nanny")
    nanny.addHandler(handler)
    try:
        with distribute.closing_quietly():
            nanny.error("_on_worker_exit: CancelledError")
        nanny.error("a worker died mid-sweep")
    finally:
        nanny.removeHandler(handler)
    assert [r.getMessage() for r in said] == ["a worker died mid-sweep"]
