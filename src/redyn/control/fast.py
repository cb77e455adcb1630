"""Compile once, fast calls: the model's numeric functions as native code (a few µs each).

``FastModel(model)`` offers the same functions as ``Model`` — kinematics, joint_space,
forward_dynamics, actuator_space, to_actuator, from_actuator — and the linearization of
eq. 33, each compiled to C by ``Plant.native_function`` and called through ctypes, with
no CasADi call and no input checks beyond the array sizes: a NaN or infinite result
raises ValueError (the C wrapper checks) instead of being returned. Shapes and units as
``Model``'s; matrices come back as NumPy arrays (CasADi's column-major order undone).
"""

from __future__ import annotations

import casadi as ca

from redyn.mechanics.model import Model
from redyn.plant.compile import Plant
from redyn.plant.system import HydraulicSystem


class FastModel:
    """Native versions of ``Model``'s numeric functions (see the module docstring)."""

    def __init__(self, model: Model, system: HydraulicSystem | None = None):
        s, self.model = model.symbolic, model
        n, m = model.n, model.n_act
        self.n, self.m = n, m
        system = system or HydraulicSystem(model)
        self.system = system
        plant = Plant(system)
        H = ca.vertcat(*[ca.vec(h) for h in s.H]) if s.H else ca.SX(n * n * m, 1)
        qd_sym = ca.SX.sym("qd", n)
        fns = {
            "kinematics": ca.Function("fast_kinematics", [s.q], [s.d, ca.vec(s.J), H]),
            "joint_space": ca.Function("fast_joint_space", [s.q, s.qdot],
                                       [ca.vec(s.M), s.Cqd, s.G]),
            "forward_dynamics": ca.Function("fast_forward_dynamics", [s.q, s.qdot, s.f],
                                            [s.qddot]),
            "to_actuator": ca.Function("fast_to_actuator", [s.q, qd_sym],
                                       [s.d, ca.mtimes(s.J, qd_sym)]),
        }
        if model.fully_actuated:
            J_d = ca.substitute(s.J, s.q, s.q_of_d)
            fns["actuator_space"] = ca.Function("fast_actuator_space", [s.d_sym, s.ddot_sym],
                                                [ca.vec(s.D_d), s.Cd_dd, s.G_d])
            fns["from_actuator"] = ca.Function("fast_from_actuator", [s.d_sym, s.ddot_sym],
                                               [s.q_of_d, ca.solve(J_d, s.ddot_sym)])
        y = system.outputs["d"]
        lin = [ca.substitute(system.zdot, system.t, 0), ca.jacobian(system.zdot, system.z),
               ca.jacobian(system.zdot, system.u), ca.jacobian(y, system.z),
               ca.jacobian(y, system.u)]
        fns["linearization"] = ca.Function("fast_linearization", [system.z, system.u, system.p],
                                           [ca.vec(ca.densify(x)) for x in ca.cse(lin)])
        self._f = {k: plant.native_function(f) for k, f in fns.items()}
        self._p = system.parameter_vector()

    def kinematics(self, q):
        """(d (m,), J (m, n), H (m, n, n)) at q (n,) rad."""
        d, J, H = self._f["kinematics"](q)
        n, m = self.n, self.m
        return d, J.reshape(m, n, order="F"), H.reshape(m, n, n)

    def joint_space(self, q, qdot):
        """(M (n, n), C q̇ (n,), G (n,))."""
        M, c, g = self._f["joint_space"](q, qdot)
        return M.reshape(self.n, self.n, order="F"), c, g

    def forward_dynamics(self, q, qdot, f):
        """q̈ (n,) rad/s²."""
        return self._f["forward_dynamics"](q, qdot, f)

    def to_actuator(self, q, qdot):
        """(d (m,) m, ḋ (m,) m/s)."""
        return self._f["to_actuator"](q, qdot)

    def from_actuator(self, d, ddot):
        """(q (n,) rad, q̇ (n,) rad/s) on the reference branch."""
        return self._f["from_actuator"](d, ddot)

    def actuator_space(self, d, ddot):
        """(D_d (m, m), C_d ḋ (m,), G_d (m,)) of eq. 15."""
        D, c, g = self._f["actuator_space"](d, ddot)
        return D.reshape(self.m, self.m, order="F"), c, g

    def linearization(self, z, u, p=None):
        """(ż (n_z,), A (n_z, n_z), B (n_z, m), C (m, n_z), D (m, m)) at z, u, p (default
        nominal), as ``linearize`` but without its checks."""
        nz, m = self.system.n_z, self.m
        zd, A, B, C, D = self._f["linearization"](z, u, self._p if p is None else p)
        return (zd, A.reshape(nz, nz, order="F"), B.reshape(nz, m, order="F"),
                C.reshape(m, nz, order="F"), D.reshape(m, m, order="F"))
