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

from redyn.native.cache import c_source, shared_library_parts
from redyn.native.trig import polar

BDF_SOURCE = Path(__file__).with_name("bdf.c")
LU_SOURCE = Path(__file__).with_name("lu.c")


def bdf_source(n: int | None = None) -> str:
    """The C text of redyn's BDF (lu.c, then bdf.c), to precede the entries that use it;
    n: the number of states of every problem it will solve, fixed at compile time."""
    fixed = f"#define BDF_N {int(n)}\n" if n is not None else ""
    return fixed + LU_SOURCE.read_text() + BDF_SOURCE.read_text()

STATUS = {0: "ok", 1: "too many steps", 2: "the step size fell below its minimum",
          3: "the right-hand side or its Jacobian is not finite", 4: "invalid input"}
#: Newton tolerance in the error norm, as SciPy's for rtol >= 1e-3. SciPy tightens it to
#: sqrt(rtol) below; on the forging manipulator's experiment at rtol 1e-6 that costs 22 %
#: more evaluations (4954 against 4074) for the same error (2.2e-7 against 2.5e-7 m
#: from a CVODES run at rtol 1e-9).
NEWTON_TOL = 0.03
STAT_NAMES = ("steps", "nfev", "njev", "nlu", "error_test_failures", "newton_failures",
              "t", "h", "order", "njump")
#: The counters among them (ints in the stats dicts); njump: evaluations of a carried
#: integration's jump function (``held_jump``), each a part of one of f.
COUNT_NAMES = STAT_NAMES[:6] + ("njump",)


def stats_dict(stats) -> dict:
    """The integrator's counters (BDF_N_STATS doubles) by name, the counts as ints."""
    info = dict(zip(STAT_NAMES, np.asarray(stats, float).tolist()))
    for k in COUNT_NAMES:
        info[k] = int(info[k])
    return info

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

_CARRY = """
/* redyn: {entry} carried from one call to the next (zero-order-held parameters, one call
 * per control period): begin once, then advance to each next time; the integrator keeps
 * its order, step size, history and Jacobian (bdf_advance with carry), re-basing the
 * history on the new slope when the parameters at p changed since the last call. The
 * memory ({entry}_memory_size() bytes) is the caller's: one per integration, no sharing. */
typedef struct {{
  bdf_memory bdf;
  {entry}_args args;
  int started;
  double first_step, stats[BDF_N_STATS], x0[{n}], p_last[{n_p} + 1], jump[{n}];
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  double work[BDF_WORK_SIZE({n})];
  int piv[{n} + 1];
}} {entry}_memory;
{jump_entry}long {entry}_memory_size(void) {{ return (long)sizeof({entry}_memory); }}
/* (t0, x0 (n)); p (n_p) is read from that address at every advance. */
int {entry}_begin(void* mem, double t0, const double* x0, const double* p, double rtol,
                  const double* atol, double first_step, double max_step, long max_steps,
                  double newton_tol) {{
  {entry}_memory* m = ({entry}_memory*)mem;
  bdf_options opt = {{rtol, atol, first_step, max_step, max_steps, newton_tol}};
  m->args.p = p, m->args.iw = m->iw, m->args.w = m->w;
  m->started = 0, m->first_step = first_step;
  memset(m->stats, 0, sizeof m->stats);
  memcpy(m->x0, x0, {n} * sizeof(double));
  int code = bdf_setup(&m->bdf, {n}, {entry}_rhs, {entry}_jac, &m->args, &opt, 1, m->stats,
                       m->work, m->piv);
  m->bdf.t = t0, m->stats[BDF_STAT_T] = t0;
  return code ? code : (bdf_finite({n}, x0) && t0 - t0 == 0 ? BDF_OK : BDF_BAD_INPUT);
}}
/* On to t1 (> the time reached): x1 (n) there; stats (BDF_N_STATS): totals since begin. */
int {entry}_advance(void* mem, double t1, double* x1, double* stats) {{
  {entry}_memory* m = ({entry}_memory*)mem;
  int code = BDF_OK;
  long done = 0;
  if (!m->started) {{
    code = bdf_start(&m->bdf, m->bdf.t, m->x0, t1, m->first_step);
    m->started = code == BDF_OK;
  }} else if (memcmp(m->p_last, m->args.p, {n_p} * sizeof(double))) {{
    code = {rebase};
  }}
  if (code == BDF_OK) {{
    memcpy(m->p_last, m->args.p, {n_p} * sizeof(double));
    code = bdf_advance(&m->bdf, 1, &t1, x1, &done);
    if (code == BDF_OK && done != 1) code = BDF_BAD_INPUT;
  }}
  memcpy(stats, m->stats, sizeof m->stats);
  return code;
}}
"""


