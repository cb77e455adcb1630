"""Comparing an FMU's run (FMPy) with ``redyn.simulate``: shared by test_fmu and
test_fmu_cli. The FMU's variable names are redyn's series names: u_<cylinder> in,
d_, ddot_, p_cap_, p_rod_<cylinder> and q_<coordinate> out."""

from __future__ import annotations

import casadi as ca
import numpy as np
from fmu_runtime import signals

from redyn.export.fmu.hold import staircase
from redyn.plant.inputs import Input
from redyn.plant.simulate import valve_inputs
from redyn.plant.system import HydraulicSystem


def outputs_of(model) -> list[str]:
    """The FMU's outputs: per cylinder, per coordinate, and p_supply for a supply whose
    pressure is a state."""
    source = model.mechanism.supply.source if model.mechanism.supply else None
    return ([f"{k}_{a}" for a in model.actuator_names for k in ("d", "ddot", "p_cap", "p_rod")]
            + [f"q_{c}" for c in model.coordinate_names]
            + (["p_supply"] if source is not None and source.kind != "constant" else []))


def experiment_signals(model, h: float, duration: float, inputs=None) -> np.ndarray:
    """The valve inputs (``inputs`` as ``redyn.simulate`` takes them, default the
    experiment's) sampled every h s, as FMPy takes them (it interpolates linearly)."""
    t = np.arange(round(duration / h) + 1) * h
    return signals(t, {f"u_{a}": inp.evaluate(t)
                       for a, inp in zip(model.actuator_names, valve_inputs(model, inputs))})


def held_signals(model, h: float, duration: float, inputs=None) -> np.ndarray:
    """The same inputs held every h s as FMPy takes them: ``redyn.export.fmu.hold.staircase``,
    each jump a repeated time, which FMPy makes an input event (event mode, the new value
    set, CVode re-initialized). Model exchange needs it: the inputs of
    ``experiment_signals`` FMPy sets only at its output points and without telling CVode,
    whose step has already gone past the point (CV_NORMAL), so that each new value lands
    inside a step whose history knows the old derivative (docs/fmu-model-exchange.md)."""
    t, u = staircase(model, h, duration, inputs)
    return signals(t, {f"u_{a}": u[:, i] for i, a in enumerate(model.actuator_names)})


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


def check_derivatives(model, inst, seed: int = 7, samples: int = 2) -> None:
    """Assert that the ME instance ``inst`` (fmu_runtime.Instance, freed here) gives
    HydraulicSystem.rhs as its derivatives and its exact Jacobian (states and inputs) as
    its directional derivatives, at random states: chamber pressures in [1, 12] MPa,
    spools open, any supply pressure, velocities ~ 0.05 (m/s or rad/s)."""
    system = HydraulicSystem(model)
    inst.initialize()
    rng = np.random.default_rng(seed)
    states = [f"z.{s}" for s in system.state_names()]
    ders, inputs = [f"der({s})" for s in states], [f"u_{a}" for a in model.actuator_names]
    p = system.parameter_vector()
    jac_u = ca.Function("ju", [system.z, system.u, system.p],
                        [ca.jacobian(system.zdot, system.u)])
    z0 = system.experiment_state()
    for _ in range(samples):
        z = z0.copy()
        for i, s in enumerate(system.state_names()):
            if s.startswith(("p_cap", "p_rod")):
                z[i] = rng.uniform(1e6, 12e6)
            elif s.startswith(("x_v", "v_v")):
                z[i] = rng.uniform(-0.5, 0.5)
            elif s == "p_supply":
                z[i] = rng.uniform(8e6, 15e6)
            elif s.endswith("_dot") or s.startswith("ddot"):
                z[i] = rng.normal(0, 0.05)
        u = rng.uniform(-6, 6, len(inputs))
        inst.set_states(z)
        inst.set(dict(zip(inputs, u)))
        np.testing.assert_allclose(inst.derivatives(), system.rhs(0, z, u, p).full().ravel(),
                                   rtol=1e-12, atol=1e-9)
        J = np.column_stack([inst.directional(ders, [k], [1.0]) for k in states + inputs])
        nz = system.n_z
        scale = np.abs(J).max() + 1
        np.testing.assert_allclose(J[:, :nz], system.jacobian(0, z, u, p).full(),
                                   rtol=1e-10, atol=1e-12 * scale)
        np.testing.assert_allclose(J[:, nz:], jac_u(z, u, p).full(), rtol=1e-10,
                                   atol=1e-12 * scale)
    inst.free()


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
