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

The rest point is checked too, as creeping through it (``REST``): a loop hunting at rest
slides through its cycle (the double-rod crane's lift, 9 Hz, 45 mm/s peak), so the
linearization at standstill, whose smoothed Coulomb friction adds F_c/v_s of damping
(3e5 N s/m on that lift), hides its instability — stable there with margin 1.6, the same
loop creeping at 4 mm/s grows at +3.2 / +3.6 1/s extending / retracting. A cycle through
rest alternates the two creeps within each period, so the rest point's linearization is
their mean (first-order averaging: A = (A₊ + A₋)/2, B likewise): one direction's light
damping alone (the excavator's boom retracting, critical 64 V/m against 1141 extending)
does not set the rest gain, as a held cylinder does not creep one way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from redyn.control.linearize import linearize
from redyn.control.trim import trim
from redyn.errors import InputError

SLOWEST_MOTION = 4e-3    # m/s (rad/s): slower motions are not checked (see above)
SPEEDS = (1.0, 0.5)      # fractions of the reference's fastest speed each way
REST = (SLOWEST_MOTION, -SLOWEST_MOTION)  # the rest point's creeps (see above)
GROWTH_TOL = 1e-3        # 1/s: a largest real part below this is stable
BISECTIONS = 30
ROUNDS = 4               # of capping in turn (cap_gains)


@dataclass(frozen=True, eq=False)
class MotionCheck:
    """One steady motion: cylinder index i and name, its velocity (m/s or rad/s), the
    critical k_p,i (V/m; inf: stable up to the largest factor tried), and the linearized
    closed loop's A (n_z, n_z), B (n_z, m), C_d (m, n_z); at_rest: the rest point (velocity
    0: the mean of the creeps ``REST``), not a motion of the reference."""

    i: int
    actuator: str
    velocity: float
    critical_kp: float
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    Cd: np.ndarray = field(repr=False)
    at_rest: bool = False
    # (m,) the cylinders' critical k_p,j in this motion, the others at their gains (V/m;
    # inf: not bounded or not searched, ``cap_gains``; None: not searched)
    criticals: np.ndarray | None = field(default=None, repr=False)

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
    """The velocities (m/s) of cylinder i checked: the rest point's creeps (``REST``), then
    SPEEDS of the fastest each way the reference moves (velocity_range (2, m): the least
    and the largest ḋ_ref)."""
    lo, hi = (float(velocity_range[0][i]), float(velocity_range[1][i]))
    out = list(REST)
    for v in (hi, lo):
        for f in SPEEDS:
            if abs(v) * f >= SLOWEST_MOTION:
                out.append(v * f)
    return out


def check_motions(system, d0, p, kp, velocity_range, upper: float) -> list[MotionCheck]:
    """A MotionCheck per cylinder for its rest point (the mean of its creeps, first) and
    per checked speed (``motion_speeds``) at the lengths d0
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
        creeps = []
        for k, v in enumerate(motion_speeds(velocity_range, i)):
            ddot = np.zeros(m)
            ddot[i] = v
            try:
                op = trim(system, d0, ddot, p)
            except InputError:
                continue
            lin = linearize(system, op.z, op.u, p)
            if k < len(REST):
                creeps.append((lin.A, lin.B))
                continue
            out.append(MotionCheck(i, a, v, _critical(lin.A, lin.B, Cd, kp, i, upper),
                                   lin.A, lin.B, Cd))
        if creeps:              # the rest point: the creeps' mean (see the module notes)
            A, B = (sum(x) / len(creeps) for x in zip(*creeps))
            out.insert(len(out) - sum(c.i == i for c in out),
                       MotionCheck(i, a, 0.0, _critical(A, B, Cd, kp, i, upper), A, B, Cd,
                                   at_rest=True))
    return out


def cap_gains(motions, kp, margin: float) -> tuple[np.ndarray, list[MotionCheck]]:
    """(kp (m,) V/m, the motions with their critical gains at it): each k_p,i capped at its
    least critical gain over its own motions / margin, in turn until no cap changes (at
    most ROUNDS: a cylinder's critical gain depends on the others'); then a motion still
    unstable at those gains (unstable even without the moving cylinder's feedback: the
    double-rod crane's lift creeping at rest with the jib's gain) caps the others'
    gains at their critical gains there / margin, and the rounds repeat."""
    kp = np.array(kp, float)
    motions = list(motions)
    for cross in (False, True, False):
        for _ in range(ROUNDS):
            motions = [_with_criticals(c, kp, 2 * margin, cross and
                                       c.growth(kp) >= GROWTH_TOL) for c in motions]
            new = kp.copy()
            for c in motions:
                new = np.minimum(new, c.criticals / margin)
            if np.allclose(new, kp, rtol=1e-6, atol=0):
                break
            kp = new
    return kp, motions


def critical_gain(c: MotionCheck, kp, j: int, upper: float) -> float:
    """Cylinder j's critical k_p,j (V/m) in the motion c, the others at kp (m,) V/m,
    searched up to upper x kp_j (inf: stable up to there)."""
    return _critical(c.A, c.B, c.Cd, np.asarray(kp, float), j, upper)


def _with_criticals(c: MotionCheck, kp, upper, others: bool) -> MotionCheck:
    crit = np.array([_critical(c.A, c.B, c.Cd, kp, j, upper) if j == c.i or others
                     else np.inf for j in range(len(kp))])
    return replace(c, critical_kp=float(crit[c.i]), criticals=crit)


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