_JUMP = """
/* redyn: the change of {entry}'s right-hand side at the current state when only the last
 * {n_u} parameters (the held inputs) changed: {jump}(t, x, p_new, u_old), the rows that
 * depend on them alone; else (or when it fails) NULL, and bdf_rebase evaluates f. */
static const double* {entry}_jump(void* mem) {{
  {entry}_memory* m = ({entry}_memory*)mem;
  if (memcmp(m->p_last, m->args.p, ({n_p} - {n_u}) * sizeof(double))) return NULL;
  const casadi_real* arg[{sz_arg} + 1] = {{&m->bdf.t, m->bdf.D, m->args.p,
                                           m->p_last + {n_p} - {n_u}}};
  casadi_real* res[{sz_res} + 1] = {{m->jump}};
  m->stats[BDF_STAT_NJUMP] += 1;
  return {jump}(arg, res, m->iw, m->w, 0) ? NULL : m->jump;
}}
"""


def held_jump(f: ca.Function, n_u: int, name: str) -> ca.Function | None:
    """jump(t, x, p_new, u_old) -> f(t, x, p_new) - f(t, x, [p_new[:-n_u], u_old]): the
    change of f(t, x, p) -> ẋ when only its last n_u parameters (held inputs) change,
    computed from the rows of f that depend on them (common subexpressions once); None
    when no row does."""
    n, n_pu = f.numel_in(1), f.numel_in(2)
    t, x, p, u_old = ca.SX.sym("t"), ca.SX.sym("x", n), ca.SX.sym("p", n_pu), ca.SX.sym("u", n_u)
    new, old = f(t, x, p), f(t, x, ca.vertcat(p[:n_pu - n_u], u_old))
    rows = sorted(set(ca.jacobian(new, p[n_pu - n_u:]).sparsity().row()))
    if not rows:
        return None
    jump = ca.SX.zeros(n)
    for i in rows:
        jump[i] = new[i] - old[i]
    return ca.Function(name, [t, x, p, u_old], [ca.densify(ca.cse(jump))])


def ode_pair(f: ca.Function, names: tuple[str, str] = ("rhs", "rhs_jac")):
    """(f, ∂f/∂x) of f(t, x, p) -> ẋ as dense CasADi functions named ``names``: what the
    integrator evaluates (the sines and cosines of constructed angles as algebra,
    ``trig.polar``)."""
    n, n_p = f.numel_in(1), f.numel_in(2)
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", n), ca.SX.sym("p", n_p)
    fs = polar(ca.Function(names[0], [t, x, p], [ca.densify(f(t, x, p))]))
    jac = ca.Function(names[1], [t, x, p], [ca.densify(ca.cse(ca.jacobian(fs(t, x, p), x)))])
    return fs, jac


#: Optimization of the Jacobian's translation unit: it is evaluated a handful of times a
#: run (njev 1-13 of a 12 s closed loop), so it need not cost an optimizer's compile
#: time (the excavator's: 1.0 s at -O0, 4.8 s at -O1; the same IEEE arithmetic).
JACOBIAN_OPTIMIZATION = "-O0"


def split_sources(functions: list[ca.Function], jac: ca.Function, name: str, tail: str):
    """[(C, optimization)] of ``shared_library_parts``: the functions, then ``tail`` (bdf.c
    and the entries), with a prototype of jac, whose C is a translation unit of its own at
    ``JACOBIAN_OPTIMIZATION`` (compiled in parallel with the rest)."""
    proto = (f"\nint {jac.name()}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
             "casadi_real* w, int mem);\n")
    return [(c_source(functions, name) + proto + tail, None),
            (c_source([jac], f"{name}_jacobian"), JACOBIAN_OPTIMIZATION)]


