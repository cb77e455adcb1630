"""A measured run as the identification and the validation read it: columns in the
model's cylinder order, the measured valve inputs, the noise levels of the sensors.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from redyn.errors import MeasurementError
from redyn.identification.sensors import MIN_POSITION_NOISE, MIN_PRESSURE_NOISE
from redyn.io.measurement import Measurement, read_measurement
from redyn.mechanics.model import Model
from redyn.plant.inputs import TableInput


# -- the measurement side ----------------------------------------------------------------
def as_measurement(measurement, model: Model) -> Measurement:
    """The Measurement (read from its file if a path), checked to have a column of every
    cylinder of ``model`` and at least 10 samples."""
    if not isinstance(measurement, Measurement):
        measurement = read_measurement(measurement, model.actuator_names)
    missing = [a for a in model.actuator_names if a not in measurement.actuators]
    if missing:
        raise MeasurementError(f"{measurement.source or 'the measurement'}: no columns for "
                               f"cylinder(s) {', '.join(missing)} of model '{model.name}' "
                               f"(the file has {', '.join(measurement.actuators)})")
    if len(measurement.t) < 10:
        raise MeasurementError(f"only {len(measurement.t)} samples; at least 10 are needed")
    return measurement


def columns(measurement: Measurement, model: Model, name: str) -> np.ndarray | None:
    """The (N, m) array ``name`` of the measurement in the model's cylinder order."""
    a = getattr(measurement, name)
    if a is None:
        return None
    idx = [measurement.actuators.index(x) for x in model.actuator_names]
    return np.asarray(a)[:, idx]


#: Largest difference [V] between a measured input sample and the thinned table's line.
INPUT_TOLERANCE = 1e-6


def measured_inputs(measurement: Measurement, model: Model, t: np.ndarray) -> list[TableInput]:
    """The measured valve input of every cylinder, linear between the samples at t (s),
    with the samples that a line between their neighbours reproduces within
    INPUT_TOLERANCE left out (:func:`table_knots`): a table is compiled into the model's
    C code, and 200 000 samples of a smooth input take minutes to compile, the few
    thousand knots that carry them a second. A coarse record keeps every sample."""
    u = columns(measurement, model, "u")
    src = str(measurement.source or "measurement")
    out = []
    for j, a in enumerate(model.actuator_names):
        keep = table_knots(t, u[:, j], INPUT_TOLERANCE)
        out.append(TableInput(t[keep], u[keep, j], f"{src} (u_{a})"))
    return out


#: Largest difference [V] between an input and the line through its samples for which a
#: record of it still describes it: 0.1 % of a ±10 V valve input (the experiments'
#: sinusoids sampled at 10-60 ms miss by 0.1-1 mV; a step by volts).
RECORD_TOLERANCE = 1e-2
#: Points per sample period at which ``as_recorded`` compares an input with its samples.
_BETWEEN = 8


def as_recorded(signal, t: np.ndarray, label: str = "input"):
    """The input a record sampled at t (s, increasing) says was applied: ``signal`` (an
    Input) itself where the line through its samples meets it within RECORD_TOLERANCE
    everywhere between them, else that line (a TableInput of its knots): a step between
    two samples is a ramp over that sample period in the record, and identify and
    validate read a record's u linear between its samples."""
    t = np.asarray(t, float)
    frac = np.arange(1, _BETWEEN) / _BETWEEN
    between = (t[:-1, None] + np.diff(t)[:, None] * frac[None, :]).ravel()
    u = np.asarray(signal.evaluate(t), float)
    if np.max(np.abs(np.interp(between, t, u) - signal.evaluate(between)),
              initial=0.0) <= RECORD_TOLERANCE:
        return signal
    keep = table_knots(t, u, INPUT_TOLERANCE)
    return TableInput(t[keep], u[keep], f"{label} as recorded (linear between the samples)")


def table_knots(t: np.ndarray, u: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices (sorted, with both ends) of samples of u (n,) at t (n,) s such that the
    line through consecutive ones passes within ``tolerance`` of every sample: segments
    that miss a sample are halved until none does (constant runs and straight ramps
    shrink to their ends; a noisy signal keeps every sample)."""
    n = len(t)
    keep = np.zeros(n, bool)
    keep[[0, n - 1]] = True
    while True:
        idx = np.flatnonzero(keep)
        err = np.abs(np.interp(t, t[idx], u[idx]) - u)
        worst = np.maximum.reduceat(err, idx[:-1])     # per segment [idx[i], idx[i + 1])
        bad = np.flatnonzero(worst > tolerance)
        if bad.size == 0:
            return idx
        keep[(idx[bad] + idx[bad + 1]) // 2] = True


def metadata_float(metadata: Mapping[str, str], key: str) -> float | None:
    """A finite, non-negative number of the metadata, or None (absent or unreadable)."""
    try:
        v = float(metadata[key])
    except (KeyError, ValueError):
        return None
    return v if math.isfinite(v) and v >= 0 else None


def robust_noise(y: np.ndarray) -> np.ndarray:
    """Noise standard deviation of each column of y (N, k) from its second differences
    (median absolute deviation; a smooth signal contributes little)."""
    e = np.diff(y, 2, axis=0)
    mad = np.median(np.abs(e - np.median(e, axis=0)), axis=0)
    return 1.4826 * mad / math.sqrt(6.0)


def noise_levels(measurement: Measurement, model: Model,
                 noise: Mapping[str, float] | None = None) -> tuple[dict[str, float], str]:
    """Noise standard deviations per channel ("d_lift": m, "p_cap_lift": Pa, ...) and
    their source: ``noise`` given ({"position": m, "pressure": Pa, "quantization": m}),
    else the file's metadata (position_noise, quantization, pressure_noise), else
    estimated from the data (:func:`robust_noise`)."""
    meta = measurement.metadata
    d = columns(measurement, model, "d")
    p_cap, p_rod = columns(measurement, model, "p_cap"), columns(measurement, model, "p_rod")
    if noise is not None:
        source = "given"
        pos, quant, pres = noise.get("position"), noise.get("quantization", 0.0), noise.get("pressure")
    elif metadata_float(meta, "position_noise") is not None:
        source = "metadata"
        pos, quant, pres = (metadata_float(meta, "position_noise"),
                            metadata_float(meta, "quantization") or 0.0,
                            metadata_float(meta, "pressure_noise"))
    else:
        source, pos, quant, pres = "estimated", None, 0.0, None
    out = {}
    est_d = robust_noise(d)
    for j, a in enumerate(model.actuator_names):
        sd = (math.sqrt(pos**2 + quant**2 / 12) if pos is not None else float(est_d[j]))
        out[f"d_{a}"] = max(sd, MIN_POSITION_NOISE)
    if p_cap is not None:
        est_c, est_r = robust_noise(p_cap), robust_noise(p_rod)
        for j, a in enumerate(model.actuator_names):
            out[f"p_cap_{a}"] = max(pres if pres is not None else float(est_c[j]),
                                    MIN_PRESSURE_NOISE)
            out[f"p_rod_{a}"] = max(pres if pres is not None else float(est_r[j]),
                                    MIN_PRESSURE_NOISE)
    if pres is None and p_cap is not None and source != "estimated":
        source += "+estimated"
    return out, source


def true_parameters(measurement: Measurement) -> dict[str, float]:
    """The true values recorded in a synthetic measurement's metadata (``true.*``)."""
    out = {}
    for k, v in measurement.metadata.items():
        if k.startswith("true."):
            try:
                out[k[5:]] = float(v)
            except ValueError:
                continue
    return out
