"""The metrics of one run of a sweep, from its ``SimulationResult``.

Groups (``METRICS``), per cylinder a where a column ends in ``_<a>``:

* max_error, rms_error: max |d − d_ref| and RMS of d − d_ref (m) against a reference's
  positions, at the reference's times within the run (a measurement's samples, or the
  reference run's output grid);
* peak_pressure: peak_p_cap, peak_p_rod (Pa), the largest chamber pressures;
* cavitation: cavitation_time (s), when a chamber first comes within the cavitation band of
  the pressure floor (``plant/events.py``), NaN if never;
* end_stop: end_stop_time (s), when a piston first touches an end stop, NaN if never;
* settling_time: (s) the last time d is farther than ``SETTLING_BAND`` of the run's
  excursion from its final value (0 for a run that never leaves the band).

Always: t_end (s), the time the run reached, and n_warnings. A run that did not start has
NaN metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from redyn.errors import InputError

METRICS = ("max_error", "rms_error", "peak_pressure", "cavitation", "end_stop",
           "settling_time")
SETTLING_BAND = 0.02          # of the run's excursion max(d) − min(d)
UNITS = {"max_error": "m", "rms_error": "m", "peak_p_cap": "Pa", "peak_p_rod": "Pa",
         "cavitation_time": "s", "end_stop_time": "s", "settling_time": "s", "t_end": "s",
         "n_warnings": "-"}


@dataclass(frozen=True, eq=False)
class Reference:
    """Positions to compare runs with: t (N,) s, d (N, m) m, cylinders in the model's
    order; source: "reference run" or the measurement file."""

    t: np.ndarray
    d: np.ndarray
    source: str


def check_metrics(metrics) -> tuple[str, ...]:
    """The metric groups asked for (None: all), checked."""
    if metrics is None:
        return METRICS
    try:
        metrics = (metrics,) if isinstance(metrics, str) else tuple(metrics)
    except TypeError:
        raise InputError(f"metrics must be a metric group or a list of them ("
                         f"{', '.join(METRICS)}), got {metrics!r}") from None
    bad = [m for m in metrics if m not in METRICS]
    if bad:
        raise InputError(f"unknown metric {', '.join(map(repr, bad))}; the metrics are "
                         f"{', '.join(METRICS)}")
    return metrics


def metric_columns(metrics, actuators) -> list[str]:
    """The table's metric columns, in order."""
    cols = ["t_end", "n_warnings"]
    per = {"max_error": ["max_error"], "rms_error": ["rms_error"],
           "peak_pressure": ["peak_p_cap", "peak_p_rod"], "settling_time": ["settling_time"]}
    for m in metrics:
        if m in per:
            cols += [f"{c}_{a}" for c in per[m] for a in actuators]
        else:
            cols.append(f"{m}_time")
    return cols


def unit(column: str) -> str:
    """The unit of a metric column ("max_error_lift" -> "m")."""
    for key, u in UNITS.items():
        if column == key or column.startswith(key + "_"):
            return u
    return "-"


def run_metrics(result, system, reference: Reference | None, metrics) -> dict[str, float]:
    """The metrics of one run (result None: it did not start; all NaN)."""
    from redyn.hydraulics.chamber import Cylinder

    acts = system.actuator_names
    out = dict.fromkeys(metric_columns(metrics, acts), math.nan)
    if result is None or len(result.t) == 0:
        return out
    t = result.t
    out["t_end"], out["n_warnings"] = float(t[-1]), float(len(result.warnings))
    if reference is not None and ("max_error" in metrics or "rms_error" in metrics):
        keep = (reference.t >= t[0]) & (reference.t <= t[-1] * (1 + 1e-12))
        for i, a in enumerate(acts):
            e = np.interp(reference.t[keep], t, result.d[:, i]) - reference.d[keep, i]
            if "max_error" in metrics:
                out[f"max_error_{a}"] = float(np.max(np.abs(e))) if e.size else math.nan
            if "rms_error" in metrics:
                out[f"rms_error_{a}"] = float(np.sqrt(np.mean(e**2))) if e.size else math.nan
    for i, a in enumerate(acts):
        if "peak_pressure" in metrics:
            out[f"peak_p_cap_{a}"] = float(np.max(result.p_cap[:, i]))
            out[f"peak_p_rod_{a}"] = float(np.max(result.p_rod[:, i]))
        if "settling_time" in metrics:
            d = result.d[:, i]
            band = SETTLING_BAND * (d.max() - d.min())
            out_of = np.flatnonzero(np.abs(d - d[-1]) > band)
            out[f"settling_time_{a}"] = float(t[out_of[-1] + 1]) if out_of.size else 0.0
    if "cavitation" in metrics:
        floor = system.options.cavitation_pressure + Cylinder.cavitation_band
        low = np.any((result.p_cap < floor) | (result.p_rod < floor), axis=1)
        out["cavitation_time"] = float(t[np.argmax(low)]) if low.any() else math.nan
    if "end_stop" in metrics:
        hit = np.any(result.end_stop != 0, axis=1)
        out["end_stop_time"] = float(t[np.argmax(hit)]) if hit.any() else math.nan
    return out
