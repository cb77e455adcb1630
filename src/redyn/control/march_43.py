"""The 4/3 valve's inverse where the chamber pressures are a state: a march, and the
spool's crossing of a closed centre.

The quasi-static inverse (``valve_inverse.invert_43``) neglects the compression flows
V/β Ṗ. Near rest that fails: a closed-centre valve then passes only the leakage
C_t (P1 − P2), its pressures are those of that tiny flow, and where the displacement flow
A ḋ overtakes the leakage (ḋ ~ C_t ΔP / A, a tenth of a mm/s) the flows change sign, the
valve is shut in between, and the quasi-static pressures (anything balances a shut valve)
jump to the tank and on to the moving state within a sample. ``march_43`` keeps the
quasi-static solution where its compression flows are small against the valve's flows and
elsewhere steps backward Euler in (P1, P2) from the previous sample, as the compensated
march does (``valve_inverse.march_compensated``): per step the rod pressure P2 such that
one spool position x_v passes both net demands

    D1 = A1 ḋ + C_t (P1 − P2) + V1/(β h) (P1 − P1_prev),
    D2 = −A2 ḋ − C_t (P1 − P2) + V2/(β h) (P2 − P2_prev),    A1 P1 − A2 P2 = F.

``cross_centre`` then lets the steady input cross the closed centre (where it jumps from
one edge's opening point to the other's, a step the spool's lead would differentiate
twice) in one period of the spool, a min-jerk step of the centre part of x_v.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from redyn.control.valve_inverse import _ss, table_43
from redyn.hydraulics.opening import opening_point
from redyn.hydraulics.valve_4_3 import ProportionalValve43

#: A quasi-static sample is kept where its compression flows are below this share of the
#: valve's flow (the quasi-static inverse's own approximation) after the previous sample.
QUASI_STATIC_SHARE = 0.02


def march_43(v: ProportionalValve43, t, F, xdot, V1, V2, A1, A2, ct, beta, ps, pt, p0,
             quasi_static):
    """(u (N,) V, P1, P2 (N,) Pa, flags) of the 4/3 valve along the samples
    t (N,) s: forces F (N,) N, velocities xdot (N,) m/s, volumes V1, V2 (N,) m³, areas
    A1, A2 m² (numbers or (N,)), leakage ct (m³/(s Pa)), beta: β_e(P) (Pa) of a pressure
    (Pa), ps: supply pressure(s) (Pa), p0 = (P1, P2) at t[0] (the trimmed rest state),
    quasi_static = (u, P1, P2, flags) of ``invert_43``; flags as its, "valve" and
    "supply" of a marched sample its own step's. See the module docstring."""
    N = len(t)
    A1, A2, ps = (np.broadcast_to(np.asarray(a, float), (N,)) for a in (A1, A2, ps))
    u_q, p1_q, p2_q = (np.asarray(a, float) for a in quasi_static[:3])
    u, P1, P2 = u_q.copy(), p1_q.copy(), p2_q.copy()
    valve, supply = (np.array(quasi_static[3][k], bool) for k in ("valve", "supply"))
    marched = np.zeros(N, bool)
    P2[0] = p0[1]
    P1[0] = (F[0] + A2[0] * P2[0]) / A1[0]
    marched[0] = True
    for j in range(1, N):
        h = t[j] - t[j - 1]
        c1, c2 = V1[j] / (beta(P1[j - 1]) * h), V2[j] / (beta(P2[j - 1]) * h)
        leak = ct * (p1_q[j] - p2_q[j])
        q1, q2 = A1[j] * xdot[j] + leak, -A2[j] * xdot[j] - leak
        e1, e2 = c1 * (p1_q[j] - P1[j - 1]), c2 * (p2_q[j] - P2[j - 1])
        if (abs(e1) <= QUASI_STATIC_SHARE * abs(q1)
                and abs(e2) <= QUASI_STATIC_SHARE * abs(q2)):
            continue                         # the quasi-static sample, as it was
        u[j], P1[j], P2[j], valve[j] = _step(v, F[j], xdot[j], A1[j], A2[j], ct, c1, c2,
                                             P1[j - 1], P2[j - 1], ps[j], pt)
        marched[j] = True
    # x_v at t[0] for the flows at (P1, P2) there with the compression of the first step
    # (its forward difference, as np.gradient's end): the lead sees no step at the start
    c1, c2 = (V[0] / (beta(P[0]) * (t[1] - t[0])) for V, P in ((V1, P1), (V2, P2)))
    u[0], _, _, valve[0] = _step(v, F[0], xdot[0], A1[0], A2[0], ct, c1, c2,
                                 2 * P1[0] - P1[1], 2 * P2[0] - P2[1], ps[0], pt,
                                 fixed=P2[0])
    supply = np.where(marched, (P1 > ps) | (P2 > ps), supply)
    return u, P1, P2, {"valve": valve, "supply": supply}


