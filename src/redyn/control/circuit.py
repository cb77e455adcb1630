"""The circuit as the control layer's inverse models see it (``feedforward``, the built-in
controllers): the parts the model file chose, built on the numbers of p exactly as
``HydraulicSystem`` builds them (hydraulics/build.py): the supply (constant or with a
pressure state), the oil's density and bulk-modulus law, every valve kind with its spool
dynamics, every friction kind.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.hydraulics import build
from redyn.hydraulics.bulk_modulus import ConstantBulkModulus
from redyn.hydraulics.valve_numbers import valve_numbers as hydraulic_valve_numbers


@dataclass(frozen=True)
class ControlDrive:
    """One cylinder's valve (the system's own, overrides included), friction
    (build.Drive's), spool order (0: none) and the spool dynamics (None: none)."""

    valve: object
    friction: object
    friction_kind: str
    spool_order: int
    spool: object = None

    def with_friction(self, force, v, coulomb: float, viscous: float, smoothing: float):
        """force + the friction force [N] at velocities v [m/s] (arrays of one shape); the
        coulomb_viscous and viscous kinds as force + F_c tanh(v/v_s) + beta v in NumPy (as
        the inverses always computed it), Stribeck through the drive's Friction."""
        v = np.asarray(v, float)
        if self.friction_kind != "stribeck":
            return force + coulomb * np.tanh(v / smoothing) + viscous * v
        x = ca.SX.sym("v")
        f = ca.Function("friction", [x], [self.friction.force(x)]).map(max(v.size, 1))
        return force + np.array(f(v.reshape(1, -1))).reshape(v.shape)


@dataclass(frozen=True)
class ControlCircuit:
    """p_supply, p_tank [Pa]; density [kg/m^3]; bulk_modulus: the BulkModulus law beta_e(p)
    [Pa]; drives {cylinder: ControlDrive}; supply: the system's supply part (for a supply
    with a pressure state p_supply is its highest_pressure, see control/supply_inverse.py)."""

    p_supply: float
    p_tank: float
    density: float
    bulk_modulus: object
    drives: dict
    supply: object = None

    @property
    def constant_bulk_modulus(self) -> float | None:
        """beta_e [Pa] when the law is a constant, else None."""
        b = self.bulk_modulus
        return float(b.beta) if isinstance(b, ConstantBulkModulus) else None

    def beta(self, p) -> np.ndarray:
        """beta_e(p) [Pa] at the pressures p (any shape) [Pa]."""
        p = np.asarray(p, float)
        x = ca.SX.sym("p")
        f = ca.Function("beta", [x], [self.bulk_modulus(x)]).map(max(p.size, 1))
        return np.array(f(p.reshape(1, -1))).reshape(p.shape)


def control_circuit(system, p) -> ControlCircuit:
    """The circuit of ``system`` (a HydraulicSystem) on the parameter vector p (n_p,); a
    supply with a pressure state is kept as ``supply`` (its caller, the feedforward, solves
    the steady supply pressure itself: control/supply_inverse.py)."""
    mech = system.model.mechanism
    sup = mech.supply
    par = dict(zip(system.parameter_names, np.asarray(p, float)))
    oil = build.fluid(sup, par)
    supply = build.supply(sup, par, system.options)
    drives = {}
    for name, act in mech.actuators.items():
        d = build.drive(name, act, sup, par, oil, system.options)
        drives[name] = ControlDrive(d.valve, d.friction, act.hydraulics.friction,
                                    d.spool.order if d.spool is not None else 0, d.spool)
    p_s = supply.p_supply if supply.n_states == 0 else supply.highest_pressure()
    return ControlCircuit(float(p_s), float(supply.p_tank), float(oil.density),
                          oil.bulk_modulus, drives, supply)


def valve_numbers(system, p) -> dict[str, float]:
    """hydraulics.valve_numbers of system's circuit on the parameter vector p (n_p,)."""
    par = dict(zip(system.parameter_names, np.asarray(p, float)))
    return hydraulic_valve_numbers(system.model.mechanism, par, system.options)
