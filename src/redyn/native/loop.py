"""Sampled-data loops in C: a plant integrated by redyn's BDF between the samples of a
controller, with the input held over each period (zero-order hold).

``SampledLoop(ode, ctrl, n_u)`` compiles the held right-hand side ode(t, x, [p, u]) (u:
the last n_u parameters), its Jacobian, the BDF carried across periods (``bdf.py``'s
``HeldStepper``: order, step size, history and Jacobian go on from one period to the
next, the history re-based on each new u by the change of the rows of ode that depend on
u, ``held_jump``) and, optionally, a controller ctrl(t, x, r, xc, cp) -> (u, xc') into one library:
``run`` is then a whole closed loop in one C call; ``stepper`` gives the carried
integration alone, one period per call, for a controller written in Python.
"""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np

from redyn.native.bdf import (
    NEWTON_TOL,
    STAT_NAMES,
    STATUS,
    HeldFunctions,
    HeldStepper,
    bdf_source,
    entry_source,
    held_jump,
    ode_pair,
    split_sources,
    stats_dict,
)
from redyn.native.cache import shared_library_parts

_LOOP = """
/* redyn: n_periods control periods of length period from t0. At each sample t_k the
 * controller {ctrl}(t_k, x_k, R[k], xc, cp) -> (u_k, xc') is evaluated on the scaled state,
 * u_k is held over [t_k, t_k + period] (zero-order hold) and the BDF {bdf}, carried from
 * one period to the next, integrates the plant to the next sample. Returns 0, a BDF
 * failure code, 10 (the controller failed) or 11 (its output is not finite); *n_done
 * periods were completed, x_out (n_done x n), u_out (n_periods x m) hold them; totals
 * (BDF_N_STATS) the integrator's counters. */
int {entry}(long n_periods, double t0, double period, const double* x0, const double* p,
            const double* R, const double* cp, double* xc, double rtol, const double* atol,
            long max_steps, double newton_tol, double* x_out, double* u_out, double* totals,
            long* n_done) {{
  {bdf}_memory mem;
  double x[{n}], pu[{n_p} + {m} + 1], xcn[{n_c} + 1];
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  memcpy(x, x0, {n} * sizeof(double));
  memcpy(pu, p, {n_p} * sizeof(double));
  memset(pu + {n_p}, 0, {m} * sizeof(double));
  for (int i = 0; i < BDF_N_STATS; ++i) totals[i] = 0;
  *n_done = 0;
  int code = {bdf}_begin(&mem, t0, x0, pu, rtol, atol, 0, 0, max_steps, newton_tol);
  if (code) return code;
  for (long k = 0; k < n_periods; ++k) {{
    double t = t0 + k * period, t1 = t0 + (k + 1) * period;
    const casadi_real* arg[{sz_arg} + 1] = {{&t, x, R + k * {n_r}, xc, cp}};
    casadi_real* res[{sz_res} + 1] = {{pu + {n_p}, xcn}};
    if ({ctrl}(arg, res, iw, w, 0)) return 10;
    for (int i = 0; i < {m}; ++i) {{
      if (!(pu[{n_p} + i] - pu[{n_p} + i] == 0)) return 11;
      u_out[k * {m} + i] = pu[{n_p} + i];
    }}
    code = {bdf}_advance(&mem, t1, x_out + k * {n}, totals);
    if (code) return code;
    memcpy(x, x_out + k * {n}, {n} * sizeof(double));
    memcpy(xc, xcn, {n_c} * sizeof(double));
    *n_done = k + 1;
  }}
  return 0;
}}
"""
LOOP_STATUS = {10: "the controller failed", 11: "the controller's output is not finite"}


