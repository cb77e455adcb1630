"""The runs of a sweep, as a worker does them: one ``Job`` (what all runs share), a batch
of rows of the design, one record per run.

Each worker process builds the model, its ``HydraulicSystem`` and ``Plant`` once per job
(``_WORKERS``), and one ``Simulator`` per distinct set of valve inputs (their numbers are
run-time parameters of one compiled library, ``plant/compile.py``; the library comes from
the on-disk cache, so only the first builder on a machine compiles). A run that fails —
the integrator, a singular or unreachable configuration, an invalid value — becomes a
record with its status and message; nothing here raises for one run.
"""

from __future__ import annotations

import hashlib
import tempfile
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import casadi
import numpy as np

from redyn.errors import ExpressionError, RedynError, SimulationError
from redyn.expr import Expression, parse
from redyn.plant.inputs import Input, parse_input
from redyn.sweep.metrics import Reference, run_metrics

Q0_PREFIX, ROD_PRESSURE = "q0.", "p_rod0"     # initial coordinate (rad), rod pressure (Pa)
MAX_SIMULATORS = 16                             # per worker: distinct valve-input numbers


@dataclass(frozen=True)
class Job:
    """What every run of a sweep shares, plain data (pickled to each worker once).

    model_path: the model file; model_text: its text (for workers on other machines);
    inputs: (cylinder, expression text) per cylinder, whose free names other than t are
    variables; names: the design's variables (k,): parameter names of the system,
    ``q0.<coordinate>`` (rad), ``p_rod0`` (Pa) or names of the inputs; duration, rtol,
    atol, output_period (s); method, coordinates: as for ``simulate``; metrics: the
    groups of ``metrics.METRICS``; reference: positions the errors are taken against;
    series: keep d (N, m) of each run; wall_limit: s of wall time a run may take (a run
    past it stops, "failed", with what it computed).
    """

    model_path: str
    model_text: str
    inputs: tuple[tuple[str, str], ...]
    names: tuple[str, ...]
    duration: float
    rtol: float
    atol: float | None
    output_period: float
    method: str | None
    coordinates: str | None
    metrics: tuple[str, ...]
    reference: Reference | None
    series: bool
    wall_limit: float | None = None

    @property
    def key(self) -> str:
        """What a worker's model, plant and Simulators depend on."""
        return hashlib.sha256(repr((self.model_text, self.coordinates, self.inputs, self.names,
                                    self.rtol, self.atol, self.method)).encode()).hexdigest()

    @property
    def n_samples(self) -> int:
        """Output samples of a run that reaches the end (as ``simulate`` takes them)."""
        n = int(np.floor(self.duration / self.output_period * (1 + 1e-12)))
        return n + 1 + bool(n * self.output_period < self.duration * (1 - 1e-12))


class BoundInput(Input):
    """An expression input with its variables bound to numbers: u(t) [V]."""

    def __init__(self, expr: Expression, values: dict[str, float]):
        self.expr, self.values = expr, values

    def evaluate(self, t):
        return self.expr.evaluate(t=t, **self.values)

    def to_casadi(self, t: casadi.SX):
        return self.expr.to_casadi(t=t, **self.values)

    def describe(self) -> str:
        bound = ", ".join(f"{k} = {v:.10g}" for k, v in self.values.items())
        return f"u(t) = {self.expr.text} V with {bound}"


def input_templates(inputs, variables) -> dict[str, Expression | Input]:
    """Per cylinder: its Expression when it uses some of ``variables``, else its Input."""
    out = {}
    for name, text in inputs:
        where = f"input '{name}'"
        try:
            expr = parse(text, ("t",) + tuple(variables), where)
        except ExpressionError:
            expr = None                   # a step, ramp or table: parse_input says why
        out[name] = expr if expr is not None and expr.names - {"t"} else parse_input(text, where)
    return out


class Worker:
    """One job's model, system and plant in a worker process, and its Simulators."""

    def __init__(self, job: Job):
        from redyn.io.load import load_model
        from redyn.plant.compile import Plant
        from redyn.plant.system import HydraulicSystem

        path = Path(job.model_path)
        if not (path.is_file() and path.read_text(encoding="utf-8") == job.model_text):
            folder = Path(tempfile.gettempdir()) / "redyn-sweep-models"   # another machine
            folder.mkdir(exist_ok=True)
            path = folder / f"{job.key[:16]}-{path.name}"
            path.write_text(job.model_text, encoding="utf-8")
        self.model = load_model(path)
        self.system = HydraulicSystem(self.model, job.coordinates)
        self.plant = Plant(self.system)
        params = set(self.system.parameter_names)
        free = [n for n in job.names if n not in params and n.isidentifier()
                and n != ROD_PRESSURE]
        self.templates = input_templates(job.inputs, free)
        self._sims: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def simulator(self, job: Job, bound: dict[str, float]):
        """The Simulator of these values of the inputs' variables (built once, kept)."""
        from redyn.plant.simulate import valve_inputs
        from redyn.plant.simulator import Simulator

        key = tuple(sorted(bound.items()))
        with self._lock:
            if key in self._sims:
                self._sims.move_to_end(key)
                return self._sims[key]
        inputs = {a: BoundInput(e, {k: bound[k] for k in e.names - {"t"}})
                  if isinstance(e, Expression) else e for a, e in self.templates.items()}
        sim = Simulator(self.plant, valve_inputs(self.model, inputs), job.rtol, job.atol,
                        method=job.method)
        with self._lock:
            self._sims[key] = sim
            while len(self._sims) > MAX_SIMULATORS:
                self._sims.popitem(last=False)
        return sim


