"""Running a sweep's batches on Dask's distributed scheduler.

By default a local cluster of one single-threaded worker process per core, listening on
127.0.0.1 only (nothing to set up); ``scheduler=`` an address ("tcp://host:8786"), a
``distributed.Client`` or a cluster object uses one that exists. ``workers=0`` runs the
batches in this process, one after the other (no Dask).

Runs are batched into tasks of ``batch_size`` runs (default: about 16 tasks per worker,
at most 64 runs each), so that a task takes tens of milliseconds of millisecond runs and
the scheduler's overhead (about a millisecond a task) stays small. Each worker builds the
model once (``runs.Worker``); the first worker of a machine to do so holds a
machine-wide lock while it builds, so the C compiler runs once per machine and the others
load the library from the disk cache. The scheduler re-runs the tasks of a worker that
dies; a task that kills workers again and again (Dask's ``allowed-failures``) has its
runs recorded as errors. Every batch's result is taken once, so the table has every run
exactly once.
"""

from __future__ import annotations

import logging
import math
import os
import socket
import time
import uuid

import numpy as np

from redyn.errors import InputError
from redyn.sweep.metrics import metric_columns
from redyn.sweep.runs import Job, run_batch, worker_for

TASKS_PER_WORKER = 16
MAX_BATCH = 64
LOCK_TIMEOUT = 600.0          # s a worker waits for another one compiling on its machine


def batch_size_for(n_runs: int, n_workers: int) -> int:
    """Runs per task: about TASKS_PER_WORKER tasks per worker, 1..MAX_BATCH runs each."""
    return max(1, min(MAX_BATCH, math.ceil(n_runs / (max(1, n_workers) * TASKS_PER_WORKER))))


def _task(job: Job, first: int, rows: np.ndarray) -> list[dict]:
    """A batch on a Dask worker: the first batch of a process builds under the machine's
    lock (so one process per machine compiles), the rest runs freely."""
    from redyn.sweep import runs

    if job.key in runs._WORKERS:
        return run_batch(job, first, rows)
    from distributed import Lock

    lock = Lock(f"redyn-sweep-build-{socket.gethostname()}-{job.key[:16]}")
    held = lock.acquire(timeout=LOCK_TIMEOUT)
    try:
        head = run_batch(job, first, rows[:1])
    finally:
        if held:
            lock.release()
    return head + run_batch(job, first + 1, rows[1:])


def _lost(job: Job, first: int, rows: np.ndarray, actuators, why: str) -> list[dict]:
    """Records of a batch whose task failed for good (its workers kept dying)."""
    nan = dict.fromkeys(metric_columns(job.metrics, actuators), math.nan)
    out = []
    for i, row in enumerate(rows):
        rec = {"run": first + i, **dict(zip(job.names, map(float, row))), "status": "error",
               "message": why, **nan}
        if job.series:
            rec["d"] = np.full((job.n_samples, len(actuators)), np.nan)
        out.append(rec)
    return out


def local_cluster(workers: int | None = None):
    """A local Dask cluster: ``workers`` single-threaded processes (default one per
    core), on 127.0.0.1, no dashboard."""
    from distributed import LocalCluster

    n = workers or os.cpu_count() or 1
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=None,
                        silence_logs=logging.ERROR)


def run(job: Job, X: np.ndarray, actuators, scheduler=None, workers: int | None = None,
        batch_size: int | None = None, progress=None) -> tuple[list[dict], dict]:
    """(records of every run of the design X (N, k), stats). progress(fraction) after
    each batch."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise InputError(f"workers must be a whole number >= 0, got {workers!r}")
    if batch_size is not None and (not isinstance(batch_size, int) or batch_size < 1):
        raise InputError(f"batch_size must be a whole number >= 1, got {batch_size!r}")
    start = time.perf_counter()
    if workers == 0 and scheduler is None:
        b = batch_size or len(X) or 1
        records = []
        worker_for(job)
        for first in range(0, len(X), b):
            records += run_batch(job, first, X[first:first + b])
            if progress is not None:
                progress(min(1.0, (first + b) / len(X)))
        return records, {"workers": 0, "batch_size": b, "tasks": math.ceil(len(X) / b),
                         "wall_seconds": time.perf_counter() - start, "scheduler": "serial"}
    client, owned = _client(scheduler, workers)
    setup = time.perf_counter() - start
    try:
        n_workers = max(1, len(client.scheduler_info()["workers"]))
        b = batch_size or batch_size_for(len(X), n_workers)
        records = _gather(client, job, X, b, actuators, progress)
        stats = {"workers": n_workers, "batch_size": b, "tasks": math.ceil(len(X) / b),
                 "setup_seconds": setup, "wall_seconds": time.perf_counter() - start,
                 "scheduler": client.scheduler.address}
        return records, stats
    finally:
        for thing in reversed(owned):
            thing.close()


def _client(scheduler, workers):
    """(client, things to close): a new local cluster, or a connection to one."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("sweeps on Dask need dask[distributed] (pip install "
                         "'dask[distributed]'), or run them in this process: workers=0") \
            from None
    if scheduler is None:
        cluster = local_cluster(workers)
        client = Client(cluster)
        return client, [cluster, client]
    if isinstance(scheduler, Client):
        return scheduler, []
    if isinstance(scheduler, str):
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") \
                from None
        return client, [client]
    if hasattr(scheduler, "scheduler_address"):           # a cluster object
        client = Client(scheduler)
        return client, [client]
    raise InputError(f"scheduler must be an address, a Client or a cluster, "
                     f"got {scheduler!r}")


def _gather(client, job: Job, X: np.ndarray, b: int, actuators, progress) -> list[dict]:
    """Submit the batches, take each one's records once as they finish."""
    from distributed import as_completed

    token = uuid.uuid4().hex[:12]
    batches = {}
    for first in range(0, len(X), b):
        f = client.submit(_task, job, first, X[first:first + b], pure=False,
                          key=f"redyn-sweep-{token}-{first}")
        batches[f.key] = (f, first)
    records, done = [], 0
    for f in as_completed([f for f, _ in batches.values()]):
        first = batches[f.key][1]
        rows = X[first:first + b]
        try:
            got = f.result()
        except Exception as exc:                   # noqa: BLE001  (KilledWorker, ...)
            got = _lost(job, first, rows, actuators,
                        f"the task failed on the cluster: {type(exc).__name__}: {exc}")
        records += got
        done += len(rows)
        f.release()
        if progress is not None:
            progress(done / len(X))
    return records
