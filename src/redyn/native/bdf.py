"""redyn's native stiff integrator: the C BDF of ``bdf.c`` compiled with one right-hand side.

``NativeBDF(f)`` takes a CasADi ``Function`` f(t, x, p) -> ẋ, generates C for f and for its
dense Jacobian ∂f/∂x, compiles them with ``bdf.c`` into one library (cached on disk like
every compiled function, ``compiled.py``) and integrates through ``ctypes``: the whole
integration runs in C, with no call back into Python or CasADi per step. The method is the
variable-order NDF/BDF of SciPy's ``solve_ivp(method="BDF")``, ported to C (see ``bdf.c``).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from redyn.native.cache import c_source, shared_library

BDF_SOURCE = Path(__file__).with_name("bdf.c")
STATUS = {0: "ok", 1: "too many steps", 2: "the step size fell below its minimum",
          3: "the right-hand side or its Jacobian is not finite", 4: "invalid input"}
#: Newton tolerance in the error norm, as SciPy's for rtol >= 1e-3. SciPy tightens it to
#: sqrt(rtol) below; on the forging manipulator's experiment at rtol 1e-6 that costs 22 %
#: more evaluations (4954 against 4074) for the same error (2.2e-7 against 2.5e-7 m
#: from a CVODES run at rtol 1e-9).
NEWTON_TOL = 0.03
STAT_NAMES = ("steps", "nfev", "njev", "nlu", "error_test_failures", "newton_failures",
              "t", "h", "order")

_ENTRY = """
/* redyn: {rhs} and {jac} as bdf_function's, and the integrator's entry point {entry}. Every
 * work array is on the stack of the call: concurrent calls (ctypes releases the GIL) do not
 * share memory. */
