"""The excitation signals of designed experiments: multilevel valve-input sequences.

A plan cuts the record into S segments of equal length T_s. In segment s the input of
cylinder j ramps linearly, over the ramp time T_r, from the previous level to its level
L[s, j] (V), then holds it; before the first segment the valve is closed (u = 0 V, the
machine at rest). Levels reach up to the valve's full opening and back through the
deadband, so a plan has fast motions in both directions (friction), reversals and stops
(pressure transients: the dead volumes and the damping), and holds under load (leakage).

With T_s and T_r whole multiples of the sample period the signal is linear between the
samples, so its table of samples (:func:`write_input_table`) *is* the signal: read back as
a ``TableInput`` (``redyn simulate --input lift=table:FILE:u_lift``, ``redyn synth
--inputs FILE``) and as the measured inputs of ``identify`` (linear between samples) it is
the signal the design was computed for, exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from redyn.errors import InputError
from redyn.io.files import write_text
from redyn.plant.inputs import TableInput


def whole_samples(value: float, sample_period: float, label: str) -> int:
    """``value`` (s) as a whole number (≥ 1) of sample periods (s), or InputError naming
    ``label``."""
    for name, v in ((label, value), ("the sample period", sample_period)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number of seconds, got {v!r}")
    k = round(value / sample_period)
    if k < 1 or abs(k * sample_period - value) > 1e-9 * max(1.0, value):
        raise InputError(f"{label} ({value:g} s) must be a whole multiple of the sample "
                         f"period ({sample_period:g} s)")
    return int(k)


@dataclass(frozen=True, eq=False)
class Excitation:
    """Multilevel inputs: ``levels`` (S, m) V per segment and cylinder (``actuators``),
    segments of ``segment`` s, ramps of ``ramp`` s (≤ segment), samples every
    ``sample_period`` s; both times whole multiples of the sample period."""

    actuators: tuple[str, ...]
    levels: np.ndarray
    segment: float
    ramp: float
    sample_period: float

    def __post_init__(self):
        levels = np.array(self.levels, dtype=float)
        if levels.ndim != 2 or levels.shape[1] != len(self.actuators) or len(levels) < 1:
            raise InputError(f"levels must be (segments, {len(self.actuators)}) volts, got "
                             f"shape {levels.shape}")
        if not np.all(np.isfinite(levels)):
            raise InputError("levels must be finite volts")
        ks = whole_samples(self.segment, self.sample_period, "the segment length")
        kr = whole_samples(self.ramp, self.sample_period, "the ramp time")
        if kr > ks:
            raise InputError(f"the ramp time ({self.ramp:g} s) must not exceed the segment "
                             f"length ({self.segment:g} s)")
        levels.setflags(write=False)
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "actuators", tuple(self.actuators))

    @property
    def samples_per_segment(self) -> int:
        return round(self.segment / self.sample_period)

    @property
    def duration(self) -> float:
        """s."""
        return len(self.levels) * self.samples_per_segment * self.sample_period

    def times(self) -> np.ndarray:
        """The sample times (N,) s, 0 to ``duration``."""
        n = len(self.levels) * self.samples_per_segment
        return np.arange(n + 1) * self.sample_period

    def evaluate(self, t) -> np.ndarray:
        """u (len(t), m) V at the times t (s); held at the last level after the end."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        S = len(self.levels)
        seg = np.clip(np.floor(t / self.segment + 1e-9).astype(int), 0, S - 1)
        local = t - seg * self.segment
        prev = np.vstack([np.zeros((1, self.levels.shape[1])), self.levels[:-1]])[seg]
        frac = np.clip(local / self.ramp, 0.0, 1.0)[:, None]
        return prev + (self.levels[seg] - prev) * frac

    def inputs(self) -> dict[str, TableInput]:
        """One TableInput per cylinder, the samples of the signal (exact between them)."""
        t, u = self.times(), self.evaluate(self.times())
        return {a: TableInput(t, u[:, j], f"designed input u_{a}")
                for j, a in enumerate(self.actuators)}


def table_text(excitation: Excitation, metadata: Mapping[str, str] | None = None) -> str:
    """The input table: ``# key: value`` lines, a header ``t [s], u_<cylinder> [V], ...``,
    one row per sample."""
    t = excitation.times()
    u = excitation.evaluate(t)
    lines = [f"# {k}: {str(v).replace(chr(10), ' ')}" for k, v in (metadata or {}).items()]
    lines.append(", ".join(["t [s]"] + [f"u_{a} [V]" for a in excitation.actuators]))
    for i in range(len(t)):
        lines.append(", ".join([f"{t[i]:.10g}"] + [f"{x:.10g}" for x in u[i]]))
    return "\n".join(lines) + "\n"


def write_input_table(excitation: Excitation, path, overwrite: bool = False,
                      metadata: Mapping[str, str] | None = None) -> Path:
    """Write the input table (see :func:`table_text`) to ``path``; never replaces a file
    unless ``overwrite``."""
    return write_text(path, table_text(excitation, metadata), overwrite)


def read_input_table(path, actuators: Sequence[str]) -> dict[str, TableInput]:
    """The inputs of ``actuators`` from one table file with a column ``u_<cylinder>``
    (V or mV) per cylinder and a time column (s or ms); InputError naming the file and the
    missing column."""
    return {a: TableInput.from_csv(path, f"u_{a}") for a in actuators}
