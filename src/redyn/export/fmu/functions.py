"""The CasADi functions an FMU needs beyond ``redyn codegen``'s, from one HydraulicSystem.

``redyn codegen`` exports the right-hand side of eq. 33 and the BDF step; an FMU also
needs its initial state and the rules between its parameters (``initial.py``), its
outputs and the Jacobian behind the directional derivatives. With n coordinates,
m cylinders, n_z states, n_u = m inputs, n_y outputs:

    initial(q, qdot, p_cap, p_rod, p_supply, p), margins(p): see ``initial.py``;
    outputs(z, u, p) -> y (n_y,): per cylinder d (m), ḋ (m/s), P1, P2 (Pa), then q (rad),
        then p_supply (Pa) for a supply whose pressure is a state;
    jacobian(z, u, p) -> ∂[ż; y]/∂[z; u] (n_z + n_y, n_z + n_u), dense, exact;
    brake(z, u, p) -> (4 + n_z,): the swing brake's signals x_v, ψ̇, λ*, g and the lock's
        impulse ∂ż/∂λ (``plant/brake.py``), for a system with a brake (else None).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.export.fmu.initial import Margin, initial_function, margins, margins_function
from redyn.plant.system import HydraulicSystem

#: Output quantities per cylinder, in order, and the joint quantity after them.
CYLINDER_OUTPUTS = ("d", "ddot", "p_cap", "p_rod")
JOINT_OUTPUT = "q"
SUPPLY_OUTPUT = "p_supply"


@dataclass(frozen=True, eq=False)
class FmuFunctions:
    """initial, margins (and their ``rules``), outputs and jacobian of ``system`` (module
    docstring), and the structural sparsity of the jacobian (``dependencies``: row ->
    columns, for ModelStructure)."""

    system: HydraulicSystem
    initial: ca.Function
    margins: ca.Function
    rules: tuple[Margin, ...]
    outputs: ca.Function
    jacobian: ca.Function
    dependencies: tuple[tuple[int, ...], ...]
    brake: ca.Function | None = None

    @property
    def n_y(self) -> int:
        return self.outputs.numel_out(0)


def fmu_functions(system: HydraulicSystem, prefix: str) -> FmuFunctions:
    """The FMU's functions of ``system``, named ``<prefix>_initial`` and so on."""
    s = system
    out = s.outputs
    y = ca.vertcat(*[out[k][i] for i in range(s.n_act) for k in CYLINDER_OUTPUTS],
                   out[JOINT_OUTPUT], *([out[SUPPLY_OUTPUT]] if SUPPLY_OUTPUT in out else []))
    # eq. 33 is autonomous: t only completes the signature of the exported rhs.
    zdot, y = (ca.substitute(e, s.t, ca.DM(0)) for e in (s.zdot, y))
    jac = ca.jacobian(ca.vertcat(zdot, y), ca.vertcat(s.z, s.u))
    pattern = np.array(ca.DM(jac.sparsity(), 1).full()) != 0
    dependencies = tuple(tuple(int(c) for c in np.flatnonzero(row)) for row in pattern)
    outputs = ca.Function(f"{prefix}_outputs", [s.z, s.u, s.p], [ca.densify(y)],
                          ["z", "u", "p"], ["y"])
    jacobian = ca.Function(f"{prefix}_jacobian", [s.z, s.u, s.p], [ca.densify(ca.cse(jac))],
                           ["z", "u", "p"], ["jac"])
    return FmuFunctions(s, initial_function(s, f"{prefix}_initial"),
                        margins_function(s, f"{prefix}_margins"), tuple(margins(s)), outputs,
                        jacobian, dependencies, _brake_function(s, f"{prefix}_brake"))


def _brake_function(s: HydraulicSystem, name: str) -> ca.Function | None:
    """The swing brake's signals (z, u, p) -> (4 + n_z,) as ``brake_events.BrakeRun``
    evaluates them, or None without a brake."""
    i, out = s.brake_drive, s.outputs
    if i is None:
        return None
    signals = ca.vertcat(out["x_v"][i], out["ddot"][i], out["brake_needed"],
                         out["brake_gain"], out["brake_impulse"])
    return ca.Function(name, [s.z, s.u, s.p], [ca.densify(ca.substitute(signals, s.t, ca.DM(0)))],
                       ["z", "u", "p"], ["signals"])

