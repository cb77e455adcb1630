"""The cylinder forces of an underactuated machine (a hanging load) along a cylinder motion.

A reference d(t) for the m cylinders fixes m of the n joint coordinates; the n − m hanging
ones swing under their own dynamics. With the motion as a constraint d(q) = d_ref(t), the
joint-space equations M q̈ + C q̇ + G = Jᵀ f and the constraint's second derivative
J q̈ + q̇ᵀ H q̇ = a (Baumgarte-stabilized: a = d̈_ref + 2ω(ḋ_ref − J q̇) + ω²(d_ref − d(q)),
ω = 60 rad/s) give

    [M  −Jᵀ] [q̈]   [−C q̇ − G  ]
    [J   0 ] [f ] = [a − q̇ᵀ H q̇]

integrated by RK4 on the sample grid from the machine at rest at t[0] (the hanging
coordinates of q0, the actuated ones projected onto d_ref(t[0])): f (N, m) is the force
the cylinders must deliver, sway included, and q (N, n) the swing it causes. (On a fully
actuated machine this is eq. 15 again, an independent path.)
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.errors import InputError

OMEGA = 60.0      # rad/s, the constraint stabilization


def _function(system):
    s = system.symbolic
    n, m = s.q.numel(), s.d.numel()
    a = ca.SX.sym("a", m)
    qd = s.qdot
    hq = ca.vertcat(*[ca.mtimes([qd.T, H, qd]) for H in s.H])
    K = ca.blockcat([[s.M, -s.J.T], [s.J, ca.SX.zeros(m, m)]])
    rhs = ca.vertcat(-s.Cqd - s.G, a - hq)
    sol = ca.solve(K, rhs)
    motion = ca.Function("constraint_motion", [s.q, qd, system.p], [s.d, ca.mtimes(s.J, qd)])
    solve = ca.Function("constrained", [s.q, qd, system.p, a], [sol[:n], sol[n:]])
    return motion, solve, n, m


def hanging_forces(system, p, traj, t, q0) -> tuple[np.ndarray, np.ndarray]:
    """(f (N, m) N, q (N, n) rad or m) along the Trajectory traj at the times t (N,) s,
    starting at rest from q0 (n,) (its actuated coordinates moved onto d_ref(t[0]))."""
    motion, solve, n, m = _function(system)
    p = ca.DM(p)
    t = np.asarray(t, float)
    mid = (t[1:] + t[:-1]) / 2
    ref = {k: v for k, v in zip("dva", traj.evaluate(t)[:3])}
    refm = {k: v for k, v in zip("dva", traj.evaluate(mid)[:3])}
    q = np.asarray(q0, float).copy()
    for _ in range(20):                     # Gauss-Newton onto d(q) = d_ref(t0), least change
        d, J, _ = system.model.kinematics(q)
        r = ref["d"][0] - d
        if np.abs(r).max() < 1e-10:
            break
        q = q + np.linalg.lstsq(J, r, rcond=None)[0]
    else:
        raise InputError("feedforward: the reference's start d(t0) cannot be reached from "
                         "the machine's initial coordinates")

    def acc(qq, vv, dr, vr, ar):
        d, dv = motion(qq, vv, p)               # d, ḋ of this state
        a = ar + 2 * OMEGA * (vr - np.array(dv).ravel()) + OMEGA ** 2 * (dr - np.array(d).ravel())
        qdd, f = solve(qq, vv, p, a)
        return np.array(qdd).ravel(), np.array(f).ravel()

    N = len(t)
    Q, Fo = np.zeros((N, n)), np.zeros((N, m))
    v = np.zeros(n)
    for j in range(N):
        at = lambda src, k: (src["d"][k], src["v"][k], src["a"][k])   # noqa: E731
        a1, f1 = acc(q, v, *at(ref, j))
        Q[j], Fo[j] = q, f1
        if j == N - 1:
            break
        h = t[j + 1] - t[j]
        a2, _ = acc(q + h / 2 * v, v + h / 2 * a1, *at(refm, j))
        a3, _ = acc(q + h / 2 * (v + h / 2 * a1), v + h / 2 * a2, *at(refm, j))
        a4, _ = acc(q + h * (v + h / 2 * a2), v + h * a3, *at(ref, j + 1))
        q = q + h * (v + h / 6 * (a1 + a2 + a3))
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    if not np.isfinite(Fo).all():
        raise InputError("feedforward: the constrained motion of the hanging coordinates "
                         "diverged (a singular cylinder Jacobian along the reference?)")
    return Fo, Q
