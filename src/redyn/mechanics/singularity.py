"""Toggles (singular configurations): one measure of J = ∂d/∂q, two named thresholds.

A cylinder force f (m,) acts on the machine as τ = Jᵀ f, so the singular values of J (m, n)
are the cylinders' lever arms (m/rad); the smallest vanishes at a toggle, where a cylinder
is aligned with the radius it drives, and J⁻¹ and the actuator-space model (eq. 15) grow
without bound. redyn judges every configuration by one number,

    lever ratio  s(q) = σ_min(J(q)) / σ_max(J(q_ref)),

the weakest lever arm in units of the strongest at the model's reference configuration
(dimensionless; at the reference itself it is 1/cond J), against two thresholds:

* ``SINGULAR`` (1e-6): below it J is numerically not invertible (solving with it loses six
  digits more than at the reference): ``Model`` raises SingularConfigurationError, and a
  model file whose reference configuration is below it is refused;
* ``NEAR_TOGGLE`` (0.1): a simulation warns (``plant/events.py``) where s falls below this
  fraction of its value at the reference, i.e. σ_min below a tenth of the reference's:
  a cylinder force moves the machine ten times less than there.

A dyad (two links joined at an inner pin, DESIGN 3b) toggles where its two links align:
its transmission angle (the acute angle between them at the inner pin) vanishes and its
G_own, hence J, becomes singular. It is judged by that angle, which J's lever ratio sees
only through the cylinder that drives the dyad, against the same two kinds of threshold:
``TOGGLE_ANGLE`` (2°, Model raises) and ``NEAR_TOGGLE_ANGLE`` (15°, a run warns).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: Lever ratio below which J counts as singular: Model raises.
SINGULAR = 1e-6

#: Fraction of the reference's lever ratio below which a simulation warns of a toggle.
NEAR_TOGGLE = 0.1

#: Transmission angle (deg) of a dyad below which it counts as at a toggle: Model raises.
TOGGLE_ANGLE = 2.0
#: Transmission angle (deg) below which a simulation warns that a dyad nears a toggle.
NEAR_TOGGLE_ANGLE = 15.0


def lever_arm(J) -> np.ndarray:
    """σ_min of J (..., m, n) in m/rad, per leading index: the cylinders' weakest lever arm.

    One or two cylinders (m ≤ 2 ≤ n) in closed form, so that a run's thousands of samples
    cost a few vector operations: ‖J‖_F² = σ₁² + σ₂², σ₁σ₂ = √det(J Jᵀ) = √(Σ_{i<j} M_ij²)
    over the 2 × 2 minors M_ij (Cauchy-Binet), σ_min = σ₁σ₂ / σ_max; as accurate as the
    minors at a toggle, to ~1e-8 relative where σ₁ ≈ σ₂. Otherwise the SVD. No cylinder
    (m = 0): inf, nothing to lose."""
    J = np.asarray(J, float)
    m, n = J.shape[-2:]
    if m == 0 or n == 0:
        return np.full(J.shape[:-2], np.inf)
    if m == 1:
        return np.linalg.norm(J[..., 0, :], axis=-1)
    if m != 2 or n < 2:
        return np.linalg.svd(J, compute_uv=False)[..., -1]
    a, b = J[..., 0, :], J[..., 1, :]
    i, j = np.triu_indices(n, 1)
    product = np.sqrt(np.sum((a[..., i] * b[..., j] - a[..., j] * b[..., i]) ** 2, axis=-1))
    frobenius = np.sum(a * a + b * b, axis=-1)
    spread = np.sqrt(np.maximum(frobenius ** 2 - 4 * product ** 2, 0.0))   # σ₁² − σ₂²
    largest = np.sqrt((frobenius + spread) / 2)
    return np.divide(product, largest, out=np.zeros_like(product), where=largest > 0)


def lever_ratio(J, J_ref) -> np.ndarray:
    """s = σ_min(J) / σ_max(J_ref) (...,) of J (..., m, n) against the reference J_ref (m, n)."""
    J_ref = np.asarray(J_ref, float)
    return lever_arm(J) / (np.linalg.norm(J_ref, 2) if J_ref.size else 1.0)


def lever_ratio_sx(J: ca.SX, J_ref: np.ndarray) -> ca.SX | None:
    """``singularity.lever_ratio`` of the symbolic J (m, n) against the number J_ref, in
    the same closed form for m <= 2, through the smallest eigenvalue of J Jᵀ for three
    cylinders (to ~1e-8 of σ_max, ample against SINGULAR), None otherwise (NumPy's)."""
    m, n = J.shape
    scale = float(np.linalg.norm(J_ref, 2)) if J_ref.size else 1.0
    if m == 0 or n == 0:
        return ca.SX(np.inf)
    if m == 1:
        return ca.norm_2(J[0, :].T) / scale
    if m == 3 and n >= 3:
        return ca.sqrt(ca.fmax(_smallest_gram_eigenvalue_3(J), 0)) / scale
    if m != 2 or n < 2:
        return None
    minors = [J[0, i] * J[1, j] - J[0, j] * J[1, i] for i in range(n) for j in range(i + 1, n)]
    product = ca.sqrt(ca.sumsqr(ca.vertcat(*minors)))
    frobenius = ca.sumsqr(J)
    spread = ca.sqrt(ca.fmax(frobenius ** 2 - 4 * product ** 2, 0))
    largest = ca.sqrt((frobenius + spread) / 2)
    return ca.if_else(largest > 0, product / largest, 0) / scale


def _smallest_gram_eigenvalue_3(J: ca.SX) -> ca.SX:
    """The smallest eigenvalue λ₃ of G = J Jᵀ for J (3, n), n ≥ 3 (SX), in closed form.

    The trigonometric root of G's characteristic cubic λ³ − e₁λ² + e₂λ − e₃ is refined by
    λ₃ = e₃ / (e₂ − λ₃(e₁ − λ₃)) (that is λ₃ = λ₁λ₂λ₃ / λ₁λ₂) with e₂ the sum of J's squared
    2 × 2 minors and e₃ of its squared 3 × 3 minors (Cauchy-Binet): as accurate as the
    minors near a toggle, where the cubic alone loses half the digits. NaN where G = c I
    (no spread: the caller's checked path decides)."""
    n = J.shape[1]
    G = ca.mtimes(J, J.T)
    e1 = G[0, 0] + G[1, 1] + G[2, 2]
    rows = [(0, 1), (0, 2), (1, 2)]
    cols = [(i, j) for i in range(n) for j in range(i + 1, n)]
    e2 = ca.sumsqr(ca.vertcat(*[J[a, i] * J[b, j] - J[a, j] * J[b, i]
                                for a, b in rows for i, j in cols]))
    e3 = ca.sumsqr(ca.vertcat(*[ca.det(J[:, [i, j, k]]) for i in range(n)
                                for j in range(i + 1, n) for k in range(j + 1, n)]))
    q = e1 / 3
    off = G[0, 1] ** 2 + G[0, 2] ** 2 + G[1, 2] ** 2
    p = ca.sqrt(((G[0, 0] - q) ** 2 + (G[1, 1] - q) ** 2 + (G[2, 2] - q) ** 2 + 2 * off) / 6)
    B = (G - q * ca.SX.eye(3)) / p
    r = ca.fmin(ca.fmax(ca.det(B) / 2, -1), 1)
    cubic = q + 2 * p * ca.cos(ca.acos(r) / 3 + 2 * np.pi / 3)
    small = ca.fmax(cubic, 0)
    refined = e3 / (e2 - small * (e1 - small))
    return ca.if_else(small < 0.01 * q, refined, cubic)
