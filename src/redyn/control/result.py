"""The result of a closed-loop run: a SimulationResult with the reference and the error."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redyn.plant.result import SimulationResult


@dataclass(frozen=True, eq=False)
class ClosedLoopResult(SimulationResult):
    """A SimulationResult (every series, CSV, warnings) plus, per cylinder (N, m), the
    reference d_ref (m) and the tracking error = d_ref − d (m). ``stats`` adds the control
    period (s), the controller's name, whether it ran compiled, and the integrator's
    counters summed over the periods."""

    d_ref: np.ndarray | None = None
    error: np.ndarray | None = None

    def columns(self) -> list[tuple[str, str, np.ndarray]]:
        cols = super().columns()
        for key in ("d_ref", "error"):
            arr = getattr(self, key)
            if arr is not None:
                cols += [(f"{key}_{a}", self.unit("d", a), arr[:, i])
                         for i, a in enumerate(self.actuators)]
        return cols

    def tracking(self) -> dict[str, dict[str, float]]:
        """{cylinder: {"max": max |e| (m), "rms": RMS e (m)}} over the run."""
        e = self.error
        return {a: {"max": float(np.max(np.abs(e[:, i]))),
                    "rms": float(np.sqrt(np.mean(e[:, i] ** 2)))}
                for i, a in enumerate(self.actuators)}