class SampledLoop:
    """``ode``'s BDF (ode(t, x, [p (n_p,), u (n_u,)]) -> ẋ, x scaled (n,)) compiled with a
    controller ctrl(t, x, r, xc, cp) -> (u, xc') (r: one row of a table (n_r,), xc:
    controller state (n_c,), cp: controller parameters) into a C loop over control
    periods; without a controller only the carried one-period step (``stepper``).
    Thread-safe: every run and every stepper has its own memory."""

    def __init__(self, ode: ca.Function, ctrl: ca.Function | None, n_u: int = 0):
        n, n_pu = ode.numel_in(1), ode.numel_in(2)
        fs, jac = ode_pair(ode, ("loop_ode", "loop_ode_jac"))
        jump = held_jump(fs, n_u, "loop_ode_jump") if n_u else None
        entry = entry_source("redyn_loop_bdf", fs, jac, carry=True, jump=jump)
        functions, loop = [fs, jac] + ([jump] if jump is not None else []), ""
        if ctrl is not None:
            self.m, self.n_r, self.n_c = (ctrl.numel_out(0), ctrl.numel_in(2), ctrl.numel_in(3))
            loop = _LOOP.format(entry="redyn_loop", ctrl=ctrl.name(), bdf="redyn_loop_bdf",
                                n=n, n_p=n_pu - self.m, m=self.m, n_c=max(self.n_c, 1),
                                n_r=self.n_r, sz_iw=ctrl.sz_iw(), sz_w=ctrl.sz_w(),
                                sz_arg=ctrl.sz_arg(), sz_res=ctrl.sz_res())
            functions.append(ctrl)
        bdf = bdf_source(n)
        key = " ".join(f.serialize() for f in functions) + bdf + entry + loop
        others = [f for f in functions if f is not jac]
        lib = shared_library_parts("redyn_loop", key, lambda: split_sources(
            others, jac, "redyn_loop", bdf + entry + loop))
        if lib is None:
            raise RuntimeError("no working C compiler: compiled closed loops are unavailable")
        self.n, self.n_pu, self.controller = n, n_pu, ctrl
        self._lib = ctypes.CDLL(str(lib))
        self._held = HeldFunctions(self._lib, "redyn_loop_bdf", n, n_pu)
        if ctrl is not None:
            d, lng, vp = ctypes.c_double, ctypes.c_long, ctypes.c_void_p
            self._loop = self._lib.redyn_loop
            self._loop.argtypes = [lng, d, d, vp, vp, vp, vp, vp, d, vp, lng, d, vp, vp, vp, vp]
            self._loop.restype = ctypes.c_int

    def stepper(self, rtol: float, atol, max_steps: int = 0) -> HeldStepper:
        """A carried integration of the plant (``HeldStepper``; its ``p`` is [p, u]),
        one control period per ``advance``; one per run and thread."""
        return HeldStepper(self._held, rtol, atol, max_steps, NEWTON_TOL)

    def run(self, x0, p, R, cp, xc0, t0: float, period: float, rtol: float, atol,
            max_steps: int = 0):
        """N = len(R) periods in C -> (status, X (k, n) scaled states at the end of each
        completed period, U (k + 1 at most, m) the held inputs, xc, totals dict)."""
        R = np.ascontiguousarray(R, float)
        N = R.shape[0]
        x0, p = (np.ascontiguousarray(a, float) for a in (x0, p))
        cp = np.ascontiguousarray(cp, float) if np.size(cp) else np.zeros(1)
        xc = np.array(xc0, float) if np.size(xc0) else np.zeros(1)
        atol_a = np.ascontiguousarray(np.broadcast_to(np.asarray(atol, float), (self.n,)))
        X, U = np.zeros((N, self.n)), np.full((N, self.m), np.nan)
        totals, done = np.zeros(len(STAT_NAMES)), ctypes.c_long(0)
        code = self._loop(N, float(t0), float(period), x0.ctypes.data, p.ctypes.data,
                          R.ctypes.data, cp.ctypes.data, xc.ctypes.data, float(rtol),
                          atol_a.ctypes.data, int(max_steps), NEWTON_TOL, X.ctypes.data,
                          U.ctypes.data, totals.ctypes.data, ctypes.byref(done))
        k = done.value
        status = "ok" if code == 0 else LOOP_STATUS.get(code, STATUS.get(code, f"failure {code}"))
        return status, X[:k], U[:min(k + 1, N)], xc[:self.n_c], stats_dict(totals)
