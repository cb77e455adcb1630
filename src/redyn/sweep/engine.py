"""Running a sweep's batches on Dask's distributed scheduler.

By default a local cluster of one single-threaded worker process per core, listening on
127.0.0.1 only (nothing to set up); ``scheduler=`` an address ("tcp://host:8786"), a
``distributed.Client`` or a cluster object uses one that exists. ``workers=0`` runs the
batches in this process, one after the other (no Dask).

Runs are batched into tasks of ``batch_size`` runs, by default guided (``batch_bounds``):
large tasks first (up to 64 runs), so that Dask's overhead (a few milliseconds of CPU a
task between the client, the scheduler and a worker) stays small, shrinking towards the
end (down to 4 runs), so that the workers run out of work together rather than one
waiting for the other's last large task. The tasks go to the scheduler in one message;
it hands them out in their order as workers free up. A task sends back a few numpy
arrays (``runs.pack``), not a dict per run; the client takes the results of a local
cluster straight from its workers, those that finished together in one go. The local
cluster's housekeeping is made rarer (``QUIET``: no statistical profiler, slower health
checks and monitors): with one worker per core, what Dask's event loops spend is taken
from the runs. Each worker builds the model once (``runs.Worker``); the first worker of
a machine to do so holds a machine-wide lock while it builds, so the C compiler runs once
per machine and the others load the library from the disk cache. The scheduler re-runs
the tasks of a worker that dies; a task that kills workers again and again (Dask's
``allowed-failures``) has its runs recorded as errors. Every batch's result is taken
once, so the table has every run exactly once.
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
from redyn.sweep.runs import Job, pack, run_batch, unpack, worker_for

MAX_BATCH = 64                # runs per task at most
MIN_BATCH = 4                 # runs per task at least (but the last), when guided
GUIDE = 2                     # a guided task takes 1 / (GUIDE x workers) of the runs left
LOCK_TIMEOUT = 600.0          # s a worker waits for another one compiling on its machine


def batch_bounds(n_runs: int, n_workers: int, batch_size: int | None = None) \
        -> list[tuple[int, int]]:
    """The tasks' runs [first, stop): ``batch_size`` runs each, or guided: each task
    takes 1 / (GUIDE x n_workers) of the runs still unassigned, MIN_BATCH..MAX_BATCH
    (fewer than MIN_BATCH in small sweeps: at least 8 tasks per worker), so the tasks
    shrink towards the end (large ones first: few tasks, little of Dask's per-task
    overhead; small ones last: the workers run out of work together)."""
    n_workers = max(1, n_workers)
    least = max(1, min(MIN_BATCH, n_runs // (8 * n_workers)))
    out, first = [], 0
    while first < n_runs:
        if batch_size:
            b = batch_size
        else:
            b = math.ceil((n_runs - first) / (GUIDE * n_workers))
            b = max(least, min(MAX_BATCH, b))
        out.append((first, min(n_runs, first + b)))
        first += b
    return out


def _task(job: Job, first: int, rows: np.ndarray) -> tuple:
    """A batch on a Dask worker, its records packed (``runs.pack``): the first batch of
    a process builds under the machine's lock (so one process per machine compiles), the
    rest runs freely."""
    from redyn.sweep import runs

    if job.key in runs._WORKERS:
        return pack(job, first, run_batch(job, first, rows))
    from distributed import Lock

    lock = Lock(f"redyn-sweep-build-{socket.gethostname()}-{job.key[:16]}")
    held = lock.acquire(timeout=LOCK_TIMEOUT)
    try:
        head = run_batch(job, first, rows[:1])
    finally:
        if held:
            lock.release()
    return pack(job, first, head + run_batch(job, first + 1, rows[1:]))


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


# Dask's housekeeping, made rarer on the local cluster: with one worker per core, every
# CPU-second the scheduler, nannies and workers spend between tasks is taken from the runs.
QUIET = {
    "distributed.worker.profile.enabled": False,         # sampled every 10 ms by default
    "distributed.admin.tick.interval": "500ms",          # event-loop health check (20 ms)
    "distributed.admin.tick.cycle": "5s",
    "distributed.admin.system-monitor.interval": "5s",   # psutil CPU/memory/net (500 ms)
    "distributed.worker.memory.monitor-interval": "1s",  # nanny + worker RSS (100 ms)
}


def local_cluster(workers: int | None = None):
    """A local Dask cluster: ``workers`` single-threaded processes (default one per
    core), on 127.0.0.1, no dashboard, with ``QUIET`` housekeeping."""
    import copy

    import dask
    from distributed import LocalCluster

    n = workers or os.cpu_count() or 1
    with dask.config.set(QUIET):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                            host="127.0.0.1", dashboard_address=None,
                            silence_logs=logging.ERROR,
                            config=copy.deepcopy(dask.config.config))   # the workers'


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
        return records, {"workers": 0, "batch_size": b,
                         "smallest_batch": len(X) - b * (math.ceil(len(X) / b) - 1) if len(X)
                         else b, "tasks": math.ceil(len(X) / b),
                         "wall_seconds": time.perf_counter() - start, "scheduler": "serial"}
    client, owned = _client(scheduler, workers)
    setup = time.perf_counter() - start
    try:
        addresses = list(client.scheduler_info()["workers"])
        n_workers = max(1, len(addresses))
        bounds = batch_bounds(len(X), n_workers, batch_size)
        # Results straight from workers on this machine; others' through the scheduler
        # (Dask's default: the client may not reach them).
        direct = bool(addresses) and all(a.startswith(("tcp://127.0.0.1:", "inproc://"))
                                         for a in addresses)
        records = _gather(client, job, X, bounds, actuators, progress, direct or None)
        sizes = [stop - first for first, stop in bounds] or [0]
        stats = {"workers": n_workers, "batch_size": max(sizes),
                 "smallest_batch": min(sizes), "tasks": len(bounds),
                 "setup_seconds": setup, "wall_seconds": time.perf_counter() - start,
                 "scheduler": client.scheduler.address}
        return records, stats
    finally:
        for thing in reversed(owned):
            thing.close()


def connect(address: str):
    """A Client of the scheduler at ``address`` that has a worker, every wait bounded
    (``scheduler.py``); InputError naming the address otherwise."""
    from distributed import Client

    from redyn.sweep.scheduler import CONNECT_TIMEOUT, probe, wait_for_workers

    probe(address)                                # refuses a wrong service at once
    try:
        client = Client(address, timeout=3 * CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        wait_for_workers(client, address)
    except InputError:
        client.close()
        raise
    return client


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
        from redyn.sweep.scheduler import wait_for_workers

        wait_for_workers(scheduler, scheduler.scheduler.address)     # bounded
        return scheduler, []
    if isinstance(scheduler, str):
        client = connect(scheduler)
        return client, [client]
    if hasattr(scheduler, "scheduler_address"):           # a cluster object
        client = Client(scheduler)
        return client, [client]
    raise InputError(f"scheduler must be an address, a Client or a cluster, "
                     f"got {scheduler!r}")


def _gather(client, job: Job, X: np.ndarray, bounds, actuators, progress,
            direct: bool | None = None) -> list[dict]:
    """Submit the batches in one message (keys in the batches' order, which the scheduler
    follows as workers free up), take each one's records once as they finish, the ones
    that finished together in one go (direct: straight from the workers)."""
    from distributed import as_completed

    if not bounds:
        return []
    token = uuid.uuid4().hex[:12]
    width = len(str(len(X)))
    futures = client.map(_task, [job] * len(bounds), [a for a, _ in bounds],
                         [X[a:b] for a, b in bounds], pure=False,
                         key=[f"redyn-sweep-{token}-{a:0{width}d}" for a, _ in bounds])
    where = {f.key: bound for f, bound in zip(futures, bounds)}
    records, done = [], 0
    for finished in as_completed(futures).batches():
        ok = [f for f in finished if f.status == "finished"]
        try:
            got = dict(zip([f.key for f in ok], client.gather(ok, direct=direct)))
        except Exception:                          # noqa: BLE001  (lost meanwhile)
            got = {}
        for f in finished:
            first, stop = where[f.key]
            rows = X[first:stop]
            try:
                packed = got[f.key] if f.key in got else f.result()
                recs = unpack(job, packed, rows)
            except Exception as exc:               # noqa: BLE001  (KilledWorker, ...)
                recs = _lost(job, first, rows, actuators,
                             f"the task failed on the cluster: {type(exc).__name__}: {exc}")
            records += recs
            done += len(rows)
            f.release()
        if progress is not None:
            progress(done / len(X))
    return records
