"""What a co-simulation FMU sees of an input: its samples, held over each step.

A co-simulation master sets the inputs at each communication point t_k = k h and the FMU
holds them over [t_k, t_k + h) (zero-order hold). ``redyn.simulate`` driven by
``held(model, h)`` integrates the same held inputs, so that the two agree to integration
accuracy; against the continuous inputs they differ by O(h) (about 2e-6 m at h = 1 ms on
the paper's experiment). ``staircase`` writes the same held inputs as a table whose jumps
are repeated times, the form in which a model-exchange importer (FMPy) learns of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi
import numpy as np

from redyn.errors import InputError
from redyn.mechanics.model import Model
from redyn.plant.inputs import Input
from redyn.plant.simulate import valve_inputs

_EDGE = 1e-9   # of a period: a time this close below a sample point counts as on it


@dataclass(frozen=True)
class HeldInput(Input):
    """u(t) = inner(h floor(t / h)) [V]: ``inner`` sampled every ``period`` h [s] from
    t = 0 and held in between."""

    inner: Input
    period: float

    def __post_init__(self):
        if not (isinstance(self.period, (int, float)) and np.isfinite(self.period)
                and self.period > 0):
            raise InputError(f"the hold period must be a positive number of seconds, got "
                             f"{self.period!r}")

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return self.inner.evaluate(self.period * np.floor(t / self.period + _EDGE))

    def to_casadi(self, t: casadi.SX) -> casadi.SX:
        return self.inner.to_casadi(self.period * casadi.floor(t / self.period + _EDGE))

    def describe(self) -> str:
        return f"{self.inner.describe()}, sampled every {self.period:g} s and held"


def held(model: Model, period: float, inputs=None) -> dict[str, HeldInput]:
    """The valve inputs of ``model`` (``inputs`` as ``redyn.simulate`` takes them, default
    the model's experiment) as a co-simulation with communication step ``period`` [s]
    holds them: {cylinder: HeldInput}, to pass to ``redyn.simulate``."""
    signals = valve_inputs(model, inputs)
    return {name: HeldInput(signal, float(period))
            for name, signal in zip(model.actuator_names, signals)}


def staircase(model: Model, period: float, duration: float,
              inputs=None) -> tuple[np.ndarray, np.ndarray]:
    """``held(model, period, inputs)`` over [0, duration] as a table whose every jump is a
    repeated time, the value before and then the value after: times (m,) [s], values
    (m, n_a) [V], one column per cylinder. This is how FMPy (and a Modelica
    CombiTimeTable) takes a discontinuous input: each repeated time an input event, at
    which a model-exchange importer re-initializes its integrator
    (docs/fmu-model-exchange.md)."""
    signals = list(held(model, period, inputs).values())
    if not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration > 0):
        raise InputError(f"the duration must be a positive number of seconds, got "
                         f"{duration!r}")
    t = np.arange(round(duration / period) + 1) * float(period)
    u = np.array([s.inner.evaluate(t) for s in signals])
    jumps = np.flatnonzero(np.any(np.diff(u, axis=1) != 0, axis=0)) + 1
    return (np.insert(t, jumps, t[jumps]),
            np.insert(u, jumps, u[:, jumps - 1], axis=1).T)