def entry_source(entry: str, rhs: ca.Function, jac: ca.Function, carry: bool = False,
                 jump: ca.Function | None = None) -> str:
    """C text of the entry point ``entry`` integrating ẋ = rhs(t, x, p) with its Jacobian
    jac by ``bdf_solve`` (bdf.c and the functions' C must precede it). Signature:
    int entry(t0, x0[n], p[n_p], n_out, t_out[n_out], x_out[n_out*n], rtol, atol[n],
    first_step, max_step, max_steps, newton_tol, stats[BDF_N_STATS], *n_done).
    carry: also ``entry_memory_size``, ``entry_begin`` and ``entry_advance``, an
    integration carried across calls (see ``HeldStepper``); jump (``held_jump``, carry
    only): a new held input re-bases the history on the change of f from it alone, not
    on a whole evaluation of f."""
    fns = (rhs, jac) + ((jump,) if jump is not None else ())
    sizes = {"rhs": rhs.name(), "jac": jac.name(), "entry": entry, "n": rhs.numel_in(1),
             "n_p": rhs.numel_in(2), "sz_iw": max(f.sz_iw() for f in fns),
             "sz_w": max(f.sz_w() for f in fns), "sz_arg": max(f.sz_arg() for f in fns),
             "sz_res": max(f.sz_res() for f in fns)}
    if not carry:
        return _ENTRY.format(**sizes)
    if jump is None:
        return _ENTRY.format(**sizes) + _CARRY.format(**sizes, jump_entry="",
                                                      rebase="bdf_rebase(&m->bdf, 0)")
    jump_entry = _JUMP.format(**sizes, jump=jump.name(), n_u=jump.numel_in(3)).lstrip("\n")
    return _ENTRY.format(**sizes) + _CARRY.format(
        **sizes, jump_entry=jump_entry, rebase=f"bdf_rebase(&m->bdf, {entry}_jump(m))")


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
        entry = entry_source("redyn_bdf", fs, jac, carry=True)
        bdf = bdf_source(self.n)
        name = f"redyn_bdf_{f.name()}"
        lib = shared_library_parts(name, f"{fs.serialize()} {bdf} {entry}",
                                   lambda: split_sources([fs], jac, name, bdf + entry))
        if lib is None:
            raise RuntimeError("no working C compiler: the native integrator is unavailable")
        self._lib = ctypes.CDLL(str(lib))
        self._solve = self._lib.redyn_bdf
        d, lng, vp = ctypes.c_double, ctypes.c_long, ctypes.c_void_p
        self._solve.argtypes = [d, vp, vp, lng, vp, vp, d, vp, d, d, lng, d, vp, vp]
        self._solve.restype = ctypes.c_int
        self._held = HeldFunctions(self._lib, "redyn_bdf", self.n, self.n_p)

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
        return BDFSolution(x_out[:n_done.value], STATUS.get(code, f"failure {code}"),
                           stats_dict(stats))

    def solve_held(self, x0, P, t, rtol: float = 1e-6, atol=1e-6, *, max_steps: int = 0,
                   newton_tol: float | None = NEWTON_TOL, carry: bool = True) -> BDFSolution:
        """x at the sample times t[1:] (N,) s from x0 (n,) at t[0], the parameters P[k]
        (N, n_p) held over [t_k, t_k+1] (zero-order hold). carry: one integration across
        the samples (``HeldStepper``); else a fresh one per interval starting with the last
        step size (the reference the carried one is tested against)."""
        P, t = np.atleast_2d(np.asarray(P, float)), np.asarray(t, float)
        if t.ndim != 1 or len(t) < 2 or P.shape != (len(t) - 1, self.n_p):
            raise ValueError(f"expected t (N + 1,) and P (N, {self.n_p}), got {t.shape}, {P.shape}")
        X = np.zeros((len(P), self.n))
        if carry:
            stepper = HeldStepper(self._held, rtol, atol, max_steps, newton_tol)
            code, k = stepper.begin(t[0], x0), 0
            while not code and k < len(P):
                stepper.p[:] = P[k]
                code = stepper.advance(t[k + 1])
                if not code:
                    X[k], k = stepper.x, k + 1
            return BDFSolution(X[:k], STATUS.get(code, f"failure {code}"), stepper.info())
        totals, x, h, k, sol = dict.fromkeys(COUNT_NAMES, 0), np.asarray(x0, float), 0.0, 0, None
        for k in range(len(P)):
            span = t[k + 1] - t[k]
            sol = self.solve(x, P[k], [t[k + 1]], t[k], rtol, atol, max_steps=max_steps,
                             first_step=min(h, span) if h > 1e-6 * span else None,
                             newton_tol=newton_tol)
            for key in totals:
                totals[key] += sol.stats[key]
            if not sol.success:
                break
            X[k], x, h = sol.x[-1], sol.x[-1], sol.stats["h"]
        else:
            k = len(P)
        return BDFSolution(X[:k], sol.status, {**sol.stats, **totals})


