"""The criteria of a designed experiment, of the Fisher information F of the fitted
parameters (normalized by their nominal values) with the nuisance unknowns eliminated
(Schur complement): "D" log det, "E" the smallest eigenvalue, "A" −trace of the inverse;
and the standard errors sqrt(diag(F⁻¹)) identify reports for χ²/dof = 1."""

from __future__ import annotations

import math

import numpy as np


def marginal_information(F: np.ndarray, k: int) -> np.ndarray:
    """The information (k, k) of the first k unknowns with the others eliminated:
    F_pp − F_pn F_nn⁻¹ F_np (the inverse of the k × k block of F⁻¹)."""
    if F.shape[0] == k:
        return F
    A, B, C = F[:k, :k], F[:k, k:], F[k:, k:]
    return A - B @ np.linalg.solve(C, B.T)


def criterion_value(F: np.ndarray, k: int, criterion: str) -> float:
    """The design criterion of the information F (n_w, n_w) for its first k unknowns
    (larger is better): "D" log det, "E" smallest eigenvalue, "A" −trace of the inverse;
    −inf where it is singular."""
    try:
        M = marginal_information(F, k)
    except np.linalg.LinAlgError:
        return -math.inf
    M = 0.5 * (M + M.T)
    if criterion == "D":
        sign, logdet = np.linalg.slogdet(M)
        return float(logdet) if sign > 0 else -math.inf
    ev = np.linalg.eigvalsh(M)
    if ev[0] <= 0:
        return -math.inf
    return float(ev[0]) if criterion == "E" else float(-np.sum(1.0 / ev))


def standard_errors(F: np.ndarray, k: int) -> np.ndarray:
    """sqrt(diag(F⁻¹)) (k,) of the first k unknowns; inf along directions F does not see
    (eigenvalues below 1e-12 of the largest), as ``identify`` marks them."""
    F = 0.5 * (F + F.T)
    ev, V = np.linalg.eigh(F)
    singular = ev <= max(ev[-1], 0.0) * 1e-12
    inv = np.where(singular, 0.0, 1.0 / np.where(singular, 1.0, ev))
    std = np.sqrt(np.maximum((V**2) @ inv, 0.0))[:k]
    if singular.any():
        weight = np.max(np.abs(V[:k, singular]), axis=1)
        std = np.where(weight > 1e-3, np.inf, std)
    return std


