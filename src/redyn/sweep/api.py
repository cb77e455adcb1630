"""``sweep``: many runs of one machine with varied parameters, on Dask, as one table."""

from __future__ import annotations

import re

import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from redyn.errors import ExpressionError, InputError
from redyn.expr import parse
from redyn.sweep.metrics import Reference, check_metrics, metric_columns
from redyn.sweep.runs import Q0_PREFIX, ROD_PRESSURE, Job, simulate_row, worker_for
from redyn.sweep.spec import (
    DEFAULT_RUN_TIME_LIMIT,
    MAX_RUN_TIME_LIMIT,
    Covariance,
    centers,
    check_distributions,
    design,
)
from redyn.sweep.table import SweepResult, assemble, variable_unit


def sweep(model, parameters: Mapping[str, object] | None = None,
          inputs: Mapping[str, object] | None = None, metrics=None, n: int | None = None,
          seed: int = 0, *, from_identification=None, reference=None,
          duration: float | None = None, rtol: float | None = None, atol: float | None = None,
          output_period: float = 0.01, series: bool = False, coordinates: str | None = None,
          method: str | None = None, scheduler=None, workers: int | None = None,
          batch_size: int | None = None, run_time_limit: float = DEFAULT_RUN_TIME_LIMIT,
          progress: Callable[[float], None] | None = None) -> SweepResult:
    """Simulate the machine once per row of a design and tabulate each run's metrics.

    parameters: name -> a number, a list or grid ``"1e3:5e3:9"`` (full factorial), or a
    distribution ``"uniform(a, b)"``, ``"normal(mean, sd)"``, ``"lognormal(median,
    sd_of_log)"`` (drawn n times, seeded by seed, crossed with every grid point). Names
    are the system's (``HydraulicSystem.parameter_names``), ``q0.<coordinate>`` (rad),
    ``p_rod0`` (Pa), or names used in the expressions of ``inputs`` (cylinder ->
    expression of t, e.g. ``"-(a*sin(pi*t/3) + 3.8)"``; default the model's experiment).
    from_identification: an ``IdentificationResult``, its identification.csv or a
    ``Covariance``: its determined parameters are drawn n times from N(values, cov).
    metrics: groups of ``metrics.METRICS`` (default all); errors are taken against
    reference: None (the run at every variable's center), a ``Measurement`` or a
    measurement file, or False (none). series: keep each run's positions d.
    duration, rtol (default ``DEFAULT_RTOL``), atol, output_period (s), coordinates,
    method: as for ``simulate``. scheduler: None (a local Dask cluster, ``workers``
    processes, default one per core), a scheduler address, a Client or a cluster;
    workers=0: in this process. batch_size: runs per task (default: large tasks
    first, shrinking towards the end; ``engine.batch_bounds``). run_time_limit: s of
    wall time one run may take (default ``DEFAULT_RUN_TIME_LIMIT``, at most
    ``MAX_RUN_TIME_LIMIT``); a run past it stops, "failed", with what it computed.
    progress(fraction). A failed run is a row with its status and message; it never stops
    the sweep. Every size (runs, grid points, the limit) and the scheduler's address are
    checked before the model is built.
    """
    from redyn.io.load import as_model
    from redyn.plant.simulate import DEFAULT_RTOL, check_run
    from redyn.plant.system import UNITS
    from redyn.sweep import engine

    start = time.perf_counter()
    if isinstance(run_time_limit, bool) or not isinstance(run_time_limit, (int, float)) \
            or not 0 < run_time_limit <= MAX_RUN_TIME_LIMIT:
        raise InputError(f"run_time_limit (--run-time-limit) must be a number of seconds in "
                         f"(0, {MAX_RUN_TIME_LIMIT:g}], got {run_time_limit!r}")
    with _connected(scheduler) as scheduler:   # before the model is built: bounded waits
        model = as_model(model)
        exp = model.mechanism.experiment
        duration = duration if duration is not None else (exp.duration if exp else None)
        if duration is None:
            raise InputError(f"give the duration (s): '{model.name}' has no experiment")
        if not isinstance(series, bool):
            raise InputError(f"series must be True or False, got {series!r}")
        metrics = check_metrics(metrics)
        covariance = _covariance(from_identification)
        variables = dict(parameters or {})
        names, X = design(variables, n, seed, covariance)
        check_run(duration, output_period, rtol, atol)        # simulate's checks, once for all
        _check_series(len(X), float(duration), output_period, series, len(model.actuator_names))
        texts = _input_texts(model, inputs)
        source = Path(model.mechanism.source)
        job = Job(str(source), source.read_text(encoding="utf-8"), texts, names, float(duration),
                  DEFAULT_RTOL if rtol is None else float(rtol), atol, float(output_period),
                  method, coordinates, metrics, None, series, float(run_time_limit))
        w = worker_for(job)            # here too: checks the names, compiles once on this machine
        _check_names(names, w, texts)
        check_distributions(variables, w.system.parameter_names)    # before any run

        ref = _reference(reference, job, w, variables, covariance)
        job = replace(job, reference=ref)
        acts = tuple(model.actuator_names)
        records, stats = engine.run(job, X, acts, scheduler, workers, batch_size, progress)
        stats = {**stats, "runs": len(X), "total_seconds": time.perf_counter() - start}
        cunits = {c.name: c.unit for c in model.mechanism.coordinates}
        units = {v: variable_unit(v, {p: UNITS.get(p.rsplit(".", 1)[-1], "")
                                      for p in w.system.parameter_names}, cunits) for v in names}
        meta = {"redyn sweep of": model.name, "model file": str(source), "runs": str(len(X)),
                "seed": str(seed), "n": str(n), "duration": f"{duration:g} s",
                "rtol": f"{job.rtol:g}", "run time limit": f"{job.wall_limit:g} s",
                "inputs": "; ".join(f"{a} = {e}" for a, e in texts),
                "parameters": "; ".join(f"{k} = {v}" for k, v in variables.items()) or "-",
                "reference": ref.source if ref is not None else "none"}
        if covariance is not None:
            meta["drawn from"] = covariance.source + (f" ({covariance.note})"
                                                      if covariance.note else "")
        t = np.arange(job.n_samples) * output_period       # the runs' output grid (s)
        t[-1] = duration
        return assemble(records, names, metric_columns(metrics, acts), acts, units, t,
                        None if ref is None else (ref.t, ref.d), meta, stats)


