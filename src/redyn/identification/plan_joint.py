"""A plan's rest state and measured channels on a machine without an actuator-space form
(fewer cylinders than coordinates: a boom with a hanging load), in joint coordinates.

The record measures what the rig's sensors see, the cylinder lengths d(q) and the chamber
pressures, so the channels are outputs h(z) = [d(q) (m,), p_cap (m,), p_rod (m,)] of the
joint-space state z = [q, q̇, p_cap, p_rod, ...], and their sensitivities ∂h/∂w = ∂h/∂z · ∂z/∂w.
The plan starts at rest: at cylinder lengths d the coordinates q(d) solve d(q) = d with
the unactuated directions in static balance (Nᵀ G(q) = 0 for the motions N that leave
every length unchanged, J N = 0: the load hangs still), and the pressures are those of
``HydraulicSystem.equilibrium``. ∂z0/∂d by central differences of that solve, ∂z0/∂p_rod
exactly (the balance is linear in the rod pressures).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from redyn.errors import InputError
from redyn.plant.system import HydraulicSystem

LENGTH_STEP = 1e-6          # m, central differences of the rest state in d
PRESSURE_STEP = 1e4         # Pa (the rest state is linear in the rod pressures)


class JointChannels:
    """Outputs and rest states of ``system`` (joint coordinates) for a plan."""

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

    def lengths(self, q) -> np.ndarray:
        """d (m,) m at q (n,) rad."""
        return np.array(self._statics(q)[0]).ravel()

    def q_at(self, d: np.ndarray) -> np.ndarray:
        """q (n,) rad at rest with cylinder lengths d (m,) m (from the plan's start q0)."""
        def residual(q):
            dq, J, G = (np.array(x) for x in self._statics(q))
            G = G.ravel()
            N = np.eye(len(q)) - np.linalg.pinv(J) @ J        # motions J leaves unseen
            return np.concatenate([dq.ravel() - d, N @ G / max(1.0, np.abs(G).max())])
        sol = least_squares(residual, self.q0, method="lm", xtol=1e-15, ftol=1e-15,
                            gtol=1e-15)
        if not np.all(np.abs(sol.fun) < 1e-9):
            raise InputError(f"no rest state at the cylinder lengths {np.round(d, 6)} m: the "
                             "unactuated coordinates find no static balance there")
        return sol.x

    def rest(self, d: np.ndarray, p_rod: np.ndarray, p: np.ndarray):
        """(z (n_z,), ∂z/∂d (n_z, m), ∂z/∂p_rod (n_z, m)) at rest at lengths d, rod
        pressures p_rod (m,) Pa, parameters p."""
        def z_at(dd, pr):
            return self.system.equilibrium(self.q_at(dd), pr, p)
        z = z_at(d, p_rod)
        m = len(d)
        dz_dd, dz_dp = np.zeros((len(z), m)), np.zeros((len(z), m))
        for i in range(m):
            e = np.zeros(m)
            e[i] = 1.0
            dz_dd[:, i] = (z_at(d + LENGTH_STEP * e, p_rod)
                           - z_at(d - LENGTH_STEP * e, p_rod)) / (2 * LENGTH_STEP)
            dz_dp[:, i] = (self.system.equilibrium(self.q_at(d), p_rod + PRESSURE_STEP * e, p)
                           - z) / PRESSURE_STEP
        return z, dz_dd, dz_dp

    def evaluate(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(h (3m, N), ∂h/∂z (N, 3m, n_z)) at the states Z (n_z, N)."""
        N = Z.shape[1]
        if N not in self._maps:
            self._maps[N] = self.outputs.map(N)
        h, H = self._maps[N](Z)
        nz = Z.shape[0]
        return np.array(h), np.array(H).reshape(-1, N, nz).transpose(1, 0, 2)
