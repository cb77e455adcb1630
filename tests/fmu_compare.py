"""Comparing an FMU's run (FMPy) with ``redyn.simulate``: shared by test_fmu and
test_fmu_cli. The FMU's variable names are redyn's series names: u_<cylinder> in,
d_, ddot_, p_cap_, p_rod_<cylinder> and q_<coordinate> out."""

from __future__ import annotations

import numpy as np
from fmu_runtime import signals

from redyn.plant.inputs import Input
from redyn.plant.simulate import valve_inputs


def outputs_of(model) -> list[str]:
    """The FMU's outputs: per cylinder, per coordinate, and p_supply for a supply whose
    pressure is a state."""
    source = model.mechanism.supply.source if model.mechanism.supply else None
    return ([f"{k}_{a}" for a in model.actuator_names for k in ("d", "ddot", "p_cap", "p_rod")]
            + [f"q_{c}" for c in model.coordinate_names]
            + (["p_supply"] if source is not None and source.kind != "constant" else []))


def experiment_signals(model, h: float, duration: float) -> np.ndarray:
    """The experiment's valve inputs sampled every h s, as FMPy takes them."""
    t = np.arange(round(duration / h) + 1) * h
    return signals(t, {f"u_{a}": inp.evaluate(t)
                       for a, inp in zip(model.actuator_names, valve_inputs(model, None))})


def errors(fmu_result, ref, model) -> dict[str, float]:
    """Largest |FMU - redyn.simulate| of positions (m), velocities, pressures (Pa), angles
    (and the supply pressure, Pa)."""
    assert np.allclose(fmu_result["time"], ref.t, rtol=0, atol=1e-9)
    out = {}
    for key, series in (("d", ref.d), ("ddot", ref.ddot), ("p_cap", ref.p_cap),
                        ("p_rod", ref.p_rod)):
        out[key] = max(float(np.abs(fmu_result[f"{key}_{a}"] - series[:, i]).max())
                       for i, a in enumerate(model.actuator_names))
    out["q"] = max(float(np.abs(fmu_result[f"q_{c}"] - ref.q[:, j]).max())
                   for j, c in enumerate(model.coordinate_names))
    if "p_supply" in ref.supply:
        out["p_supply"] = float(np.abs(fmu_result["p_supply"] - ref.supply["p_supply"]).max())
    return out


class Shifted(Input):
    """inner(t + offset): an input seen by a run that starts at offset s."""

    def __init__(self, inner, offset):
        self.inner, self.offset = inner, offset

    def evaluate(self, t):
        return self.inner.evaluate(np.asarray(t, float) + self.offset)

    def to_casadi(self, t):
        return self.inner.to_casadi(t + self.offset)

    def describe(self):
        return f"{self.inner.describe()} from t = {self.offset:g} s"