class HeldFunctions:
    """The carried-integration entries (``entry_source(..., carry=True)``) of a library
    for n states and n_p parameters, their argument types set once."""

    def __init__(self, lib, entry: str, n: int, n_p: int):
        d, lng, vp = ctypes.c_double, ctypes.c_long, ctypes.c_void_p
        size = getattr(lib, f"{entry}_memory_size")
        size.restype = lng
        self.size, self.n, self.n_p = int(size()), n, n_p
        self.begin = getattr(lib, f"{entry}_begin")
        self.begin.argtypes = [vp, d, vp, vp, d, vp, d, d, lng, d]
        self.advance = getattr(lib, f"{entry}_advance")
        self.advance.argtypes = [vp, d, vp, vp]
        self.begin.restype = self.advance.restype = ctypes.c_int
        self.lib = lib        # (keeps the library loaded)


class HeldStepper:
    """One integration carried across sampling periods: ``begin(t0, x0)``, then for each
    period write the held parameters into ``p`` (n_p,) and ``advance(t1)`` -> status code
    (0: ok, see STATUS); the state at t1 is in ``x`` (n,; overwritten by the next call),
    the counters since begin in ``stats``. Order, step size, history and Jacobian go on
    from one period to the next; a changed ``p`` re-bases the history (bdf.c's
    bdf_rebase). Not shared between threads: one per integration."""

    def __init__(self, functions: HeldFunctions, rtol: float, atol, max_steps: int = 0,
                 newton_tol: float | None = NEWTON_TOL):
        self._f, self.n, self.n_p = functions, functions.n, functions.n_p
        self._mem = np.zeros(functions.size // 8 + 1)
        self.p, self.x = np.zeros(self.n_p), np.zeros(self.n)
        self.stats = np.zeros(len(STAT_NAMES))
        self._atol = np.ascontiguousarray(np.broadcast_to(np.asarray(atol, float), (self.n,)))
        self._options = (float(rtol), int(max_steps), float(newton_tol or 0.0))
        self._args = (self._mem.ctypes.data, self.x.ctypes.data, self.stats.ctypes.data)

    def begin(self, t0: float, x0) -> int:
        """Starts at (t0 s, x0 (n,)); 0 or a failure code (STATUS)."""
        x0 = np.ascontiguousarray(x0, float)
        if x0.shape != (self.n,):
            raise ValueError(f"expected x0 ({self.n},), got {x0.shape}")
        rtol, max_steps, newton_tol = self._options
        return self._f.begin(self._args[0], float(t0), x0.ctypes.data, self.p.ctypes.data,
                             rtol, self._atol.ctypes.data, 0.0, 0.0, max_steps, newton_tol)

    def advance(self, t1: float) -> int:
        """On to t1 (s, after the time reached) with ``p`` held; 0 or a failure code."""
        mem, x, stats = self._args
        return self._f.advance(mem, t1, x, stats)

    def info(self) -> dict:
        """The counters (ints) and where it stopped (t, h, order)."""
        return stats_dict(self.stats)
