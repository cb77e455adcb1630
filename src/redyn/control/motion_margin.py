"""The position loop's stability in the steady motions a reference visits (issue 27).

In motion the built-in PI is a proportional loop (its integral rests while the reference
moves, controllers.py): per cylinder u_i = k_p,i (d_ref,i − d_i). Linearized about the
steady motion at ḋ_i (``trim``; the other cylinders at rest), the loop's matrix is

    A_cl = A − B diag(k_p) C_d          (C_d picks the cylinder lengths d out of z)

and the loop is stable there when every eigenvalue of A_cl has Re λ < 0. A valve-driven
cylinder's oil-column mode is damped by the valve's flow-pressure slope, which shrinks
in a motion that meters out of a loaded chamber: on the forging manipulator retracting,
damping ratio 0.015-0.06 against 0.07-0.15 extending, and the valve's incremental
velocity gain there is 2-3x its gain at ±10 mm/s. The classic bound k_p K_v < 2 ζ_h ω_h
then gives a critical gain far below the one tuned from the mode at rest.

``check_motions`` finds, for each cylinder and each speed of the reference's velocity range
(its fastest speed each way it moves, and half of it; motions slower than SLOWEST_MOTION
are not checked: there the smoothed Coulomb friction's artificial damping F_c/v_s
dominates the linearization), the critical gain of that cylinder, the others at their
gains: the factor on k_p,i at which the loop becomes unstable (bisection on the largest
real part of A_cl's eigenvalues, GROWTH_TOL; the position's own pole at 0 with k_p = 0
is not a growth).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from redyn.control.linearize import linearize
from redyn.control.trim import trim
from redyn.errors import InputError

SLOWEST_MOTION = 4e-3    # m/s (rad/s): slower motions are not checked (see above)
SPEEDS = (1.0, 0.5)      # fractions of the reference's fastest speed each way
GROWTH_TOL = 1e-3        # 1/s: a largest real part below this is stable
BISECTIONS = 30


@dataclass(frozen=True, eq=False)
class MotionCheck:
    """One steady motion: cylinder index i and name, its velocity (m/s or rad/s), the
    critical k_p,i (V/m; inf: stable up to the largest factor tried), and the linearized
    closed loop's A (n_z, n_z), B (n_z, m), C_d (m, n_z)."""

    i: int
    actuator: str
    velocity: float
    critical_kp: float
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    Cd: np.ndarray = field(repr=False)

    def velocity_gain(self) -> float:
        """The valve's incremental velocity gain ∂ḋ_i/∂u_i (m/s per V) in this steady
        motion: the linearization's steady state with the lengths held, every other
        state's rate zero (A_rr δz_r = −B_r δu, r: the states but the lengths)."""
        r = np.flatnonzero(~self.Cd.any(axis=0))
        dz = np.linalg.solve(self.A[np.ix_(r, r)], -self.B[r, self.i])
        rates = self.Cd @ self.A[:, r] @ dz            # ḋ = (A δz)_d
        return float(rates[self.i])

    def growth(self, kp) -> float:
        """The largest real part (1/s) of the loop's eigenvalues with gains kp (m,) V/m
        (< 0: stable in this motion)."""
        return growth(self.A, self.B, self.Cd, kp)

    def oscillatory_growth(self, kp) -> float:
        """The largest real part (1/s) of the loop's oscillatory eigenvalues (|Im λ| > 1
        rad/s: the oil columns), the one a limit cycle grows from."""
        ev = np.linalg.eigvals(self.A - self.B @ np.diag(np.asarray(kp, float)) @ self.Cd)
        osc = ev[np.abs(ev.imag) > 1.0]
        return float(osc.real.max()) if len(osc) else -np.inf


def growth(A, B, Cd, kp) -> float:
    """max Re λ(A − B diag(kp) C_d), 1/s."""
    return float(np.linalg.eigvals(A - B @ np.diag(np.asarray(kp, float)) @ Cd).real.max())


def motion_speeds(velocity_range, i: int) -> list[float]:
    """The velocities (m/s) of cylinder i checked: SPEEDS of the fastest each way the
    reference moves (velocity_range (2, m): the least and the largest ḋ_ref)."""
    lo, hi = (float(velocity_range[0][i]), float(velocity_range[1][i]))
    out = []
    for v in (hi, lo):
        for f in SPEEDS:
            if abs(v) * f >= SLOWEST_MOTION:
                out.append(v * f)
    return out


def check_motions(system, d0, p, kp, velocity_range, upper: float) -> list[MotionCheck]:
    """A MotionCheck per cylinder and checked speed (``motion_speeds``) at the lengths d0
    (m,) m, gains kp (m,) V/m; the critical gains are searched up to ``upper`` x kp (a
    motion the valve cannot reach, trim failing, is skipped: there the valve is
    saturated, not in a linear loop)."""
    names = system.state_names()
    m = system.n_act
    Cd = np.zeros((m, system.n_z))
    for i, a in enumerate(system.actuator_names):
        Cd[i, names.index(f"d_{a}")] = 1.0
    kp = np.asarray(kp, float)
    out = []
    for i, a in enumerate(system.actuator_names):
        for v in motion_speeds(velocity_range, i):
            ddot = np.zeros(m)
            ddot[i] = v
            try:
                op = trim(system, d0, ddot, p)
            except InputError:
                continue
            lin = linearize(system, op.z, op.u, p)
            out.append(MotionCheck(i, a, v, _critical(lin.A, lin.B, Cd, kp, i, upper),
                                   lin.A, lin.B, Cd))
    return out


def _critical(A, B, Cd, kp, i, upper) -> float:
    """The k_p,i (V/m) at which the loop turns unstable (inf: stable up to upper·kp_i)."""
    def stable(c):
        k = kp.copy()
        k[i] *= c
        return growth(A, B, Cd, k) < GROWTH_TOL
    if stable(upper):
        return np.inf
    lo, hi = 0.0, upper
    if not stable(lo):          # unstable without feedback: no P gain helps, none is capped
        return np.inf
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo * kp[i]
