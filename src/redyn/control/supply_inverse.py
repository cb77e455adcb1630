"""The supply pressure along a feedforward motion, for a supply with a pressure state.

Assumption (quasi-static supply line): the line's own compression V_s/β ṗ_s is neglected,
so at every sample p_s is the steady pressure at which the supply part's own law gives
ṗ_s = 0 for the flow the valves draw, q_P (m³/s), and (load sensing) the LS pressure p_LS:

* pump with relief valve: Q_p − Q_r(p_s) = q_P, i.e. p_s on the relief characteristic,
  between P_cr and P_cr + ΔP_ov while the pump delivers more than the valves take;
  where q_P ≥ Q_p the pump cannot deliver (flag "supply": p_s is then the lowest pressure
  searched, P_T, and the valves cannot pass the demand);
* load sensing: Q_p(p_s, p_LS) − Q_u(p_s, p_LS) = q_P, i.e. p_s a regulator band times
  q_P/Q_max below min(p_LS + margin, cut-off); where q_P exceeds the flow limit, flagged.

The root is found by bisection on the part's own ``rate`` (monotone: decreasing in p_s),
so the inverse uses exactly the law the simulator integrates.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def steady_supply_pressure(supply, q_drawn, p_ls=None):
    """(p_s (N,) Pa, short (N,) bool): the steady supply pressure for the drawn flows
    q_drawn (N,) m³/s (and LS pressures p_ls (N,) Pa); short where no pressure in
    [P_T, highest + 5 MPa] lets the supply deliver q_drawn."""
    q = np.asarray(q_drawn, float)
    pls = np.full(q.shape, float(supply.p_tank)) if p_ls is None else np.asarray(p_ls, float)
    ps, qs, ls = ca.SX.sym("ps"), ca.SX.sym("q"), ca.SX.sym("pls")
    rate = ca.Function("supply_rate", [ps, qs, ls], [supply.rate(ps, qs, 1.0, ls)])
    f = rate.map(max(q.size, 1))

    def r(p):
        return np.array(f(p[None, :], q[None, :], pls[None, :])).ravel()

    lo = np.full(q.shape, float(supply.p_tank))
    hi = np.full(q.shape, float(supply.highest_pressure()) + 5e6)
    short = r(lo) <= 0
    for _ in range(50):
        mid = (lo + hi) / 2
        up = r(mid) > 0                 # still filling: the steady pressure is higher
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    return (lo + hi) / 2, short


def drawn_flows(valve, xv, p1, p2, ps, pt, p_ls=None):
    """(q_P (N,) m³/s the valve draws from the supply, load signal (N,) Pa) at spool
    positions xv and pressures p1, p2, ps (N,) Pa, through the valve's own port_flows."""
    x, a, b, s, l = (ca.SX.sym(n) for n in ("x", "p1", "p2", "ps", "pls"))
    _, _, qp = valve.port_flows(x, a, b, s, pt, l if p_ls is not None else None)
    sig = valve.load_pressure(x, a, b, pt) if hasattr(valve, "load_pressure") else pt + 0 * x
    n = len(xv)
    f = ca.Function("drawn", [x, a, b, s, l], [qp, sig]).map(n)
    pls = np.zeros(n) if p_ls is None else np.asarray(p_ls, float)
    args = [np.broadcast_to(np.asarray(v, float), (n,))[None, :] for v in (xv, p1, p2, ps, pls)]
    q, g = f(*args)
    return np.array(q).ravel(), np.array(g).ravel()
