"""A plan's measured channels on a machine without an actuator-space form (fewer
cylinders than coordinates: a boom with a hanging load), in joint coordinates.

The record measures what the rig's sensors see, the cylinder lengths d(q) and the chamber
pressures, so the channels are outputs h(z) = [d(q) (m,), p_cap (m,), p_rod (m,)] of the
joint-space state z = [q, q̇, p_cap, p_rod, ...], and their sensitivities ∂h/∂w = ∂h/∂z · ∂z/∂w,
evaluated for all samples of a segment in one mapped call. The rest state a plan starts
from is identification's (``joint_space.JointRest``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.identification.joint_space import JointRest
from redyn.plant.system import HydraulicSystem


class JointChannels:
    """Outputs of ``system`` (joint coordinates) for a plan; ``rest`` its rest state
    (``joint_space.JointRest``, from the plan's start q0)."""

    def __init__(self, system: HydraulicSystem, q0: np.ndarray):
        model, sym = system.model, system.model.symbolic
        self.system, self.q0 = system, np.asarray(q0, float)
        n, acts, names = model.n, model.actuator_names, system.state_names()
        z = system.z
        d = ca.substitute(sym.d, sym.q, z[:n])
        pc = ca.vertcat(*[z[names.index(f"p_cap_{a}")] for a in acts])
        pr = ca.vertcat(*[z[names.index(f"p_rod_{a}")] for a in acts])
        h = ca.vertcat(d, pc, pr)                      # (3m,): d, p_cap, p_rod
        self.outputs = ca.Function("plan_outputs", [z], [h, ca.jacobian(h, z)])
        self._statics = ca.Function("plan_statics", [sym.q], [sym.d, sym.J, sym.G])
        self._maps: dict[int, ca.Function] = {}
        self._rest = JointRest(system)
        self._rest.q_guess = self.q0.copy()

    def rest(self, d: np.ndarray, p_rod: np.ndarray, p: np.ndarray):
        """(z (n_z,), ∂z/∂d (n_z, m), ∂z/∂p_rod (n_z, m)) at rest at lengths d (m,) m, rod
        pressures p_rod (m,) Pa (on the file's masses: p enters through the pressures
        only)."""
        return self._rest(d, p_rod, p)[:3]

    def lengths(self, q) -> np.ndarray:
        """d (m,) m at q (n,) rad."""
        return np.array(self._statics(q)[0]).ravel()

    def evaluate(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(h (3m, N), ∂h/∂z (N, 3m, n_z)) at the states Z (n_z, N)."""
        N = Z.shape[1]
        if N not in self._maps:
            self._maps[N] = self.outputs.map(N)
        h, H = self._maps[N](Z)
        nz = Z.shape[0]
        return np.array(h), np.array(H).reshape(-1, N, nz).transpose(1, 0, 2)