def _step(v, F, xdot, A1, A2, ct, c1, c2, p1k, p2k, ps, pt, fixed=None):
    """(u V, P1, P2 Pa, beyond the valve) of one backward-Euler step: the rod pressure in
    [P_T − 0.1 MPa, P_s + 0.1 MPa] where q_b(x_v(P2)) − D2(P2) (falling in P2) changes
    sign (Brent, first in ±0.1 MPa of the previous one); x_v(P2) passes D1 exactly (the
    edges tabulated: q_a is piecewise linear and non-decreasing in x_v). ``fixed``: that
    rod pressure, only x_v sought. Beyond the valve: fully open without passing D1."""
    xs, tab = table_43(v)
    k, dl = math.sqrt(2 / v.density), v.dp_laminar

    def residual(p2):
        p1 = (F + A2 * p2) / A1
        leak = ct * (p1 - p2)
        d1 = A1 * xdot + leak + c1 * (p1 - p1k)
        d2 = -A2 * xdot - leak + c2 * (p2 - p2k)
        qa = k * (tab["PA"] * _ss(ps - p1, dl) - tab["AT"] * _ss(p1 - pt, dl))
        x = float(np.interp(d1, qa, xs))
        qb = k * (float(np.interp(x, xs, tab["PB"])) * _ss(ps - p2, dl)
                  - float(np.interp(x, xs, tab["BT"])) * _ss(p2 - pt, dl))
        return qb - d2, x, p1, not qa[0] <= d1 <= qa[-1]

    if fixed is None:
        f = lambda p2: residual(p2)[0]               # noqa: E731
        lo, hi = pt - 1e5, ps + 1e5
        near = (max(lo, p2k - 1e5), min(hi, p2k + 1e5))
        if f(near[0]) >= 0 >= f(near[1]):
            lo, hi = near
        r_lo, r_hi = f(lo), f(hi)
        if r_lo < 0 or r_hi > 0:                    # no root: the nearer end
            fixed = lo if r_lo < 0 else hi
        else:
            fixed = brentq(f, lo, hi, xtol=1.0, rtol=1e-12)
    _, x, p1, beyond = residual(fixed)
    return x / v.valve_gain, p1, float(fixed), beyond


def cross_centre(v: ProportionalValve43, spool, t, u):
    """The steady inputs u (N,) V with each jump across the closed centre (from −x_B to
    +x_A of x_v = k_v u, the edges P->B and P->A opening points) spread over one period
    of the spool (2π/ω; no spool: u as it is) as a min-jerk step centred on the jump (not
    before t[0]); the opening beyond the centre is kept."""
    xa = float(opening_point(v.opening_PA))
    xb = float(opening_point(v.opening_PB))
    if spool is None or xa + xb <= 0:
        return u
    omega = spool.bandwidth if spool.order == 1 else spool.natural_frequency
    width = 2 * np.pi / omega
    x = np.asarray(u, float) * v.valve_gain
    side = np.sign(x)
    for j in range(1, len(side)):            # x_v = 0 exactly: the previous side
        side[j] = side[j] or side[j - 1]
    centre = np.where(side > 0, xa, np.where(side < 0, -xb, 0.0))
    jumps = np.flatnonzero(np.diff(centre) != 0) + 1
    smooth = np.full(len(t), centre[0])
    for j in jumps:
        tc = max((t[j] + t[j - 1]) / 2, t[0] + width / 2)
        s = np.clip((t - tc) / width + 0.5, 0, 1)
        smooth = smooth + (centre[j] - centre[j - 1]) * s ** 3 * (10 - 15 * s + 6 * s ** 2)
    return (x - centre + smooth) / v.valve_gain
