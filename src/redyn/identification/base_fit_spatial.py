"""Base parameters of a slewing machine (base_fit.py on mechanics/inertial_spatial.py):
the map β → named parameters and the physically consistent point, with ten numbers of π
per body.

A front link or the carriage has ten named parameters (mass, com_x, com_y, com_z,
inertia = I_zz and the five other entries of its tensor about the com): a one-to-one
map to its ten entries of π. A cylinder part has four (mass, com along its axis,
inertia about the transverse axes, inertia_axial): its π lies in the subspace
m c_y = m c_z = 0, I_yy = I_zz, I_xy = I_xz = I_yz = 0, which the weight W = T D Tᵀ
(T = ∂π/∂named) keeps π(β) in. The payload is held, as on planar machines.

The consistent point (what ``write_model`` writes) is the nearest to the prior, each named
value relative to its size, whose tensors are those of rigid bodies: a link's
tensor about its com as I_c = tr(Σ) 1 − Σ with Σ = L Lᵀ (L lower triangular with a
positive diagonal: Σ ≻ 0, i.e. the pseudo-inertia is positive definite — every moment
> 0 and the triangle inequality strict; Wensing, Kim & Slotine 2017), a cylinder part's
inertia_axial = 2 s₁², inertia = s₁² + s₂² (Σ = diag(s₂², s₁², s₁²)); masses ≥ 1e-3 of the
prior's and a part's com ≥ 0 as bounds, B π = β as the equality constraint (IPOPT,
which CasADi ships; SLSQP's subproblems fail on these ~80 variables).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Mapping

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.mechanics.inertial_spatial import ENTRIES, LINK_FIELDS, PART_FIELDS, check_tensors

#: The lower bound of a Cholesky diagonal (√(kg m²)) relative to its size: a margin from
#: a singular pseudo-inertia that the last round-off step cannot cross.
MARGIN = 1e-6


def fields(prefix: str) -> tuple[str, ...]:
    """The named parameters of one body, in the order of ``targets``."""
    return LINK_FIELDS if prefix.startswith("links.") else PART_FIELDS


def _tensor(e) -> ca.SX:
    """The symmetric 3 × 3 of entries (xx, yy, zz, xy, xz, yz)."""
    T = ca.SX.zeros(3, 3)
    for k, (i, j) in enumerate(ENTRIES.values()):
        T[i, j] = T[j, i] = e[k]
    return T


def _pi_of(link: bool, n) -> ca.SX:
    """π (10,) of one body's named values n (10 or 4; SX)."""
    if link:
        m, c = n[0], ca.vertcat(n[1], n[2], n[3])
        Ic = _tensor(ca.vertcat(n[5], n[6], n[4], n[7], n[8], n[9]))
        I = Ic + m * (ca.dot(c, c) * ca.SX.eye(3) - ca.mtimes(c, c.T))
        return ca.vertcat(m, m * c, *[I[ij] for ij in ENTRIES.values()])
    m, com, inertia, axial = n[0], n[1], n[2], n[3]
    side = inertia + m * com * com
    return ca.vertcat(m, m * com, 0, 0, axial, side, side, 0, 0, 0)


def _named_of(link: bool, p) -> ca.SX:
    """One body's named values of its π (10,; SX): the left inverse of ``_pi_of``."""
    m = p[0]
    c = ca.vertcat(p[1], p[2], p[3]) / m
    if link:
        I = _tensor(p[4:10])
        Ic = I - m * (ca.dot(c, c) * ca.SX.eye(3) - ca.mtimes(c, c.T))
        return ca.vertcat(m, c, Ic[2, 2], Ic[0, 0], Ic[1, 1], Ic[0, 1], Ic[0, 2], Ic[1, 2])
    return ca.vertcat(m, c[0], 0.5 * (p[5] + p[6]) - m * c[0] * c[0], p[4])


