"""Fitting the base parameters: the identifiable combinations β = B π of the inertial
parameters (mechanics/regressor.py), as unknowns of identify ("base" in fit).

The plant's parameters are the named ones (mass, com, inertia about the com per body).
A β fixes only r combinations of the standard parameters π; the rest of π is chosen as
the point **nearest to the prior** (the file's values, or identify's ``parameters``) that
has these β, in the norm that scales each body's entries by its own size:

    π(β) = π₀ + P (β − β₀),   P = W Bᵀ (B W Bᵀ)⁻¹,   W = T D Tᵀ per body,

T = ∂π/∂(m, c, I_c) at the prior and D the squares of the sizes (m, L, L, max(I_c, m L²)),
L = max(|c|, √(I_c / m), 0.1 m): the least change of the named parameters relative to
their sizes, to first order (a com that moves carries I_O along, I_c stays).
So B π(β) = β exactly, and an unidentifiable direction of π keeps its prior value. Held
(w = 0): the payload (a point mass at run time, its I_O not free; its combinations go to
the body that carries it), a cylinder part's m c_y (its com lies on its axis) and every
body of zero mass. The named parameters follow from π (com = m c / m, I_c = I_O − m |c|²),
and ∂named/∂β = (∂named/∂π) P, a function of the named values (exact sensitivities).
Writing a model file from β writes this point (model_update.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.mechanics.inertial import body_names, standard_parameters, UNITS, PAYLOAD

#: The unknown standing for every base parameter in identify's fit list.
BASE = "base"
#: Bounds of a base parameter: β₀ ± BOUND × its scale (further, the nearest point soon
#: has a negative mass or inertia).
BOUND = 0.3


def is_base(name: str) -> bool:
    return name == BASE or (name.startswith(BASE + ".") and name[5:].isdigit())


def _label(names, row, independent) -> str:
    """"links.boom.m + 0.42·links.arm.m − 1.1·boom.rod.m": the independent term first."""
    out = names[independent]
    for j, k in enumerate(row):
        if j == independent or k == 0.0:
            continue
        mag = f"{abs(k):.4g}"
        out += f" {'+' if k > 0 else '−'} " + ("" if mag == "1" else f"{mag}·") + names[j]
    return out


def _body_fields(prefix: str) -> tuple[str, ...]:
    return (("mass", "com_x", "com_y", "inertia") if prefix.startswith("links.")
            else ("mass", "com", "inertia"))


@dataclass(frozen=True, eq=False)
class BaseMap:
    """β (r,) ↔ the named inertial parameters ``targets`` (the module docstring).

    names ("base.1", ...), labels (each β as its combination of π), units; B (r, n_π);
    P (n_π, r); pi0, beta0: the prior; scales (r,): |β₀|, or the combination's size when β₀
    is (nearly) zero; bodies: (prefix, first π index) of the bodies that move."""

    names: tuple[str, ...]
    labels: tuple[str, ...]
    units: tuple[str, ...]
    B: np.ndarray
    P: np.ndarray
    pi0: np.ndarray
    beta0: np.ndarray
    scales: np.ndarray
    targets: tuple[str, ...]
    bodies: tuple[tuple[str, int], ...]
    mech: object

    @classmethod
    def of(cls, model, prior: Mapping[str, float]) -> "BaseMap":
        """The map of ``model`` around the named inertial values ``prior``."""
        mech = model.mechanism
        bp = model.base_parameters()
        pi_names = model.inertial_names
        B = bp.matrix(len(pi_names))
        pi0 = standard_parameters(mech, prior)
        W, bodies, targets = np.zeros((len(pi0), len(pi0))), [], []
        for j, prefix in enumerate(body_names(mech)):
            m, mx, my, io = pi0[4 * j:4 * j + 4]
            if prefix == PAYLOAD or m <= 0:
                continue
            cx, cy = mx / m, my / m
            ic = io - m * (cx * cx + cy * cy)
            L = max(math.hypot(cx, cy), math.sqrt(max(ic, 0.0) / m), 0.1)
            # T = ∂π/∂named at the prior, D the named parameters' sizes: W = T D Tᵀ, so that
            # a com that moves carries I_O with it (I_c stays, to first order).
            if prefix.startswith("links."):
                T = np.array([[1, 0, 0, 0], [cx, m, 0, 0], [cy, 0, m, 0],
                              [cx * cx + cy * cy, 2 * m * cx, 2 * m * cy, 1]])
                D = np.array([m, L, L, max(ic, m * L * L)]) ** 2
            else:
                T = np.array([[1, 0, 0], [cx, m, 0], [0, 0, 0], [cx * cx, 2 * m * cx, 1]])
                D = np.array([m, L, max(ic, m * L * L)]) ** 2
            W[4 * j:4 * j + 4, 4 * j:4 * j + 4] = (T * D) @ T.T
            bodies.append((prefix, 4 * j))
            targets += [f"{prefix}.{f}" for f in _body_fields(prefix)]
        A = B @ W @ B.T
        if np.linalg.matrix_rank(A) < bp.rank:
            raise InputError(f"model '{model.name}': some base parameters combine only held "
                             "entries (the payload, massless bodies) and cannot be fitted")
        P = W @ B.T @ np.linalg.inv(A)
        beta0 = B @ pi0
        size = np.sqrt(np.diag(A))
        scales = np.where(np.abs(beta0) > 0.1 * size, np.abs(beta0), size)
        labels = tuple(_label(pi_names, B[i], bp.independent[i]) for i in range(bp.rank))
        units = tuple(UNITS[pi_names[i].rsplit(".", 1)[1]] for i in bp.independent)
        return cls(tuple(f"{BASE}.{i + 1}" for i in range(bp.rank)), labels, units, B, P,
                   pi0, beta0, scales, tuple(targets), tuple(bodies), mech)

    @property
    def rank(self) -> int:
        return len(self.names)

    def beta(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """β (r,) of named inertial parameters (the file's values for the others)."""
        return self.B @ standard_parameters(self.mech, values)

    def bounds(self, i: int) -> tuple[float, float]:
        s = BOUND * self.scales[i]
        return float(self.beta0[i] - s), float(self.beta0[i] + s)

    def named(self, beta) -> dict[str, float]:
        """The named values of ``targets`` at π(β), the nearest-to-prior point."""
        pi = self.pi0 + self.P @ (np.asarray(beta, float) - self.beta0)
        out = {}
        for prefix, j in self.bodies:
            m, mx, my, io = pi[j:j + 4]
            if not m > 0:
                raise InputError(f"base parameters {np.asarray(beta)!r} give '{prefix}' a "
                                 f"mass of {m:.4g} kg")
            if prefix.startswith("links."):
                out.update({f"{prefix}.mass": m, f"{prefix}.com_x": mx / m,
                            f"{prefix}.com_y": my / m,
                            f"{prefix}.inertia": io - (mx * mx + my * my) / m})
            else:
                out.update({f"{prefix}.mass": m, f"{prefix}.com": mx / m,
                            f"{prefix}.inertia": io - mx * mx / m})
        return {k: float(v) for k, v in out.items()}

    def jacobian(self, named):
        """∂targets/∂β (n_t, r) at the named values ``named`` (n_t,) in the order of
        ``targets``: NumPy numbers or a CasADi SX."""
        symbolic = isinstance(named, (ca.SX, ca.MX))
        G = ca.SX(len(self.targets), len(self.pi0)) if symbolic else np.zeros(
            (len(self.targets), len(self.pi0)))
        row = 0
        for prefix, j in self.bodies:
            if prefix.startswith("links."):
                m, cx, cy = named[row], named[row + 1], named[row + 2]
                entries = [(0, j, 1.0), (1, j, -cx / m), (1, j + 1, 1 / m), (2, j, -cy / m),
                           (2, j + 2, 1 / m), (3, j, cx * cx + cy * cy), (3, j + 1, -2 * cx),
                           (3, j + 2, -2 * cy), (3, j + 3, 1.0)]
                size = 4
            else:
                m, c = named[row], named[row + 1]
                entries = [(0, j, 1.0), (1, j, -c / m), (1, j + 1, 1 / m), (2, j, c * c),
                           (2, j + 1, -2 * c), (2, j + 3, 1.0)]
                size = 3
            for r_, col, v in entries:
                G[row + r_, col] = v
            row += size
        return ca.mtimes(G, ca.DM(self.P)) if symbolic else G @ self.P
