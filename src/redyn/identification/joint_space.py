"""Identification of underactuated machines (a crane with a hanging load): the record
measures the cylinders, the model runs in joint coordinates (issue 22).

The state is (q, q̇, pressures); a measured length is an output, d = d(q), whose
sensitivity is J(q) ∂q/∂w. The run starts at rest at the measured lengths with the
unactuated coordinates in static balance: q and the cylinder forces f solve d(q) = d₀ and
G(q) = Jᵀ(q) f (the load hangs still), the cap pressures then from the rod pressures,
A1 P1 − A2 P2 = f.
"""

from __future__ import annotations

import numpy as np

from redyn.errors import InputError
from redyn.plant.rest import LEVER_FIELDS, levers


def rest_configuration(model, d0, q_guess) -> tuple[np.ndarray, np.ndarray]:
    """(q (n,) rad, f (m,) N) at rest at lengths d0 (m,) m: d(q) = d0, G(q) = Jᵀ f, by
    Newton from q_guess with the exact J and a finite-difference ∂G/∂q."""
    n, m = model.n, len(model.actuator_names)
    q = np.asarray(q_guess, float).copy()
    d0 = np.asarray(d0, float)

    def residual(q, f):
        d, J, _ = model.kinematics(q)
        G = model.joint_space(q, np.zeros(n))[2]
        return np.concatenate([d - d0, G - J.T @ f]), J

    f = np.linalg.lstsq(model.kinematics(q)[1].T, model.joint_space(q, np.zeros(n))[2],
                        rcond=None)[0]
    for _ in range(50):
        r, J = residual(q, f)
        if np.max(np.abs(r[:m])) < 1e-12 and np.max(np.abs(r[m:])) < 1e-9 * (
                1 + np.max(np.abs(f))):
            return q, f
        K = np.zeros((m + n, n + m))
        for j in range(n):
            h = 1e-7
            qp, qm = q.copy(), q.copy()
            qp[j] += h
            qm[j] -= h
            K[:, j] = (residual(qp, f)[0] - residual(qm, f)[0]) / (2 * h)
        K[m:, n:] = -J.T
        step = np.linalg.lstsq(K, -r, rcond=None)[0]
        q, f = q + step[:n], f + step[n:]
    raise InputError(f"no rest configuration of '{model.name}' at the measured lengths "
                     f"{np.round(d0, 6)} m (the unactuated coordinates find no balance)")


class JointRest:
    """``rest_state(d0, p_rod, p) -> (z, ∂z/∂d0, ∂z/∂p_rod, ∂z/∂p)`` (SI) of a joint-space system,
    as ``Plant.rest_state`` gives it for the actuator-space one."""

    def __init__(self, system):
        self.system, self.model = system, system.model
        exp = self.model.mechanism.experiment
        self.q_guess = np.asarray(exp.initial_q if exp else self.model.mechanism.q_reference,
                                  float)
        self.actuators = dict(self.model.mechanism.actuators)
        names = system.parameter_names
        #: the parameters the drives' levers read (rest.levers: a rack's radius, ...)
        self._lever_rows = [k for k, x in enumerate(names) if x.partition(".")[0] in
                            self.actuators and x.partition(".")[2] in LEVER_FIELDS]

    def _z(self, d0, pr, values=None):
        q, f = rest_configuration(self.model, d0, self.q_guess)
        self.q_guess = q
        A1, A2 = np.array([levers(a, act, float(x), values)      # f = a1 P1 − a2 P2
                           for (a, act), x in zip(self.actuators.items(), d0)], float).T
        pc = (f + A2 * pr) / A1
        return self.system._pack((q, np.zeros(self.model.n)), pc, pr)

    def __call__(self, d0, pr, p=None):
        """(z, ∂z/∂d0, ∂z/∂p_rod, ∂z/∂p) on the file's masses (the identification refuses
        inertial parameters in joint space), the drives' levers of p (∂z/∂p: theirs only)."""
        d0, pr = np.asarray(d0, float), np.asarray(pr, float)
        names = self.system.parameter_names
        pv = self.system.parameter_vector() if p is None else np.asarray(p, float).ravel()
        values = dict(zip(names, pv))
        z = self._z(d0, pr, values)
        dz_dw = np.zeros((len(z), len(names)))
        for k in self._lever_rows:
            h = 1e-7 * max(1.0, abs(pv[k]))
            up, down = dict(values), dict(values)
            up[names[k]], down[names[k]] = pv[k] + h, pv[k] - h
            dz_dw[:, k] = (self._z(d0, pr, up) - self._z(d0, pr, down)) / (2 * h)
        m = len(d0)
        dz_dd, dz_dp = np.zeros((len(z), m)), np.zeros((len(z), m))
        for j in range(m):
            h = 1e-6
            e = np.zeros(m)
            e[j] = h
            dz_dd[:, j] = (self._z(d0 + e, pr, values) - self._z(d0 - e, pr, values)) / (2 * h)
            e[j] = 1e3
            dz_dp[:, j] = (self._z(d0, pr + e, values) - self._z(d0, pr - e, values)) / 2e3
        self._z(d0, pr, values)
        return z, dz_dd, dz_dp, dz_dw


def length_channels(model, Z: np.ndarray, S: np.ndarray, q_rows) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """(d (m, N) m, ∂d/∂w (n_w, m, N)) from the SI states Z (n_z, N) and their
    sensitivities S (n_w, n_z, N): d = d(q), ∂d/∂w = J(q) ∂q/∂w, sample by sample."""
    N, m = Z.shape[1], len(model.actuator_names)
    D, JD = np.empty((m, N)), np.empty((S.shape[0], m, N))
    for k in range(N):
        d, J, _ = model.kinematics(Z[q_rows, k])
        D[:, k] = d
        JD[:, :, k] = S[:, q_rows, k] @ J.T
    return D, JD
