"""The CasADi functions an FMU needs beyond ``redyn codegen``'s, from one HydraulicSystem.

``redyn codegen`` exports the right-hand side of eq. 33 and the BDF step; an FMU also
needs its initial state, its outputs and the Jacobian behind the directional
derivatives. With n coordinates, m cylinders, n_z states, n_u = m inputs, n_y outputs:

    rest(q (n,) rad, p_rod (m,) Pa, p (n_p,)) -> z (n_z,), d (m,) m, p_cap (m,) Pa,
                                       residual (N m), scale (N m)
        rest at q with rod pressures p_rod, the cap pressures from the static balance
        A1 P1 - A2 P2 = f, Jᵀ f = G (``HydraulicSystem.equilibrium``; f by least squares
        for an underactuated machine, whose residual |Jᵀ f - G| must be small);
    outputs(z, u, p) -> y (n_y,): per cylinder d (m), ḋ (m/s), P1, P2 (Pa), then q (rad);
    jacobian(z, u, p) -> ∂[ż; y]/∂[z; u] (n_z + n_y, n_z + n_u), dense, exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.plant.system import HydraulicSystem

#: Output quantities per cylinder, in order, and the joint quantity after them.
CYLINDER_OUTPUTS = ("d", "ddot", "p_cap", "p_rod")
JOINT_OUTPUT = "q"


@dataclass(frozen=True, eq=False)
class FmuFunctions:
    """rest, outputs and jacobian of ``system`` (module docstring), and the structural
    sparsity of the jacobian (``dependencies``: row -> columns, for ModelStructure)."""

    system: HydraulicSystem
    rest: ca.Function
    outputs: ca.Function
    jacobian: ca.Function
    dependencies: tuple[tuple[int, ...], ...]

    @property
    def n_y(self) -> int:
        return self.outputs.numel_out(0)


def fmu_functions(system: HydraulicSystem, prefix: str) -> FmuFunctions:
    """The FMU's functions of ``system``, named ``<prefix>_rest`` and so on."""
    s = system
    out = s.outputs
    y = ca.vertcat(*[out[k][i] for i in range(s.n_act) for k in CYLINDER_OUTPUTS],
                   out[JOINT_OUTPUT])
    # eq. 33 is autonomous: t only completes the signature of the exported rhs.
    zdot, y = (ca.substitute(e, s.t, ca.DM(0)) for e in (s.zdot, y))
    jac = ca.jacobian(ca.vertcat(zdot, y), ca.vertcat(s.z, s.u))
    pattern = np.array(ca.DM(jac.sparsity(), 1).full()) != 0
    dependencies = tuple(tuple(int(c) for c in np.flatnonzero(row)) for row in pattern)
    outputs = ca.Function(f"{prefix}_outputs", [s.z, s.u, s.p], [ca.densify(y)],
                          ["z", "u", "p"], ["y"])
    jacobian = ca.Function(f"{prefix}_jacobian", [s.z, s.u, s.p], [ca.densify(ca.cse(jac))],
                           ["z", "u", "p"], ["jac"])
    return FmuFunctions(s, _rest(s, f"{prefix}_rest"), outputs, jacobian, dependencies)


def _rest(system: HydraulicSystem, name: str) -> ca.Function:
    """rest(q, p_rod, p) of the module docstring, in the state layout of ``system``."""
    model = system.model
    sym, n, m = system.symbolic, model.n, model.n_act      # G on the masses of p
    q, p_rod = ca.SX.sym("q", n), ca.SX.sym("p_rod", m)
    d, J, G = (ca.substitute(e, sym.q, q) for e in (sym.d, sym.J, sym.G))
    # Jᵀ f = G: exactly for a square J, else by least squares (J Jᵀ) f = J G.
    f = ca.solve(J.T, G) if m == n else ca.solve(ca.mtimes(J, J.T), ca.mtimes(J, G))
    residual = ca.norm_2(ca.mtimes(J.T, f) - G)
    scale = ca.fmax(1, ca.norm_2(G))
    areas = [(a.hydraulics.area_cap, a.hydraulics.area_rod)
             for a in model.mechanism.actuators.values()]
    p_cap = ca.vertcat(*[(f[i] + a2 * p_rod[i]) / a1 for i, (a1, a2) in enumerate(areas)])
    if system.coordinates == "actuator":
        z = ca.vertcat(*[ca.vertcat(d[i], 0, p_cap[i], p_rod[i]) for i in range(m)])
    else:
        z = ca.vertcat(q, ca.DM.zeros(n), *[ca.vertcat(p_cap[i], p_rod[i]) for i in range(m)])
    z = ca.vertcat(z, ca.DM.zeros(system.n_z - z.shape[0]))     # spool states: closed, at rest
    return ca.Function(name, [q, p_rod, system.p], [ca.densify(z), d, p_cap, residual, scale],
                       ["q", "p_rod", "p"], ["z", "d", "p_cap", "residual", "scale"])
