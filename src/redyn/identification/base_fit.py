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
Writing a model file from β writes this point (model_update.py). A slewing machine's π
has ten entries per body (mechanics/inertial_spatial.py), its consistent point rigid
bodies' tensors (positive definite pseudo-inertia): base_fit_spatial.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.identification import base_fit_spatial as spatial
from redyn.mechanics.inertial import (
    PAYLOAD,
    UNITS,
    body_names,
    inertial_parameters,
    is_inertial,
    standard_parameters,
)

#: The unknown standing for every base parameter in identify's fit list.
BASE = "base"
#: Bounds of a base parameter: β₀ ± BOUND × its scale (further, the nearest point soon
#: has a negative mass or inertia).
BOUND = 0.5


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
    is (nearly) zero; bodies: (prefix, first π index) of the bodies that move; held: the
    labels of the base parameters no named parameter moves (a slewing machine's cylinder
    parts' off-axis entries), not fitted and numbered out of ``names``."""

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
    held: tuple[str, ...] = ()

    @classmethod
    def of(cls, model, prior: Mapping[str, float]) -> "BaseMap":
        """The map of ``model`` around the named inertial values ``prior``."""
        mech = model.mechanism
        bp = model.base_parameters()
        pi_names = model.inertial_names
        B = bp.matrix(len(pi_names))
        pi0 = standard_parameters(mech, prior)
        W, bodies, targets = np.zeros((len(pi0), len(pi0))), [], []
        if mech.slew is not None:         # ten per body (base_fit_spatial.py)
            values = {**inertial_parameters(mech), **prior}
            for j, prefix in enumerate(body_names(mech)):
                if prefix == PAYLOAD or values[f"{prefix}.mass"] <= 0:
                    continue
                link = prefix.startswith("links.")
                n = np.array([values[f"{prefix}.{f}"] for f in spatial.fields(prefix)])
                W[10 * j:10 * j + 10, 10 * j:10 * j + 10] = spatial.weight(n, link)
                bodies.append((prefix, 10 * j))
                targets += [f"{prefix}.{f}" for f in spatial.fields(prefix)]
        for j, prefix in enumerate(body_names(mech) if mech.slew is None else ()):
            m, mx, my, io = pi0[4 * j:4 * j + 4]
            if prefix == PAYLOAD or m <= 0:
                continue
            cx, cy = mx / m, my / m
            ic = io - m * (cx * cx + cy * cy)
            # T = ∂π/∂named at the prior, D the named parameters' sizes: W = T D Tᵀ, so that
            # a com that moves carries I_O with it (I_c stays, to first order).
            link = prefix.startswith("links.")
            T = _body_T(link, m, cx, cy)
            D = _body_sizes(m, (cx, cy) if link else (cx,), ic) ** 2
            W[4 * j:4 * j + 4, 4 * j:4 * j + 4] = (T * D) @ T.T
            bodies.append((prefix, 4 * j))
            targets += [f"{prefix}.{f}" for f in _body_fields(prefix)]
        A = B @ W @ B.T
        # A slewing machine's cylinder part is a body of four named numbers (its com on
        # its axis, its tensor diag(axial, I, I)): the β of only its other entries (m c_y,
        # I_xy, ...; zero in every model file) are not parameters of the file, held.
        free = np.flatnonzero(np.diag(A) > 1e-20 * np.diag(A).max())
        held = tuple(_label(pi_names, B[i], bp.independent[i])
                     for i in range(bp.rank) if i not in set(free))
        B, A = B[free], A[np.ix_(free, free)]
        d = np.sqrt(np.diag(A))                         # each β relative to its own size
        if np.linalg.matrix_rank(A / np.outer(d, d)) < len(free):
            raise InputError(f"model '{model.name}': some base parameters combine only held "
                             "entries (the payload, massless bodies) and cannot be fitted")
        P = W @ B.T @ np.linalg.inv(A)
        beta0 = B @ pi0
        scales = np.where(np.abs(beta0) > 0.1 * d, np.abs(beta0), d)
        labels = tuple(_label(pi_names, B[k], bp.independent[i]) for k, i in enumerate(free))
        units = tuple(UNITS[pi_names[bp.independent[i]].rsplit(".", 1)[1]] for i in free)
        return cls(tuple(f"{BASE}.{k + 1}" for k in range(len(free))), labels, units, B, P,
                   pi0, beta0, scales, tuple(targets), tuple(bodies), mech, held)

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
        """The named values of ``targets`` at π(β) (the affine map of the fit; a body's
        mass may come out negative, its I_c too: the dynamics, linear in π, stay right)."""
        return self.named_of(self.pi0 + self.P @ (np.asarray(beta, float) - self.beta0))

    def named_of(self, pi) -> dict[str, float]:
        """The named values of ``targets`` of the standard parameters π (n_π,)."""
        out = {}
        if self.mech.slew is not None:
            for prefix, j in self.bodies:
                if pi[j] == 0:
                    raise InputError(f"base parameters that give '{prefix}' no mass")
                n = spatial.named_of(prefix.startswith("links."), pi[j:j + 10])
                out.update({f"{prefix}.{f}": v for f, v in zip(spatial.fields(prefix), n)})
            return {k: float(v) for k, v in out.items()}
        for prefix, j in self.bodies:
            m, mx, my, io = pi[j:j + 4]
            if m == 0:
                raise InputError(f"base parameters that give '{prefix}' no mass")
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
            if self.mech.slew is not None:
                k = len(spatial.fields(prefix))
                G[row:row + k, j:j + 10] = spatial.dnamed_dpi(prefix.startswith("links."),
                                                              named[row:row + k])
                row += k
                continue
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


def _body_sizes(m, c, ic) -> np.ndarray:
    """The sizes of one body's named values (m, c (1 or 2), I_c): m; L for a com;
    max(I_c, m L²) for the inertia, L = max(|c|, √(I_c / m), 0.1 m)."""
    L = max(math.hypot(*c), math.sqrt(max(ic, 0.0) / m), 0.1)
    return np.array([m] + [L] * len(c) + [max(ic, m * L * L)])


def _sizes(bm: BaseMap, prior: Mapping[str, float]) -> np.ndarray:
    """(n_t,) the size of each target (``_body_sizes``) at the named values ``prior``."""
    out = []
    for prefix, _ in bm.bodies:
        c = ([prior[f"{prefix}.com_x"], prior[f"{prefix}.com_y"]] if prefix.startswith("links.")
             else [prior[f"{prefix}.com"]])
        out += list(_body_sizes(prior[f"{prefix}.mass"], c, prior[f"{prefix}.inertia"]))
    return np.array(out)


def consistent_point(bm: BaseMap, beta, prior: Mapping[str, float],
                     chosen=None) -> dict[str, float]:
    """The named inertial parameters (``targets``) nearest to ``prior`` (each relative to
    its size, ``_sizes``) whose base parameters are ``beta``, with every mass > 0, inertia
    about the com ≥ 0 and cylinder-part com ≥ 0 (what a model file may hold): SLSQP, then
    one step along the affine map in π (B P = I) puts B π on β to round-off. The model
    file written from fitted base parameters (model_update.write_model). Raises InputError
    when no such point exists."""
    if bm.mech.slew is not None:     # positive definite tensors (base_fit_spatial.py)
        return spatial.consistent_point(bm, beta, prior, chosen)
    from scipy.optimize import minimize  # late: a slow import

    beta = np.asarray(beta, float)
    names = list(bm.targets)
    n0 = np.array([prior[n] for n in names])
    size = _sizes(bm, prior)
    idx = {n: i for i, n in enumerate(names)}
    lo = np.full(len(names), -np.inf)
    for n, i in idx.items():
        kind = n.rsplit(".", 1)[1]
        if kind == "mass":
            lo[i] = 1e-3 * n0[i]
        elif kind == "inertia" or (kind == "com" and not n.startswith("links.")):
            lo[i] = 0.0
    # SLSQP keeps a margin from the bounds at zero, that the last step (~1e-14) cannot cross.
    margin = np.where(lo == 0.0, 1e-9 * size, 0.0)

    def pi_of(u):
        return standard_parameters(bm.mech, {**prior, **dict(zip(names, n0 + u * size))})

    def constraint(u):
        return (bm.B @ pi_of(u) - beta) / bm.scales

    def constraint_jac(u):
        n = n0 + u * size
        return (bm.B @ _dpi_dnamed(bm, n) * size) / bm.scales[:, None]

    u0 = np.clip(np.zeros(len(names)), (lo + margin - n0) / size, np.inf)
    res = minimize(lambda u: 0.5 * float(u @ u), u0, jac=lambda u: u, method="SLSQP",
                   bounds=list(zip((lo + margin - n0) / size, [None] * len(names))),
                   constraints=[{"type": "eq", "fun": constraint, "jac": constraint_jac}],
                   options={"maxiter": 200, "ftol": 1e-14})
    n = n0 + res.x * size
    if not res.success or np.max(np.abs(constraint(res.x))) > 1e-6 or np.any(n < lo):
        raise InputError("the fitted base parameters have no physically consistent set of "
                         "masses (> 0), coms and inertias (≥ 0) near the prior "
                         f"({res.message}): write fewer of them (which='identifiable') "
                         "or fit on a richer record")
    pi = pi_of(res.x)
    point = bm.named_of(pi + bm.P @ (beta - bm.B @ pi))     # B π = β to round-off
    bad = [f"{k} = {v:.4g}" for k, v in point.items() if v < lo[idx[k]]]
    if bad:
        raise InputError(f"the consistent point of the base parameters has {', '.join(bad)}")
    return point


def _body_T(link: bool, m, cx, cy=0.0) -> np.ndarray:
    """∂π_body/∂named (4, 4) of a link (m, c_x, c_y, I_c), (4, 3) of a cylinder part
    (m, c, I_c; its m c_y is 0)."""
    if link:
        return np.array([[1, 0, 0, 0], [cx, m, 0, 0], [cy, 0, m, 0],
                         [cx * cx + cy * cy, 2 * m * cx, 2 * m * cy, 1]], float)
    return np.array([[1, 0, 0], [cx, m, 0], [0, 0, 0], [cx * cx, 2 * m * cx, 1]], float)


def _dpi_dnamed(bm: BaseMap, n) -> np.ndarray:
    """T = ∂π/∂targets (n_π, n_t) at the named values n (n_t,)."""
    T = np.zeros((len(bm.pi0), len(n)))
    row = 0
    for prefix, j in bm.bodies:
        link = prefix.startswith("links.")
        size = 4 if link else 3
        T[j:j + 4, row:row + size] = _body_T(link, *n[row:row + size - 1])
        row += size
    return T


def base_truth(true: Mapping[str, float], bm: BaseMap | None) -> dict[str, float]:
    """β of a synthetic record's true inertial parameters (the file's for the others)."""
    if bm is None or not true:
        return {}
    beta = bm.beta({n: v for n, v in true.items() if is_inertial(n)})
    return dict(zip(bm.names, map(float, beta)))