@lru_cache(maxsize=None)
def _functions(link: bool):
    """(π of named, named of π, ∂named/∂π at named, named of the Cholesky variables u,
    T = ∂π/∂named at named)."""
    k = len(LINK_FIELDS if link else PART_FIELDS)
    n, p = ca.SX.sym("n", k), ca.SX.sym("p", 10)
    pi_of = ca.Function("pi_of", [n], [_pi_of(link, n)])
    named_of = ca.Function("named_of", [p], [_named_of(link, p)])
    dnamed = ca.Function("dnamed", [p], [ca.jacobian(_named_of(link, p), p)])
    G = ca.Function("G", [n], [dnamed(pi_of(n))])
    u = ca.SX.sym("u", k)
    if link:          # m, c (3), L (6: l11, l21, l22, l31, l32, l33)
        L = ca.SX.zeros(3, 3)
        for k_, (i, j) in enumerate(zip(*np.tril_indices(3))):
            L[i, j] = u[4 + k_]
        S = ca.mtimes(L, L.T)
        Ic = ca.trace(S) * ca.SX.eye(3) - S
        named = ca.vertcat(u[0], u[1], u[2], u[3], Ic[2, 2], Ic[0, 0], Ic[1, 1], Ic[0, 1],
                           Ic[0, 2], Ic[1, 2])
    else:             # m, com, s1, s2
        named = ca.vertcat(u[0], u[1], u[2] ** 2 + u[3] ** 2, 2 * u[2] ** 2)
    T = ca.Function("T", [n], [ca.jacobian(pi_of(n), n)])
    return pi_of, named_of, G, ca.Function("named_of_u", [u], [named]), T


def _numbers(f, x) -> np.ndarray:
    return np.array(f(ca.DM(np.asarray(x, float)))).squeeze()


def _cholesky_start(link: bool, n) -> np.ndarray:
    """The variables u of one body's named values n (its Σ made positive definite)."""
    n = np.asarray(n, float)
    if link:
        Ic = np.array(ca.DM(_tensor(ca.DM([n[5], n[6], n[4], n[7], n[8], n[9]]))))
        S = 0.5 * np.trace(Ic) * np.eye(3) - Ic
        w, V = np.linalg.eigh(S)
        floor = 1e-4 * max(w.max(), 1e-12)
        L = np.linalg.cholesky((V * np.maximum(w, floor)) @ V.T)
        return np.concatenate([n[:4], L[np.tril_indices(3)]])
    inertia, axial = n[2], max(n[3], 0.0)
    return np.array([n[0], n[1], math.sqrt(axial / 2), math.sqrt(max(inertia - axial / 2,
                                                                    1e-4 * inertia))])


def length(n: np.ndarray, link: bool) -> float:
    """L: the body's size, m (|c|, its radius of gyration, at least 0.1 m)."""
    m = n[0]
    c = n[1:4] if link else n[1:2]
    moments = np.asarray(n[4:10] if link else n[2:4])
    return max(float(np.linalg.norm(c)), math.sqrt(max(float(np.abs(moments).max()), 0.0) / m),
               0.1)


def sizes(n: np.ndarray, link: bool) -> np.ndarray:
    """Each named value's size: m; L for a com; max(|I_c|, m L²) for a tensor entry."""
    L = length(n, link)
    moment = max(float(np.abs(n[4:10] if link else n[2:4]).max()), n[0] * L * L)
    return np.array([n[0], L, L, L] + [moment] * 6 if link else [n[0], L, moment, moment])


def weight(n: np.ndarray, link: bool) -> np.ndarray:
    """W = T D Tᵀ (10, 10) of one body at its named values n (base_fit.BaseMap)."""
    T = np.array(_functions(link)[4](ca.DM(n)))
    return (T * sizes(n, link) ** 2) @ T.T


def pi_of(link: bool, n) -> np.ndarray:
    return _numbers(_functions(link)[0], n)


def named_of(link: bool, p) -> np.ndarray:
    return _numbers(_functions(link)[1], p)


