"""The result of a sweep: one row per run, written as CSV (and Parquet with pyarrow).

Plain data that pickles: the columns by name (each (N,) for N runs, in run order), which
of them are the varied variables and which the metrics, the optional position series, and
the sweep's metadata. Nothing in it depends on timing or on the scheduler, so the same
sweep gives the same table.
"""

from __future__ import annotations

import csv
import importlib.util
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from redyn.io.files import atomic_write
from redyn.sweep.metrics import unit

VARIABLE_UNITS = {"p_rod0": "Pa"}


@dataclass(frozen=True, eq=False)
class SweepResult:
    """One row per run. columns: name -> (N,) array ("run", the variables, "status",
    "message", the metrics; units in ``units``); variables, metrics: column names;
    t (n_t,) s and d (N, n_t, m) m: each run's positions when the series were kept
    (NaN after a failure), else None; reference: the positions the errors were taken
    against (t, d) or None; actuators; metadata: model, seed, n, ...;
    stats: wall times (s) and workers, which differ between runs of the same sweep."""

    columns: Mapping[str, np.ndarray]
    variables: tuple[str, ...]
    metrics: tuple[str, ...]
    actuators: tuple[str, ...]
    units: Mapping[str, str]
    t: np.ndarray | None = None
    d: np.ndarray | None = None
    reference: tuple[np.ndarray, np.ndarray] | None = None
    metadata: Mapping[str, str] = field(default_factory=dict)
    stats: Mapping[str, object] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.columns["run"])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def status(self) -> np.ndarray:
        return self.columns["status"]

    @property
    def failed(self) -> int:
        """How many runs did not end "ok"."""
        return int(np.sum(self.columns["status"] != "ok"))

    def rows(self) -> list[dict]:
        """One dict per run."""
        return [{k: v[i].item() if hasattr(v[i], "item") else v[i]
                 for k, v in self.columns.items()} for i in range(len(self))]

    def to_csv(self, path, overwrite: bool = False) -> Path:
        """Metadata as ``# key: value`` lines, a header of ``name [unit]`` cells, one row
        per run (numbers to 12 digits); never overwrites unless asked."""
        path = Path(path)
        names = list(self.columns)
        with atomic_write(path, overwrite, newline="") as fh:
            for k, v in self.metadata.items():
                fh.write(f"# {k}: {v}\n")
            w = csv.writer(fh)
            w.writerow([f"{n} [{self.units[n]}]" if self.units.get(n) else n for n in names])
            for i in range(len(self)):
                w.writerow([_cell(self.columns[n][i]) for n in names])
        return path

    def to_parquet(self, path, overwrite: bool = False) -> Path | None:
        """The same table as Parquet (units and metadata in the schema's metadata); None
        without pyarrow."""
        if importlib.util.find_spec("pyarrow") is None:
            return None
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = Path(path)
        meta = {**{f"unit:{k}": v for k, v in self.units.items()}, **self.metadata}
        table = pa.table({k: np.asarray(v) for k, v in self.columns.items()})
        table = table.replace_schema_metadata({k: str(v) for k, v in meta.items()})
        with atomic_write(path, overwrite, mode="wb") as fh:
            pq.write_table(table, fh)
        return path


def _cell(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    return f"{float(v):.12g}"


def variable_unit(name: str, parameter_units: Mapping[str, str],
                  coordinate_units: Mapping[str, str] | None = None) -> str:
    """The unit of a varied variable: a system parameter's, rad for an initial
    coordinate (m for a slider, by ``coordinate_units`` {name: unit}), Pa for the rod
    pressure, "" for a number in an input."""
    if name.startswith("q0."):
        return (coordinate_units or {}).get(name[3:], "rad")
    return parameter_units.get(name, VARIABLE_UNITS.get(name, ""))


def assemble(records: list[dict], variables, metric_cols, actuators, units, t=None,
             reference=None, metadata=None, stats=None) -> SweepResult:
    """The table from the records of every run (any order; each run exactly once)."""
    records = sorted(records, key=lambda r: r["run"])
    idx = [r["run"] for r in records]
    if idx != list(range(len(records))):
        raise RuntimeError(f"a sweep's records must hold each run once, got {idx[:10]}...")
    cols = {"run": np.array(idx, dtype=np.int64)}
    for v in variables:
        cols[v] = np.array([r[v] for r in records], float)
    cols["status"] = np.array([r["status"] for r in records], dtype=object)
    cols["message"] = np.array([r["message"] for r in records], dtype=object)
    for m in metric_cols:
        cols[m] = np.array([r[m] for r in records], float)
    all_units = {"run": "", "status": "", "message": "", **dict(units),
                 **{m: unit(m) for m in metric_cols}}
    d = np.stack([r["d"] for r in records]) if records and "d" in records[0] else None
    return SweepResult(cols, tuple(variables), tuple(metric_cols), tuple(actuators),
                       all_units, t if d is not None else None, d, reference,
                       dict(metadata or {}), dict(stats or {}))