_WORKERS: dict[str, Worker] = {}
_WORKERS_LOCK = threading.Lock()


def worker_for(job: Job) -> Worker:
    """This process's Worker of the job (built on first use)."""
    with _WORKERS_LOCK:
        if job.key not in _WORKERS:
            _WORKERS.clear()                      # one job at a time per process
            _WORKERS[job.key] = Worker(job)
        return _WORKERS[job.key]


def run_batch(job: Job, first: int, rows: np.ndarray) -> list[dict]:
    """The records of runs first, first + 1, ... with the design rows (b, k)."""
    w = worker_for(job)
    return [run_one(job, w, first + i, row) for i, row in enumerate(rows)]


def pack(job: Job, first: int, records: list[dict]) -> tuple:
    """The records of runs first, first + 1, ... (``run_batch``) packed for the trip back
    to the client: (first, metric column names (c,), status of each run (b,), messages
    (b,), metrics (b, c) float, d (b, n_samples, m) or None). A few numpy arrays pickle,
    size up and travel faster than b dicts of c + 4 entries."""
    names = tuple(k for k in records[0] if k not in job.names
                  and k not in ("run", "status", "message", "d")) if records else ()
    metrics = np.array([[r[k] for k in names] for r in records], float).reshape(-1, len(names))
    d = np.stack([r["d"] for r in records]) if job.series and records else None
    return (first, names, [r["status"] for r in records], [r["message"] for r in records],
            metrics, d)


def unpack(job: Job, packed: tuple, rows: np.ndarray) -> list[dict]:
    """The records of a batch packed by ``pack`` (rows: its design rows)."""
    first, names, statuses, messages, metrics, d = packed
    out = []
    for i, row in enumerate(rows):
        rec = {"run": first + i, **dict(zip(job.names, map(float, row))),
               "status": statuses[i], "message": messages[i],
               **dict(zip(names, metrics[i].tolist()))}
        if d is not None:
            rec["d"] = d[i]
        out.append(rec)
    return out


def simulate_row(job: Job, w: Worker, row: np.ndarray):
    """(result or None, status, message) of the run with the design row (k,): "ok";
    "failed": the integrator gave up (result: the run up to there); "error": the run could
    not start or was invalid (a singular or unreachable configuration, a bad value)."""
    from redyn.plant.simulate import simulate

    exp = w.model.mechanism.experiment
    params, bound = {}, {}
    q0 = None if exp is None else np.array(exp.initial_q, float)
    pr = None if exp is None else exp.initial_rod_pressure
    for name, v in zip(job.names, map(float, row)):
        if name.startswith(Q0_PREFIX):
            q0[list(w.model.coordinate_names).index(name[len(Q0_PREFIX):])] = v
        elif name == ROD_PRESSURE:
            pr = v
        elif name in w.system.parameter_names:
            params[name] = v
        else:
            bound[name] = v
    try:
        sim = w.simulator(job, bound)
        return simulate(w.model, duration=job.duration, output_period=job.output_period,
                        initial_q=q0, initial_rod_pressure=pr, parameters=params,
                        simulator=sim, wall_limit=job.wall_limit), "ok", ""
    except SimulationError as exc:
        return exc.result, "failed", str(exc)
    except RedynError as exc:                   # singular, unreachable, invalid values
        return None, "error", f"{type(exc).__name__}: {exc}"
    except Exception as exc:                    # noqa: BLE001  (recorded, never raised)
        return None, "error", f"{type(exc).__name__}: {exc}"


def run_one(job: Job, w: Worker, index: int, row: np.ndarray) -> dict:
    """One run's record: "run", the variables, "status", "message", the metrics, and
    with ``job.series`` "d" (n_samples, m) m on the output grid (NaN after a failure)."""
    result, status, message = simulate_row(job, w, row)
    record = {"run": index, **dict(zip(job.names, map(float, row))), "status": status,
              "message": message}
    record.update(run_metrics(result, w.system, job.reference, job.metrics))
    if job.series:
        d = np.full((job.n_samples, w.system.n_act), np.nan)
        if result is not None:
            d[:len(result.t)] = result.d
        record["d"] = d
    return record
