"""Inverse valve models: the input and the chamber pressures that pass given flows.

Along a desired motion the chambers need the flows (into cap and rod, m³/s)

    q_a* = A1 ḋ + C_t (P1 − P2) + V1/β Ṗ1,    q_b* = −A2 ḋ − C_t (P1 − P2) + V2/β Ṗ2

and the pressures must give the force: A1 P1 − A2 P2 = F. Each inverse returns, per
sample, the valve input u (V), P1, P2 (Pa) and flags where the valve or the supply cannot
deliver (then u is the nearest achievable: full opening).

* ``PressureCompensatedValve`` (the paper's, eq. 27-29): the meter-in edge passes
  g(x_v) √(2/ρ) √ΔP whatever the load (the compensator), so its flow fixes σ = p⁻¹(g/gmax)
  of the flow-gain polynomial (beyond the deadband: x_v = ±(x0 + (1 − x0) σ)); the
  meter-out edge, open by the same σ, fixes the other chamber's pressure through its
  orifice; the force balance the first. A few fixed-point passes settle the leakage and
  the compensator saturation (P_s − P < ΔP), which couple them.
* ``ProportionalValve43``: four edges, no compensator: for each rod pressure P2 the
  meter-in flow fixes x_v (bisection on the tabulated openings); P2 is found by bisection
  so that the other port passes its flow.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from redyn.errors import InputError
from redyn.hydraulics.valve import PressureCompensatedValve
from redyn.hydraulics.valve_4_3 import ProportionalValve43
from redyn.native.march import march as native_march


def signed_sqrt(dp, dp_lam):
    """NumPy twin of hydraulics.orifice.signed_sqrt (Pa^0.5)."""
    dp = np.asarray(dp, float)
    r = dp / dp_lam
    lam = np.sqrt(dp_lam) * r * (5 - r ** 2) / 4
    return np.where(np.abs(dp) < dp_lam, lam, np.sign(dp) * np.sqrt(np.abs(dp)))


def inverse_signed_sqrt(s, dp_lam):
    """dp (Pa) with signed_sqrt(dp) = s."""
    s = np.asarray(s, float)
    edge = np.sqrt(dp_lam)
    r = np.clip(0.8 * s / edge, -1, 1)
    for _ in range(30):                      # Newton on r (5 - r²)/4 = s/√dp_lam, monotone
        r = np.clip(r - (r * (5 - r ** 2) / 4 - s / edge) / ((5 - 3 * r ** 2) / 4), -1, 1)
    return np.where(np.abs(s) >= edge, np.sign(s) * s ** 2, r * dp_lam)


def smooth_min(a, b, width):
    """NumPy twin of hydraulics.smooth.smooth_min."""
    gap = a - b
    blend = (a + b) / 2 - (gap ** 2 + width ** 2) / (4 * width)
    return np.where(np.abs(gap) < width, blend, np.minimum(a, b))


def _poly(c, sigma):
    out = np.zeros_like(sigma)
    for ck in reversed(c):
        out = (out + ck) * sigma
    return out


def _sigma(c, level):
    """σ in [0, 1] with p(σ) = level (level clipped to [0, 1]), by bisection."""
    level = np.clip(level, 0, 1)
    lo, hi = np.zeros_like(level), np.ones_like(level)
    for _ in range(50):
        mid = (lo + hi) / 2
        below = _poly(c, mid) < level
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return (lo + hi) / 2


def _ss(dp: float, dl: float) -> float:
    """signed_sqrt for one float."""
    if abs(dp) < dl:
        r = dp / dl
        return math.sqrt(dl) * r * (5 - r * r) / 4
    return math.copysign(math.sqrt(abs(dp)), dp)


def _smin(a: float, b: float, w: float) -> float:
    gap = a - b
    return (a + b) / 2 - (gap * gap + w * w) / (4 * w) if abs(gap) < w else min(a, b)


def march_compensated(v: PressureCompensatedValve, t, F, dd, V1, V2, A1, A2, ct, beta, ps,
                      pt, p0, drop=None, compiled: bool = True):
    """(u, P1, P2, flags) along the samples t (N,) for the pressure-compensated valve:
    backward Euler in the chamber pressures, per step the opening s = p(σ) ∈ [0, 1] and
    the rod pressure P2 from the two chamber balances (the force balance giving P1):

        extending:  s G1 √ΔP_in = D1(P2),   −s G2 √(P2 − P_T) = D2(P2)
        retracting: s G2 √ΔP_in = D2(P2),   −s G1 √(P1 − P_T) = D1(P2)

    D1, D2: the net inflows the cap and the rod chamber need (displacement, leakage and
    compression (V/β)(P − P_prev)/h); one scalar root (Brent) in P2 per branch; the branch
    with s ≥ 0 is taken (the previous one when both are). p0 = (P1, P2) at t[0] (Pa),
    the steady state there (``trim``). ps: a number or (N,) Pa (a supply with a pressure
    state, control/supply_inverse.py); beta: β_e (Pa), or a function of the pressure (Pa)
    evaluated at the previous sample's chamber pressures; drop: the compensator's ΔP,
    default the valve's, or (N,) Pa on a load-sensing supply, p_s − p_LS (``ls_drop``).
    The march runs in C (``native/march.c``, the same arithmetic step for step) unless
    ``compiled`` is False, no compiler works, or ps, beta, drop or the areas A1, A2 vary
    (then in Python)."""
    g1, g2 = v.gain_cap, v.gain_rod
    if g1.deadband != g2.deadband or g1.coefficients != g2.coefficients:
        raise InputError("feedforward: the two flow gains of a valve must share their "
                         "deadband and polynomial")
    k = math.sqrt(2 / v.density)
    x0, c = float(g1.deadband), g1.coefficients
    dl, band, dP = v.dp_laminar, v.saturation_band, v.compensator_dp
    varying = (np.ndim(ps) > 0 or drop is not None or callable(beta) or np.ndim(A1) > 0
               or np.ndim(A2) > 0)
    ps_all = np.broadcast_to(np.asarray(ps, float), (len(t),))
    dP_all = np.broadcast_to(np.asarray(dP if drop is None else drop, float), (len(t),))
    G1, G2 = float(g1.gmax) * k, float(g2.gmax) * k
    out = native_march(t, F, dd, V1, V2, [A1, A2, ct, beta, ps, pt, G1, G2, dl, band, dP,
                                          *p0]) if compiled and not varying else None
    P1, P2, S, sign = out if out is not None else _march(t, F, dd, V1, V2, A1, A2, ct, beta,
                                                          ps_all, pt, p0, G1, G2, dl, band,
                                                          dP_all)
    S[0], sign[0] = S[1], sign[1]
    sigma = _sigma(c, S)
    x_v = np.where(S > 0, sign * (x0 + (1 - x0) * sigma), 0.0)
    p_in = np.where(sign > 0, P1, P2)
    flags = {"valve": S > 1, "supply": ps_all - p_in < dP_all}
    return x_v / v.valve_gain, P1, P2, flags


def _march(t, F, dd, V1, V2, A1, A2, ct, beta, ps, pt, p0, G1, G2, dl, band, dP):
    """(P1, P2, S, sign) (N,): the march of ``march_compensated`` in Python (the fallback
    without a C compiler, and the independent path of ``native/march.c``'s tests); ps, dP:
    numbers or (N,) Pa; beta: a number or a function of the pressure (Pa); A1, A2: numbers
    or (N,) m² (a two-cylinder slew's port levers a_A(ψ), a_B(ψ) in m³/rad, F then in N m)."""
    A1_all = np.broadcast_to(np.asarray(A1, float), (len(t),))
    A2_all = np.broadcast_to(np.asarray(A2, float), (len(t),))
    ps_all = np.broadcast_to(np.asarray(ps, float), (len(t),))
    dP_all = np.broadcast_to(np.asarray(dP, float), (len(t),))
    N = len(t)
    P1, P2, S, sign = np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N)
    P1[0], P2[0] = p0
    lo_p, prev = pt - 1e6, 0.0
    for j in range(1, N):
        p1k, p2k = P1[j - 1], P2[j - 1]
        b1, b2 = (beta(p1k), beta(p2k)) if callable(beta) else (beta, beta)
        c1, c2 = V1[j] / (b1 * (t[j] - t[j - 1])), V2[j] / (b2 * (t[j] - t[j - 1]))
        Fj, vj = F[j], dd[j]
        ps, dP = float(ps_all[j]), float(dP_all[j])
        A1, A2 = float(A1_all[j]), float(A2_all[j])

        def demands(p2):
            p1 = (Fj + A2 * p2) / A1
            leak = ct * (p1 - p2)
            return p1, A1 * vj + leak + c1 * (p1 - p1k), -A2 * vj - leak + c2 * (p2 - p2k)

        def opening(direction, p2):
            p1, D1, D2 = demands(p2)
            if direction > 0:
                return D1 / (G1 * _ss(_smin(dP, ps - p1, band), dl)), p1, D1, D2
            return D2 / (G2 * _ss(_smin(dP, ps - p2, band), dl)), p1, D1, D2

        def residual(direction, p2):
            s_open, p1, D1, D2 = opening(direction, p2)
            if direction > 0:      # the rod side meters out through B -> T
                return D2 + s_open * G2 * _ss(p2 - pt, dl)
            return D1 + s_open * G1 * _ss(p1 - pt, dl)

        # both chambers between lo_p and the supply less half the saturation band, and the
        # meter-in demand >= 0 (D1, D2 grow with P2 through the compression terms): there
        # each residual grows with P2, so its root is unique
        lo = max(lo_p, (A1 * lo_p - Fj) / A2)
        hi = min(ps - band / 2, (A1 * (ps - band / 2) - Fj) / A2)
        found = []
        for direction, which in ((1.0, 1), (-1.0, 2)):
            d_lo, d_hi = demands(lo)[which], demands(hi)[which] if lo < hi else (0, 0)
            if not lo < hi or d_hi <= 0:
                continue
            start = lo if d_lo >= 0 else lo + (hi - lo) * (-d_lo) / (d_hi - d_lo)
            if not residual(direction, start) <= 0 <= residual(direction, hi):
                continue
            p2 = brentq(lambda x: residual(direction, x), start, hi, xtol=1e-3, rtol=1e-12)
            s_open, p1, _, _ = opening(direction, p2)
            found.append((direction, p1, p2, max(s_open, 0.0)))
        if not found:          # no opening balances both chambers: hold the rod pressure
            found = [(prev or 1.0, (Fj + A2 * p2k) / A1, p2k, 0.0)]
        pick = next((f for f in found if f[0] == prev), None) if len(found) > 1 else None
        pick = pick or min(found, key=lambda f: f[3])
        sign[j], P1[j], P2[j], S[j] = pick
        prev = pick[0]
    return P1, P2, S, sign


_TABLES: dict = {}                  # id(valve) -> (valve, x_v grid, {edge: C_d A(x_v)})


def table_43(v: ProportionalValve43):
    """(xs (4001,), {edge: C_d A_k(xs) m²}) of the valve's four edges, once per valve."""
    hit = _TABLES.get(id(v))
    if hit is None or hit[0] is not v:
        xs = np.linspace(-1, 1, 4001)
        x = ca.SX.sym("x")
        tab = {}
        for edge in ("PA", "AT", "PB", "BT"):
            f = ca.Function(edge, [x], [getattr(v, f"opening_{edge}")(x)]).map(len(xs))
            tab[edge] = v.discharge_coefficient * np.array(f(xs[None, :])).ravel()
        if len(_TABLES) > 64:
            _TABLES.clear()
        hit = _TABLES[id(v)] = (v, xs, tab)
    return hit[1], hit[2]


def invert_43(v: ProportionalValve43, qa, qb, F, A1, A2, ps, pt, p_guess=None):
    """(u (N,) V, P1, P2 (N,) Pa, flags) for the 4/3 valve passing the flows qa into the cap
    and qb into the rod chamber (N,) m³/s with A1 P1 − A2 P2 = F (N,) N: for each rod
    pressure the meter-in flow q_a fixes x_v (bisection on the edges' openings tabulated at
    4001 points, ``table_43``, then linear interpolation between the two that bracket it);
    P2 by bisection, so that q_b is passed. flags: "valve" where the demand exceeds the
    fully open valve (u is then ±1/k_v), "supply" where a chamber would need more than P_s.
    (p_guess: unused, for the interface of the compensated march.)"""
    xs, tab = table_43(v)
    k, dl = np.sqrt(2 / v.density), v.dp_laminar
    qa, qb, F = (np.asarray(a, float) for a in (qa, qb, F))

    def flows(xv, p1, p2):
        area = {e: np.interp(xv, xs, tab[e]) for e in tab}
        a = k * (area["PA"] * signed_sqrt(ps - p1, dl) - area["AT"] * signed_sqrt(p1 - pt, dl))
        b = k * (area["PB"] * signed_sqrt(ps - p2, dl) - area["BT"] * signed_sqrt(p2 - pt, dl))
        return a, b

    def spool(p1, p2):
        lo, hi = np.zeros(len(qa), int), np.full(len(qa), len(xs) - 1)
        for _ in range(13):                     # q_a grows with x_v: bisection on the table
            mid = (lo + hi) // 2
            a, _ = flows(xs[mid], p1, p2)
            lo, hi = np.where(a < qa, mid, lo), np.where(a < qa, hi, mid)
        a_lo, _ = flows(xs[lo], p1, p2)
        a_hi, _ = flows(xs[hi], p1, p2)
        w = np.clip((qa - a_lo) / np.where(a_hi > a_lo, a_hi - a_lo, 1.0), 0, 1)
        return np.where(hi > lo, xs[lo] + w * (xs[hi] - xs[lo]), xs[hi])

    ps = np.broadcast_to(np.asarray(ps, float), qa.shape)       # a number or (N,) Pa
    xv, p1, p2, flags = _rod_pressure(flows, spool, qa, qb, F, A1, A2, ps, pt, 48, 1.0)
    return xv / v.valve_gain, p1, p2, flags


def _rod_pressure(flows, spool, qa, qb, F, A1, A2, ps, pt, steps: int, full: float):
    """(x_v, P1, P2 (N,), flags) of the outer bisection both edge inverses share: the rod
    pressure P2 in [P_T − 0.1 MPa, P_s + 0.1 MPa] (``steps`` halvings) where q_b falls as
    P2 rises, P1 from the balance A1 P1 − A2 P2 = F, the spool ``spool(p1, p2)`` passing
    qa; flags: the valve beyond |x_v| ≥ ``full`` without passing qa, a chamber above P_s."""
    lo_p, hi_p = np.full(len(qa), pt - 1e5), ps + 1e5
    for _ in range(steps):
        p2 = (lo_p + hi_p) / 2
        p1 = (F + A2 * p2) / A1
        _, b = flows(spool(p1, p2), p1, p2)
        lo_p, hi_p = np.where(b > qb, p2, lo_p), np.where(b > qb, hi_p, p2)
    p2 = (lo_p + hi_p) / 2
    p1 = (F + A2 * p2) / A1
    xv = spool(p1, p2)
    a, _ = flows(xv, p1, p2)
    scale = np.maximum(np.abs(qa), 1e-6)
    flags = {"valve": (np.abs(xv) >= full) & (np.abs(a - qa) > 1e-3 * scale),
             "supply": (p1 > ps) | (p2 > ps)}
    return xv, p1, p2, flags


def invert_edges(valve, qa, qb, F, A1, A2, ps, pt, p_ls=None):
    """(u (N,) V, P1, P2 (N,) Pa, flags) for any valve with ``port_flows`` (servo, 4/3,
    a valve behind a counterbalance valve: the relief in series with the meter-out edge,
    inverted as the combined orifice the valve itself computes), passing qa into the cap
    and qb into the rod chamber (N,) m³/s with A1 P1 − A2 P2 = F (N,) N, at supply
    pressures ps (N,) Pa: the same two nested bisections as ``invert_43`` (q_a grows with
    x_v ∈ [−1, 1]; q_b falls as P2 rises, the pilot and the load pressure with it), on the
    valve's own flow law instead of a table. flags as ``invert_43``'s."""
    qa, qb, F = (np.asarray(a, float) for a in (qa, qb, F))
    n = len(qa)
    ps = np.broadcast_to(np.asarray(ps, float), (n,))
    pls = np.zeros(n) if p_ls is None else np.asarray(p_ls, float)
    x, a, b, s, l = (ca.SX.sym(k) for k in ("x", "p1", "p2", "ps", "pls"))
    q_a, q_b, _ = valve.port_flows(x, a, b, s, pt, l if p_ls is not None else None)
    fmap = ca.Function("edges", [x, a, b, s, l], [q_a, q_b]).map(n)

    def flows(xv, p1, p2):
        fa, fb = fmap(xv[None, :], p1[None, :], p2[None, :], ps[None, :], pls[None, :])
        return np.array(fa).ravel(), np.array(fb).ravel()

    def spool(p1, p2):
        lo, hi = np.full(n, -1.0), np.full(n, 1.0)
        for _ in range(30):
            mid = (lo + hi) / 2
            fa, _ = flows(mid, p1, p2)
            lo, hi = np.where(fa < qa, mid, lo), np.where(fa < qa, hi, mid)
        return (lo + hi) / 2

    xv, p1, p2, flags = _rod_pressure(flows, spool, qa, qb, F, A1, A2, ps, pt, 40, 1 - 1e-6)
    return xv / valve.valve_gain, p1, p2, flags
