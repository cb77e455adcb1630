"""Compile once, fast calls: the model's numeric functions from compiled code, now.

``Model``'s methods (kinematics, joint_space, forward_dynamics, actuator_space,
to_actuator, from_actuator) and ``linearize`` switch themselves to compiled code after
their first calls (``mechanics/fast_path.py``, ``linearize._Compiled``): one C call from
Python each, 1-3 µs on a quiet machine (linearize about 2 µs: most of it its closed form),
with every check of the virtual machine's path (shapes, NaN and inf in and out, toggles).
``FastModel(model)`` compiles them all at once (no warm-up; once per model content,
cached on disk) and offers them in one place, the linearization of eq. 33 as a tuple.
Shapes, units and errors as ``Model``'s.
"""

from __future__ import annotations

from redyn.control.linearize import _Compiled
from redyn.mechanics.fast_path import NAMES
from redyn.mechanics.model import Model
from redyn.plant.system import HydraulicSystem


class FastModel:
    """``model``'s numeric functions and ``system``'s linearization (default: the model's
    actuator-space system), compiled now; RuntimeError without a working C compiler."""

    def __init__(self, model: Model, system: HydraulicSystem | None = None):
        self.model, self.n, self.m = model, model.n, model.n_act
        for name in NAMES:
            if name in ("from_actuator", "actuator_space") and not model.fully_actuated:
                continue
            if model._fast.build(name) is None:
                raise RuntimeError("no working C compiler: FastModel is unavailable")
        self.system = system or HydraulicSystem(model)
        #: the compiled linearization itself: _lin(z, u[, p]) -> Linearization
        self._lin = _Compiled(self.system).call

    def kinematics(self, q):
        """(d (m,) m, J (m, n) m/rad, H (m, n, n) m/rad²) at q (n,) rad."""
        return self.model.kinematics(q)

    def joint_space(self, q, qdot):
        """(M (n, n) kg m², C q̇ (n,) N m, G (n,) N m)."""
        return self.model.joint_space(q, qdot)

    def forward_dynamics(self, q, qdot, f):
        """q̈ (n,) rad/s² for cylinder forces f (m,) N."""
        return self.model.forward_dynamics(q, qdot, f)

    def to_actuator(self, q, qdot):
        """(d (m,) m, ḋ (m,) m/s)."""
        return self.model.to_actuator(q, qdot)

    def from_actuator(self, d, ddot):
        """(q (n,) rad, q̇ (n,) rad/s) on the reference branch."""
        return self.model.from_actuator(d, ddot)

    def actuator_space(self, d, ddot):
        """(D_d (m, m) kg, C_d ḋ (m,) N, G_d (m,) N) of eq. 15."""
        return self.model.actuator_space(d, ddot)

    def linearization(self, z, u, p=None):
        """(ż (n_z,), A (n_z, n_z), B (n_z, m), C (m, n_z), D (m, m)) at z, u (V), p
        (default nominal), as ``linearize``."""
        L = self._lin(z, u) if p is None else self._lin(z, u, p)
        return L.zdot, L.A, L.B, L.C, L.D
