"""Running a sweep on Dask distributed: a LocalCluster on this machine or an existing cluster.

The cases still to run (those whose id the dataset does not hold) go out in batches, one Dask
task per batch, so the per-case cost of scheduling and serialisation stays small; finished
batches are written to the Parquet dataset as they arrive (``as_completed``). A worker that
dies takes its batches in flight with it and Dask runs them again on another worker; each
batch's result arrives once, so no case is lost or written twice.
"""
from __future__ import annotations

import collections
import contextlib
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import dask
from distributed import Client, LocalCluster, as_completed

from tlfm_ros.core.progress import Progress
from tlfm_ros.sweep import run as run_mod
from tlfm_ros.sweep import store
from tlfm_ros.sweep.cases import Case, digest, expand
from tlfm_ros.sweep.spec import Spec

#: Largest automatic batch (cases per task) and the batches wanted per worker.
MAX_BATCH, BATCHES_PER_WORKER = 16, 8


@dataclass
class Summary:
    """What a run of a sweep did. Times in s; ``compute_s``: the cases' own wall times."""

    total: int = 0
    skipped: int = 0
    ran: int = 0
    lost: int = 0
    workers: int = 0
    batch: int = 0
    startup_s: float = 0.0
    sweep_s: float = 0.0
    compute_s: float = 0.0
    outcomes: collections.Counter = field(default_factory=collections.Counter)

    def line(self) -> str:
        """One line for the terminal."""
        if not self.ran and not self.lost:
            return f"nothing to run: all {self.total} cases are already done"
        rate = self.ran / self.sweep_s if self.sweep_s > 0 else math.nan
        told = ", ".join(f"{n} {o}" for o, n in sorted(self.outcomes.items())) or "nothing run"
        lost = f"; {self.lost} cases LOST (run the command again)" if self.lost else ""
        return (f"{self.ran} cases run ({told}), {self.skipped} already done, in "
                f"{self.sweep_s:.1f} s on {self.workers} workers ({rate:.1f} cases/s, "
                f"startup {self.startup_s:.1f} s){lost}")


def batch_size(cases: int, workers: int, requested: int = 0) -> int:
    """Cases per task: ``requested``, else enough batches to balance the workers."""
    if requested:
        return requested
    return max(1, min(MAX_BATCH, math.ceil(cases / (BATCHES_PER_WORKER * max(workers, 1)))))


def batches(cases: list[Case], size: int) -> list[list[Case]]:
    """Consecutive chunks of ``size`` cases."""
    return [cases[i:i + size] for i in range(0, len(cases), size)]


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None):
    """A Dask client: of the cluster at ``scheduler`` (an address or a scheduler file), or of
    a LocalCluster of ``workers`` single-threaded worker processes bound to 127.0.0.1."""
    if scheduler:
        path = Path(scheduler)
        client = Client(scheduler_file=str(path)) if path.is_file() else Client(scheduler)
        try:
            client.wait_for_workers(1, timeout=120)
            yield client
        finally:
            client.close()
        return
    environ = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}),
               **run_mod.SINGLE_THREAD_ENV}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        cluster = LocalCluster(n_workers=workers or None, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
    client = None
    try:
        client = Client(cluster)
        yield client
    finally:
        with closing_quietly():   # workers, client, then the scheduler
            if client is not None:
                retire_quietly(client)
                client.close()
            cluster.close()


#: what a worker logs (with a traceback) when the scheduler goes before its last heartbeat
HEARTBEAT_ERROR = "Failed to communicate with scheduler during heartbeat"
RETIRE_TIMEOUT_S = 10.0


def _mute_heartbeat_error() -> None:
    """(on a worker, at shutdown only) drop the expected log records of a closing cluster: the
    heartbeat error, and the INFO lines of connections closing."""
    for name in ("distributed", "distributed.core", "distributed.worker", "distributed.nanny"):
        logging.getLogger(name).setLevel(logging.ERROR)
    logging.getLogger("distributed.worker").addFilter(
        lambda record: HEARTBEAT_ERROR not in record.getMessage())


#: loggers of this process (the LocalCluster's nannies live here) that a closing cluster's
#: races reach: a nanny whose worker exits while it is closing logs an ERROR with a traceback
#: of its cancelled rpc close (seen with the machine loaded); nothing of it is the sweep's
CLOSING_LOGGERS = ("distributed.nanny", "distributed.core")


@contextlib.contextmanager
def closing_quietly():
    """While our LocalCluster closes (only then), its nannies' log records stay unsaid."""
    loggers = [logging.getLogger(name) for name in CLOSING_LOGGERS]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)


