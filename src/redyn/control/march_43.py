"""The 4/3 valve's inverse where the chamber pressures are a state: a march, and the
spool's crossing of a closed centre.

The quasi-static inverse (``valve_inverse.invert_43``) neglects the compression flows
V/β Ṗ. Near rest that fails: a closed-centre valve then passes only the leakage
C_t (P1 − P2), its pressures are those of that tiny flow, and where the displacement flow
A ḋ overtakes the leakage (ḋ ~ C_t ΔP / A, a tenth of a mm/s) the flows change sign, the
valve is shut in between, and the quasi-static pressures (anything balances a shut valve)
jump to the tank and on to the moving state within a sample. ``march_43`` keeps the
quasi-static solution except around such a crossing (or a reversal of the motion under
load, where the pressures stay far above the tank but still jump between the two
sides' quasi-static states in a sample: ``_starts``): from a spool period before it (or
from where the quasi-static pressures start to jump, if earlier) until the march meets the
quasi-static solution again (its compression flows below 0.1 % of the fully open valve's),
it steps backward Euler in (P1, P2) from the previous sample, as the compensated march
does (``valve_inverse.march_compensated``): per step the rod pressure P2 such that
one spool position x_v passes both net demands

    D1 = A1 ḋ + C_t (P1 − P2) + V1/(β h) (P1 − P1_prev),
    D2 = −A2 ḋ − C_t (P1 − P2) + V2/(β h) (P2 − P2_prev),    A1 P1 − A2 P2 = F;

where no spool position passes them (a step of the force, where the reference's
acceleration jumps, needs a step of the pressures: a compression flow beyond any valve)
the quasi-static sample is kept, and flagged as it flags.

``cross_centre`` then lets the steady input cross the closed centre (where it jumps from
one edge's opening point to the other's, a step the spool's lead would differentiate
twice) in one period of the spool before the jump, a min-jerk step of the centre part
of x_v.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from redyn.control.valve_inverse import _ss, table_43
from redyn.hydraulics.opening import opening_point
from redyn.hydraulics.valve_4_3 import ProportionalValve43

#: The quasi-static pressures "jump" where their compression flows exceed this share of
#: the fully open valve's flow at P_s − P_T (the march meets them again at 1/20 of it).
QUASI_STATIC_SHARE = 0.02


def march_43(v: ProportionalValve43, t, F, xdot, V1, V2, A1, A2, ct, beta, ps, pt,
             quasi_static, width: float = 0.0):
    """(u (N,) V, P1, P2 (N,) Pa, flags) of the 4/3 valve along the samples
    t (N,) s: forces F (N,) N, velocities xdot (N,) m/s, volumes V1, V2 (N,) m³, areas
    A1, A2 m² (numbers or (N,)), leakage ct (m³/(s Pa)), beta: β_e(P) (Pa) of a pressure
    (Pa), ps: supply pressure(s) (Pa), quasi_static = (u, P1, P2, flags) of
    ``invert_43``; flags as its, "valve" and "supply" of a marched sample its own step's;
    width (s): the march starts at least this long before a crossing of the centre (the
    spool's period, over which ``cross_centre`` spreads it). See the module docstring."""
    N = len(t)
    A1, A2, ps = (np.broadcast_to(np.asarray(a, float), (N,)) for a in (A1, A2, ps))
    u_q, p1_q, p2_q = (np.asarray(a, float) for a in quasi_static[:3])
    u, P1, P2 = u_q.copy(), p1_q.copy(), p2_q.copy()
    valve, supply = (np.array(quasi_static[3][k], bool) for k in ("valve", "supply"))
    marched = np.zeros(N, bool)
    _, tab = table_43(v)
    k, edge = math.sqrt(2 / v.density), max(tab["PA"][-1], tab["PB"][-1])
    full = QUASI_STATIC_SHARE * k * edge * np.sqrt(np.maximum(ps - pt, v.dp_laminar))
    h = np.diff(t)
    jumps = np.zeros(N, bool)                    # the quasi-static step's compression flows
    jumps[1:] = np.maximum(V1[1:] / (beta_array(beta, p1_q[:-1]) * h) * np.abs(np.diff(p1_q)),
                           V2[1:] / (beta_array(beta, p2_q[:-1]) * h) * np.abs(np.diff(p2_q))
                           ) > full[1:]
    start = _starts(t, xdot, u_q, p1_q, p2_q, pt, jumps, width)
    if start[1]:                 # from t[0]: the march's own steady state there (the
        step = _step(v, F[0], xdot[0], A1[0], A2[0], ct, 0.0, 0.0, 0.0, 0.0, ps[0], pt)
        if not step[3]:          # leakage-fed pressures of a shut valve are that sensitive)
            u[0], P1[0], P2[0] = step[:3]
            marched[0] = True
    engaged = False
    for j in range(1, N):
        c1, c2 = V1[j] / (beta(P1[j - 1]) * h[j - 1]), V2[j] / (beta(P2[j - 1]) * h[j - 1])
        if engaged and not start[j] and max(abs(c1 * (p1_q[j] - P1[j - 1])),
                                           abs(c2 * (p2_q[j] - P2[j - 1]))) <= full[j] / 20:
            engaged = False          # met the quasi-static solution again (to 0.1 %)
        engaged = engaged or start[j]
        if not engaged:
            continue
        step = _step(v, F[j], xdot[j], A1[j], A2[j], ct, c1, c2, P1[j - 1], P2[j - 1],
                     ps[j], pt)
        if step[3]:              # beyond the valve (a step of the force: the reference's
            engaged = False      # acceleration jumps): the quasi-static sample, as before
            continue
        u[j], P1[j], P2[j] = step[:3]
        marched[j] = True
    u = _hand_over(t, u, u_q, marched, width)
    supply = np.where(marched, (P1 > ps) | (P2 > ps), supply)
    return u, P1, P2, {"valve": valve, "supply": supply}


def _hand_over(t, u, u_q, marched, width):
    """u (N,) V with the step where a march ends (its last input against the quasi-static
    one: the compression flows it still had, under 0.1 % of the open valve's, a few mV
    that the spool's lead would differentiate twice) faded out over a spool period
    (width, s) by a min-jerk, on the quasi-static samples that follow."""
    u = u.copy()
    for e in np.flatnonzero(marched[:-1] & ~marched[1:]) + 1:
        if width <= 0:
            break
        after = np.flatnonzero(marched[e:])
        stop = e + (int(after[0]) if len(after) else len(t) - e)
        s = np.clip((t[e:stop] - t[e - 1]) / width, 0, 1)
        u[e:stop] += (u[e - 1] - u_q[e - 1]) * (1 - s ** 3 * (10 - 15 * s + 6 * s ** 2))
    return u


def _starts(t, xdot, u_q, p1_q, p2_q, pt, jumps, width):
    """(N,) bool: where the march begins, at each crossing of the centre (x_v changes
    side) the valve is shut at: the quasi-static pressures within two samples of it fall
    to the tank (from rest: the leakage no longer balances), or the motion reverses
    (ḋ changes sign within a spool period before it: the net flows change sign, the
    valve passes nothing in between) and the quasi-static pressures jump there (a
    sample's step needs more compression flow than QUASI_STATIC_SHARE of the open valve's:
    no spool position reaches them). A crossing at a stop (a step of the force, ḋ not
    reversing) is left quasi-static. The march begins a spool period (width, s) before
    the crossing, or where the jump began, if earlier."""
    N = len(t)
    start = np.zeros(N, bool)
    for c in np.flatnonzero(np.sign(u_q[1:]) != np.sign(u_q[:-1])) + 1:
        near = slice(max(c - 2, 0), c + 2)
        early = max(1, int(np.searchsorted(t, t[c] - width)))
        around = xdot[early - 1:near.stop]
        reverses = (around < 0).any() and (around > 0).any() and jumps[near].any()
        if min(p1_q[near].min(), p2_q[near].min()) > pt + 1e6 and not reverses:
            continue             # a crossing the pressures follow: quasi-static holds
        while c > early or (c > 1 and jumps[c - 1]):
            c -= 1
        start[c] = True
    return start


def beta_array(beta, p):
    """β_e (Pa) at each of the pressures p (N,) Pa of the scalar law ``beta``."""
    return np.array([beta(x) for x in p])


def _step(v, F, xdot, A1, A2, ct, c1, c2, p1k, p2k, ps, pt):
    """(u V, P1, P2 Pa, beyond the valve) of one backward-Euler step: the rod pressure in
    [P_T − 0.1 MPa, P_s + 0.1 MPa] where q_b(x_v(P2)) − D2(P2) (falling in P2) changes
    sign (Brent, first in ±0.1 MPa of the previous one; no sign change: the nearer end);
    x_v(P2) passes D1 exactly (the edges tabulated: q_a is piecewise linear and
    non-decreasing in x_v). Beyond the valve: fully open without passing D1."""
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

    f = lambda p2: residual(p2)[0]                   # noqa: E731
    lo, hi = pt - 1e5, ps + 1e5
    near = (max(lo, p2k - 1e5), min(hi, p2k + 1e5))
    if f(near[0]) >= 0 >= f(near[1]):
        lo, hi = near
    r_lo, r_hi = f(lo), f(hi)
    if r_lo < 0 or r_hi > 0:                        # no root: the nearer end
        p2 = lo if r_lo < 0 else hi
    else:
        p2 = brentq(f, lo, hi, xtol=1.0, rtol=1e-12)
    _, x, p1, beyond = residual(p2)
    return x / v.valve_gain, p1, float(p2), beyond


def spool_period(spool) -> float:
    """2π/ω (s) of the spool (its bandwidth, first order; natural frequency, second);
    0 without one."""
    if spool is None:
        return 0.0
    return 2 * np.pi / (spool.bandwidth if spool.order == 1 else spool.natural_frequency)


def cross_centre(v: ProportionalValve43, spool, t, u, xdot=None):
    """The steady inputs u (N,) V with each jump across the closed centre (from −x_B to
    +x_A of x_v = k_v u, the edges P->B and P->A opening points) spread over one period
    of the spool (2π/ω; no spool: u as it is) as a min-jerk step that ends at the jump
    (so the spool is at the edge when the growing flow needs it), or starts at t[0] if
    that is later; the opening beyond the centre is kept. A shut
    valve (x_v at or inside the edges: no flow wanted) waits at the edge of the side it
    opens to next. Where the motion reverses there (xdot (N,) m/s changes sign within
    half a period of it: the flows before and after are alike) the step is centred on
    the jump instead, so that what it withholds before it gives back after."""
    xa = float(opening_point(v.opening_PA))
    xb = float(opening_point(v.opening_PB))
    if spool is None or xa + xb <= 0:
        return u
    width = spool_period(spool)
    x = np.asarray(u, float) * v.valve_gain
    side = np.sign(x)
    shut = (x >= -xb - 1e-9) & (x <= xa + 1e-9)     # passing nothing (no leakage to feed):
    side[shut] = 0                                   # on the side of the next open sample
    for j in range(len(side) - 2, -1, -1):
        side[j] = side[j] or side[j + 1]
    for j in range(1, len(side)):
        side[j] = side[j] or side[j - 1]
    centre = np.where(side > 0, xa, np.where(side < 0, -xb, 0.0))
    x = np.where(shut, centre, x)
    jumps = np.flatnonzero(np.diff(centre) != 0) + 1
    smooth = np.full(len(t), centre[0])
    for j in jumps:              # ahead of the jump (the flows before it are the small
        tc = (t[j] + t[j - 1]) / 2             # ones that change sign), after t[0]
        if xdot is not None:
            w = xdot[(t >= tc - width / 2) & (t <= tc + width / 2)]
            if (w < 0).any() and (w > 0).any():        # (ending by t[-1])
                tc = min(tc + width / 2, t[-1])
        s = np.clip((t - max(tc - width, t[0])) / width, 0, 1)
        smooth = smooth + (centre[j] - centre[j - 1]) * s ** 3 * (10 - 15 * s + 6 * s ** 2)
    return (x - centre + smooth) / v.valve_gain