typedef struct {{ const double* p; casadi_int* iw; casadi_real* w; }} {entry}_args;
static int {entry}_rhs(void* data, double t, const double* x, double* out) {{
  const {entry}_args* a = (const {entry}_args*)data;
  const casadi_real* arg[{sz_arg} + 1] = {{&t, x, a->p}};
  casadi_real* res[{sz_res} + 1] = {{out}};
  return {rhs}(arg, res, a->iw, a->w, 0);
}}
static int {entry}_jac(void* data, double t, const double* x, double* out) {{
  const {entry}_args* a = (const {entry}_args*)data;
  const casadi_real* arg[{sz_arg} + 1] = {{&t, x, a->p}};
  casadi_real* res[{sz_res} + 1] = {{out}};
  return {jac}(arg, res, a->iw, a->w, 0);
}}
int {entry}(double t0, const double* x0, const double* p, long n_out, const double* t_out,
            double* x_out, double rtol, const double* atol, double first_step,
            double max_step, long max_steps, double newton_tol, double* stats, long* n_done) {{
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  double work[BDF_WORK_SIZE({n})];
  int piv[{n} + 1];
  {entry}_args args = {{p, iw, w}};
  bdf_options opt = {{rtol, atol, first_step, max_step, max_steps, newton_tol}};
  return bdf_solve({n}, {entry}_rhs, {entry}_jac, &args, t0, x0, n_out, t_out, x_out, &opt,
                   stats, work, piv, n_done);
}}
"""


def ode_pair(f: ca.Function, names: tuple[str, str] = ("rhs", "rhs_jac")):
    """(f, ∂f/∂x) of f(t, x, p) -> ẋ as dense CasADi functions named ``names``: what the
    integrator evaluates."""
    n, n_p = f.numel_in(1), f.numel_in(2)
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", n), ca.SX.sym("p", n_p)
    fs = ca.Function(names[0], [t, x, p], [ca.densify(f(t, x, p))])
    jac = ca.Function(names[1], [t, x, p], [ca.densify(ca.cse(ca.jacobian(fs(t, x, p), x)))])
    return fs, jac


def entry_source(entry: str, rhs: ca.Function, jac: ca.Function) -> str:
    """C text of the entry point ``entry`` integrating ẋ = rhs(t, x, p) with its Jacobian
    jac by ``bdf_solve`` (bdf.c and the two functions' C must precede it). Signature:
    int entry(t0, x0[n], p[n_p], n_out, t_out[n_out], x_out[n_out*n], rtol, atol[n],
    first_step, max_step, max_steps, newton_tol, stats[BDF_N_STATS], *n_done)."""
    return _ENTRY.format(rhs=rhs.name(), jac=jac.name(), entry=entry, n=rhs.numel_in(1),
                         sz_iw=max(rhs.sz_iw(), jac.sz_iw()), sz_w=max(rhs.sz_w(), jac.sz_w()),
                         sz_arg=max(rhs.sz_arg(), jac.sz_arg()),
                         sz_res=max(rhs.sz_res(), jac.sz_res()))


@dataclass(frozen=True)
class BDFSolution:
    """x (k, n) at the first k requested times; status "ok" or why it stopped; stats:
    counters (steps, nfev, njev, nlu, error_test_failures, newton_failures) and where it
    stopped (t in s, h, order)."""

    x: np.ndarray
    status: str
    stats: dict

    @property
    def success(self) -> bool:
        return self.status == "ok"


class NativeBDF:
    """The C BDF integrator compiled with f(t, x, p) -> ẋ (x: n, p: n_p, dense vectors).

    Thread-safe: each call works on its own stack (and releases the GIL)."""

    def __init__(self, f: ca.Function):
        if f.n_in() != 3 or f.n_out() != 1:
            raise ValueError("NativeBDF needs a function f(t, x, p) -> xdot")
        self.function, self.n, self.n_p = f, f.numel_in(1), f.numel_in(2)
        fs, jac = ode_pair(f)
        entry = entry_source("redyn_bdf", fs, jac)
        bdf = BDF_SOURCE.read_text()
        name = f"redyn_bdf_{f.name()}"
        lib = shared_library(name, f"{fs.serialize()} {bdf} {entry}",
                             lambda: c_source([fs, jac], name) + bdf + entry)
        if lib is None:
            raise RuntimeError("no working C compiler: the native integrator is unavailable")
        self._lib = ctypes.CDLL(str(lib))
        self._solve = self._lib.redyn_bdf
        d, lng, vp = ctypes.c_double, ctypes.c_long, ctypes.c_void_p
        self._solve.argtypes = [d, vp, vp, lng, vp, vp, d, vp, d, d, lng, d, vp, vp]
        self._solve.restype = ctypes.c_int

    def solve(self, x0, p, t_out, t0: float = 0.0, rtol: float = 1e-6, atol=1e-6, *,
              first_step: float | None = None, max_step: float | None = None,
              max_steps: int = 0, newton_tol: float | None = NEWTON_TOL) -> BDFSolution:
        """x at the increasing times t_out (s, all >= t0) from x0 (n,) at t0; p (n_p,).

        atol: scalar or (n,); max_steps: most steps between two output times (0: no
        limit); newton_tol: Newton tolerance in the error norm (None: SciPy's, and then
        the steps are those of SciPy's BDF)."""
        x0 = np.ascontiguousarray(x0, float)
        p = np.ascontiguousarray(p, float)
        t_out = np.ascontiguousarray(t_out, float)
        atol = np.ascontiguousarray(np.broadcast_to(np.asarray(atol, float), (self.n,)))
        if x0.shape != (self.n,) or p.shape != (self.n_p,) or t_out.ndim != 1 or not len(t_out):
            raise ValueError(f"expected x0 ({self.n},), p ({self.n_p},) and a non-empty t_out")
        x_out = np.zeros((len(t_out), self.n))
        stats = np.zeros(len(STAT_NAMES))
        n_done = ctypes.c_long(0)
        code = self._solve(float(t0), x0.ctypes.data, p.ctypes.data, len(t_out),
                           t_out.ctypes.data, x_out.ctypes.data, float(rtol), atol.ctypes.data,
                           float(first_step or 0.0), float(max_step or 0.0), int(max_steps),
                           float(newton_tol or 0.0), stats.ctypes.data, ctypes.byref(n_done))
        info = dict(zip(STAT_NAMES, stats.tolist()))
        for k in STAT_NAMES[:6]:
            info[k] = int(info[k])
        return BDFSolution(x_out[:n_done.value], STATUS.get(code, f"failure {code}"), info)
