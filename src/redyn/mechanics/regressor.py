"""The dynamics linear in the inertial parameters: the regressor Y and the base parameters.

In joint space (eq. 12) and in the cylinder coordinates (eq. 15),

    τ = M q̈ + C q̇ + G = Y(q, q̇, q̈) π,          f = J⁻ᵀ τ = Y_d(d, ḋ, d̈) π,

with π the standard parameters of ``mechanics.inertial`` (per body m, m c_x, m c_y, I_O;
on a slewing machine the spatial ten of ``mechanics.inertial_spatial``: m, m c (3), the
tensor about the frame's origin (6)).
Nothing else enters the rigid-body torques: the forces without inertial parameters (the
cylinders' pressures and friction) stand on the other side, τ = Jᵀ f.

Y is built by the same engine (``symbolic.build``) run on π: each body gets mass π_m,
com π_mc / π_m and inertia π_I − |π_mc|² / π_m, which the dynamics are linear in; Y is
∂τ/∂π, evaluated at a π where no mass vanishes (the derivative of a linear map is the same
everywhere). Base parameters (Gautier & Khalil 1990; the robotics literature's
identifiable combinations): the columns of Y stacked over random states are reduced by a
QR with column pivoting; the r independent columns keep their standard parameters, each
dependent one is a combination of them, β = π_indep + K π_dep, and τ = Y[:, indep] β.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

from redyn.mechanics.inertial import (
    body_names,
    build_arguments,
    from_standard,
    standard_names,
)
from redyn.mechanics import inertial_spatial as spatial
from redyn.mechanics.mechanism import Mechanism
from redyn.mechanics.symbolic import build


@dataclass(frozen=True)
class BaseParameters:
    """The identifiable combinations β (r,) of the standard parameters π (n_π,).

    independent: indices (r,) into π of the columns kept; dependent: the others;
    K (r, n_π − r): β = π[independent] + K π[dependent]; names (r,): each β written out
    ("links.boom.mc_x + 0.4 links.arm.m"); tolerance: the rank threshold used.
    """

    names: tuple[str, ...]
    independent: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    tolerance: float

    @property
    def rank(self) -> int:
        return len(self.independent)

    def matrix(self, n_pi: int) -> np.ndarray:
        """B (r, n_π) with β = B π."""
        B = np.zeros((self.rank, n_pi))
        B[np.arange(self.rank), self.independent] = 1.0
        B[:, self.dependent] = self.K
        return B

    def values(self, pi) -> np.ndarray:
        """β (r,) of the standard parameters π (n_π,)."""
        pi = np.asarray(pi, float)
        return pi[self.independent] + self.K @ pi[self.dependent]


class Regressor:
    """Y(q, q̇, q̈) (n, n_π) of one machine, compiled once (CasADi)."""

    def __init__(self, mech: Mechanism):
        self.mechanism = mech
        self.names = standard_names(mech)
        n_pi = len(self.names)
        pi = ca.SX.sym("pi", n_pi)
        bodies, payload = (build_arguments(mech, from_standard(mech, pi)) if mech.slew is None
                           else spatial.standard_bodies(mech, pi))
        s = build(mech, bodies, payload=payload)
        qddot = ca.SX.sym("qddot", mech.n)
        tau = ca.mtimes(s.M, qddot) + s.Cqd + s.G
        Y = ca.substitute(ca.jacobian(tau, pi), pi, ca.DM(_unit_parameters(mech)))
        self._Y = ca.Function("regressor", [s.q, s.qdot, qddot], [ca.cse(Y)])
        self._tau = ca.Function("torques", [s.q, s.qdot, qddot, pi], [tau])

    def __call__(self, q, qdot, qddot) -> np.ndarray:
        """Y (n, n_π) at q (n,) rad, q̇ (n,) rad/s, q̈ (n,) rad/s²."""
        return np.array(self._Y(q, qdot, qddot))

    def batch(self, Q, QD, QDD) -> np.ndarray:
        """Y (N, n, n_π) at N states (N, n) each."""
        N, n = np.shape(Q)
        out = np.array(self._Y.map(N)(np.asarray(Q, float).T, np.asarray(QD, float).T,
                                      np.asarray(QDD, float).T))
        return out.reshape(n, len(self.names), N, order="F").transpose(2, 0, 1)

    def torques(self, q, qdot, qddot, pi) -> np.ndarray:
        """τ (n,) of the engine run on π (n_π,) itself (nonzero masses): a second path."""
        return np.array(self._tau(q, qdot, qddot, pi)).ravel()


def _unit_parameters(mech: Mechanism) -> np.ndarray:
    """π with every mass 1 kg, com at the frame origin, I_O 1 kg m² (a slewing machine's
    tensor the identity): all terms finite."""
    if mech.slew is not None:
        return spatial.unit_parameters(mech)
    return np.tile([1.0, 0.0, 0.0, 1.0], len(body_names(mech)))


def random_states(mech: Mechanism, count: int, seed: int = 0):
    """(Q, QD, QDD) (count, n): q uniform in the working range, q̇ and q̈ standard normal
    (rad/s, rad/s²)."""
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in mech.coordinates])
    hi = np.array([c.upper for c in mech.coordinates])
    n = mech.n
    return (rng.uniform(lo, hi, (count, n)), rng.standard_normal((count, n)),
            rng.standard_normal((count, n)))


def base_parameters(regressor: Regressor, count: int = 60, seed: int = 0,
                    rtol: float = 1e-8) -> BaseParameters:
    """The base parameters from Y stacked at ``count`` random states (``random_states``),
    by a QR with column pivoting of the column-scaled stack; rank: the diagonal of R
    above rtol × its largest entry."""
    Y = regressor.batch(*random_states(regressor.mechanism, count, seed))
    W = Y.reshape(-1, Y.shape[2])
    norms = np.linalg.norm(W, axis=0)
    # A column at round-off (a translating body's m c: the forging manipulator's gripper)
    # is zero: scaled to unit norm it would pass for an independent one.
    live = norms > 1e-10 * norms.max()
    scale = np.where(live, norms, 1.0)
    _, R, perm = scipy.linalg.qr(W / scale, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    r = int(np.sum(diag > rtol * diag[0]))
    independent, dependent = perm[:r], perm[r:]
    # W_dep = W_ind K', K' = R11⁻¹ R12 in the scaled columns; β = π_ind + K π_dep.
    K_scaled = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r:])
    K = K_scaled * scale[dependent][None, :] / scale[independent][:, None]
    K[np.abs(K) < 1e-12 * max(1.0, np.abs(K).max(initial=0.0))] = 0.0
    names = regressor.names
    labels = []
    for i, j in enumerate(independent):
        terms = [names[j]] + [f"{K[i, k]:+.6g} {names[d]}" for k, d in enumerate(dependent)
                              if K[i, k] != 0.0]
        labels.append(" ".join(terms))
    return BaseParameters(tuple(labels), independent, dependent, K, rtol)


def actuator_regressor(model, regressor: Regressor, d, ddot, dddot) -> np.ndarray:
    """Y_d (m, n_π) with f = Y_d π at cylinder lengths d (m,) m, ḋ (m,) m/s, d̈ (m,) m/s²
    (fully actuated machines): q, q̇ from the exact inverse, q̈ = J⁻¹ (d̈ − q̇ᵀ H q̇),
    Y_d = J⁻ᵀ Y."""
    q, qdot = model.from_actuator(d, ddot)
    _, J, H = model.kinematics(q)
    qddot = np.linalg.solve(J, np.asarray(dddot, float) - np.einsum("kij,i,j->k", H, qdot, qdot))
    return np.linalg.solve(J.T, regressor(q, qdot, qddot))