def _covariance(source) -> Covariance | None:
    if source is None or isinstance(source, Covariance):
        return source
    return Covariance.from_identification(source)


MAX_SERIES_VALUES = 5e7      # positions kept with series=True (runs x samples x cylinders)


def _check_series(n_runs: int, duration: float, output_period: float, series: bool,
                  m: int) -> None:
    """The positions kept with ``series`` within ``MAX_SERIES_VALUES`` (before any run; the
    duration and output period checked by ``simulate``'s ``check_run``)."""
    samples = duration / output_period
    if series and n_runs * samples * m > MAX_SERIES_VALUES:
        raise InputError(f"keeping the series of {n_runs} runs of {samples:.3g} samples is "
                         f"{n_runs * samples * m:.3g} positions, more than "
                         f"{MAX_SERIES_VALUES:.0e}: fewer runs, a longer --output-period or "
                         "no --series")


@contextmanager
def _connected(scheduler):
    """The scheduler to run on: for an address (str), a Client connected to it (every
    wait bounded, ``engine.connect``) and closed afterwards; else ``scheduler`` itself."""
    if not isinstance(scheduler, str):
        yield scheduler
        return
    from redyn.sweep.engine import connect

    client = connect(scheduler)
    try:
        yield client
    finally:
        client.close()


def _input_texts(model, inputs) -> tuple[tuple[str, str], ...]:
    """(cylinder, expression text) per cylinder: given, else the experiment's, else 0 V."""
    exp = model.mechanism.experiment
    if inputs is not None and not isinstance(inputs, Mapping):   # (a list read as pairs)
        raise InputError(f"inputs must be a mapping {{cylinder: expression}}, got "
                         f"{type(inputs).__name__}")
    given = dict(inputs or {})
    unknown = [k for k in given if k not in model.actuator_names]
    if unknown:
        raise InputError(f"unknown input '{unknown[0]}': the cylinders of '{model.name}' are "
                         f"{', '.join(model.actuator_names)}")
    out = []
    for a in model.actuator_names:
        v = given.get(a, exp.inputs.get(a, "0") if exp else "0")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = repr(float(v))
        if not isinstance(v, str):
            raise InputError(f"input '{a}' of a sweep must be an expression (text) or a "
                             "number, to be shipped to the workers")
        out.append((a, v))
    return tuple(out)


def _check_names(names, w, texts) -> None:
    """Every variable is a parameter, an initial value or a name in an input."""
    coords = list(w.model.coordinate_names)
    used = set()
    for _, text in texts:
        try:
            used |= parse(text, ("t",) + tuple(n for n in names if n.isidentifier())).names
        except ExpressionError:
            pass
    for name in names:
        if name.startswith(Q0_PREFIX) and name[len(Q0_PREFIX):] not in coords:
            raise InputError(f"unknown coordinate in '{name}': the coordinates are "
                             f"{', '.join(coords)}")
        if not (name in w.system.parameter_names or name.startswith(Q0_PREFIX)
                or name == ROD_PRESSURE or name in used):
            if re.fullmatch(r"base\.\d+", name):       # drawn from `identify --param base`
                raise InputError(
                    f"'{name}' is a base parameter (a combination of inertial parameters, "
                    "from identify --param base): a sweep sets parameters by name and cannot "
                    "vary a combination; draw from an identification of named parameters")
            raise InputError(
                f"unknown parameter '{name}': neither a parameter of '{w.model.name}' "
                f"({', '.join(w.system.parameter_names)}), q0.<coordinate> (rad), "
                f"{ROD_PRESSURE} (Pa), nor a name used in an input")


def _reference(reference, job: Job, w, variables, covariance) -> Reference | None:
    """The positions the runs' errors are taken against."""
    from redyn.io.measurement import Measurement, read_measurement

    if reference is False or not ({"max_error", "rms_error"} & set(job.metrics)):
        return None
    if reference is None:
        c = centers(variables, covariance)
        row = np.array([c[k] for k in job.names])
        result, status, message = simulate_row(job, w, row)
        if status != "ok":
            raise InputError(f"the reference run (every parameter at its center: "
                             f"{', '.join(f'{k} = {v:.6g}' for k, v in c.items()) or 'nominal'})"
                             f" did not succeed: {message}")
        desc = ", ".join(f"{k} = {v:.6g}" for k, v in c.items())
        return Reference(result.t, result.d, "reference run" + (f" at {desc}" if desc else
                                                                 ", nominal"))
    m = reference if isinstance(reference, Measurement) else read_measurement(reference)
    missing = [a for a in w.model.actuator_names if a not in m.actuators]
    if missing:
        raise InputError(f"the measurement {m.source or ''} has no positions of "
                         f"{', '.join(missing)}")
    d = np.column_stack([m.d[:, m.actuators.index(a)] for a in w.model.actuator_names])
    return Reference(np.asarray(m.t), d, f"measurement {m.source or '(in memory)'}")