def retire_quietly(client: Client) -> None:
    """Close our LocalCluster in order, workers before the scheduler: mute the heartbeat
    error on each worker, then retire them and wait (at most RETIRE_TIMEOUT_S) until the
    scheduler has none, so no worker is left beating against a closed scheduler."""
    with contextlib.suppress(Exception):   # a cluster already broken closes as it can
        client.run(_mute_heartbeat_error)
        client.retire_workers(close_workers=True)
        deadline = time.monotonic() + RETIRE_TIMEOUT_S
        while client.scheduler_info()["workers"] and time.monotonic() < deadline:
            time.sleep(0.05)


def warm_workers(client: Client, job: run_mod.Job, cases: list[Case]) -> dict:
    """Load the numba code on every worker at once; {worker: seconds}. Most of it comes from
    the numba cache; the compiled loop specialised on each controller's laws does not (numba
    keys a jitted-function argument by its address, see docs/sweeps.md) and is compiled by
    each worker, once."""
    return client.run(run_mod.warm, job, cases)


def run(spec: Spec, out: Path, workers: int | None = None, scheduler: str | None = None,
        batch: int = 0, progress: bool = False, log=print) -> Summary:
    """Run the cases of ``spec`` not yet in ``out`` and write them there; see the module."""
    t_start = time.perf_counter()
    base = spec.base_params()
    cases = expand(spec, base)
    meta = store.write_meta(out, spec, cases, base)
    done = store.finished(out)
    todo = [c for c in cases if c.case_id not in done]
    summary = Summary(total=len(cases), skipped=len(cases) - len(todo))
    if not todo:
        return summary
    job = run_mod.Job(base, spec.duration, spec.criteria, spec.stability_points)
    with connect(workers, scheduler) as client:
        summary.workers = len(client.scheduler_info()["workers"])
        summary.batch = batch_size(len(todo), summary.workers, batch or spec.batch)
        log(f"sweep {spec.name}: {len(cases)} cases, {summary.skipped} done, {len(todo)} to run "
            f"on {summary.workers} workers in batches of {summary.batch} -> {out}")
        warm_workers(client, job, todo)
        summary.startup_s = time.perf_counter() - t_start
        t0 = time.perf_counter()
        chunks = batches(todo, summary.batch)
        futures = {client.submit(run_mod.run_batch, job, chunk, pure=False,
                                 key=f"tlfm-sweep-{digest([c.case_id for c in chunk])}"): chunk
                   for chunk in chunks}
        with Progress(len(todo), f"sweep {spec.name}", force=progress, unit="cases",
                      min_seconds=0.0) as bar:
            for fut in as_completed(futures):
                chunk = futures[fut]
                try:
                    records = fut.result()
                except Exception as err:  # noqa: BLE001 - e.g. KilledWorker: rerun resumes
                    summary.lost += len(chunk)
                    log(f"sweep {spec.name}: a batch of {len(chunk)} cases was lost "
                        f"({run_mod.one_line(err)})")
                    continue
                finally:
                    fut.release()
                store.write_part(out, meta, records)
                summary.ran += len(records)
                summary.compute_s += sum(r["wall_s"] for r in records)
                summary.outcomes.update(r["outcome"].split(":")[0] for r in records)
                bar.update(summary.ran)
        summary.sweep_s = time.perf_counter() - t0
    return summary