def dnamed_dpi(link: bool, n):
    """∂named/∂π (k, 10) of one body at its named values n (NumPy numbers or SX)."""
    G = _functions(link)[2]
    return G(n) if isinstance(n, (ca.SX, ca.MX)) else np.array(G(ca.DM(np.asarray(n, float))))


def consistent_point(bm, beta, prior: Mapping[str, float], chosen=None) -> dict[str, float]:
    """The named inertial parameters nearest to ``prior`` whose base parameters are
    ``beta`` (those of the mask ``chosen`` (r,), default all; the others free), with
    rigid bodies' tensors (the module docstring). InputError if none."""
    beta = np.asarray(beta, float)
    rows = np.flatnonzero(np.ones(bm.rank, bool) if chosen is None else np.asarray(chosen))
    blocks = []                  # (link, first target, first π index, start u, sizes, n0)
    row = 0
    for prefix, j in bm.bodies:
        link = prefix.startswith("links.")
        n0 = np.array([prior[f"{prefix}.{f}"] for f in fields(prefix)])
        blocks.append((link, row, j, _cholesky_start(link, n0), sizes(n0, link), n0))
        row += len(n0)
    n_t = row
    u = ca.SX.sym("u", n_t)
    named = ca.SX(n_t, 1)
    pi = ca.SX(ca.DM(bm.pi0))
    usc = np.zeros(n_t)
    lo = np.full(n_t, -np.inf)
    for link, r, j, u0, size, n0 in blocks:
        k = len(n0)
        usc[r:r + k] = (np.concatenate([size[:4], np.sqrt(size[4:])]) if link else
                        np.concatenate([size[:2], np.sqrt(size[2:])]))
        named[r:r + k] = _functions(link)[3](u[r:r + k] * usc[r:r + k])
        pi[j:j + 10] = _functions(link)[0](named[r:r + k])
        lo[r] = 1e-3 * n0[0] / usc[r]
        diag = [4, 6, 9] if link else [2, 3]
        lo[[r + d for d in diag]] = MARGIN
        if not link:
            lo[r + 1] = 0.0
    n0_all = np.concatenate([b[5] for b in blocks])
    size_all = np.concatenate([b[4] for b in blocks])
    dev = (named - ca.DM(n0_all)) / ca.DM(size_all)
    obj = 0.5 * ca.dot(dev, dev)
    con = ((ca.mtimes(ca.DM(bm.B[rows]), pi) - ca.DM(beta[rows])) / ca.DM(bm.scales[rows]))
    x0 = np.maximum(np.concatenate([b[3] for b in blocks]) / usc, np.where(
        np.isfinite(lo), lo, -np.inf))
    solver = ca.nlpsol("consistent", "ipopt", {"x": u, "f": obj, "g": con},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                        "ipopt.tol": 1e-12, "ipopt.max_iter": 500})
    res = solver(x0=x0, lbx=np.where(np.isfinite(lo), lo, -np.inf), lbg=0, ubg=0)
    x = np.array(res["x"]).ravel()
    gap = float(np.max(np.abs(np.array(res["g"]))))
    if not solver.stats()["success"] or gap > 1e-6:
        raise InputError("the fitted base parameters have no physically consistent set of "
                         "masses (> 0), coms and inertia tensors (positive definite, the "
                         f"triangle inequality) near the prior ({solver.stats()['return_status']}"
                         f", |B π − β| {gap:.2g} of the scales): write fewer of them "
                         "(which='identifiable') or fit on a richer record")
    p = np.array(ca.Function("pi", [u], [pi])(x)).ravel()
    target = bm.B @ p
    target[rows] = beta[rows]
    point = bm.named_of(p + bm.P @ (target - bm.B @ p))        # B π = β to round-off
    check_tensors(bm.mech, point)
    bad = [f"{k} = {v:.4g}" for k, v in point.items()
           if (k.endswith(".mass") and v <= 0) or (k.endswith(".com") and v < 0)]
    if bad:
        raise InputError(f"the consistent point of the base parameters has {', '.join(bad)}")
    return point
