"""Closed-form functions called directly as native code, without CasADi's call overhead.

A CasADi ``Function`` call from Python costs tens of µs, far more than evaluating the
model's closed form. ``NativeFunction`` compiles the function's C code together with
three small wrappers — one evaluation on flat arrays, a loop over a batch of row-major
arrays, and a lean entry taking one array of argument addresses — and calls them through
``ctypes``: a few µs per call from Python, and the batch loop at the speed of C.
``lean()`` gives this thread's preallocated buffers and the one-argument call, for
callers that check their own inputs and copy their own outputs. The direct entry
(``direct``, or ``NativeFunction(f, direct=...).make_direct``) goes further: a CPython
builtin in the same library that takes the argument arrays, checks, evaluates and returns
new arrays in one C call (a few tenths of a µs besides f itself), handing every case it
does not handle to a Python fallback (``Model``'s fast path, the compiled linearize).
Re-entrant: the C work arrays are on the stack of each call and the Python-side buffers
are per thread, so threads may call one function at once.
"""

from __future__ import annotations

import ctypes
import threading
import warnings

import casadi as ca
import numpy as np

from redyn.native.cache import c_source, shared_library
from redyn.native.direct import direct_source, numpy_api

_WRAPPERS = """
/* redyn: flat and batch entry points of {f}: every argument a dense column-major array.
 * Work arrays live on the stack of each call: re-entrant and thread-safe. */
#include <string.h>
/* 1: the function failed; 2: a result is NaN or infinite (never returned silently). */
static int {f}_finite(casadi_real** res, const long* n, int r) {{
  for (int j = 0; j < r; ++j)
    for (long i = 0; i < n[j]; ++i)
      if (!(res[j][i] - res[j][i] == 0)) return 2;
  return 0;
}}
static const long {f}_sizes_out[] = {{{n_out}}};
int {f}_flat({params}) {{
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  const casadi_real* arg[{sz_arg} + 1] = {{{args}}};
  casadi_real* res[{sz_res} + 1] = {{{ress}}};
  if ({f}(arg, res, iw, w, 0)) return 1;
  return {f}_finite(res, {f}_sizes_out, {r});
}}
int {f}_batch(long n, {params}) {{
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  const casadi_real* arg[{sz_arg} + 1];
  casadi_real* res[{sz_res} + 1];
  for (long k = 0; k < n; ++k) {{
{set_args}
    if ({f}(arg, res, iw, w, 0)) return 1;
    if ({f}_finite(res, {f}_sizes_out, {r})) return 2;
  }}
  return 0;
}}
/* The lean entry: io holds the addresses of the k inputs then the r outputs. Returns 0,
 * -1 - i when input i has a NaN or infinite entry (f is then not evaluated), -1000 when f
 * failed, else the bit mask of the outputs (1 << j, j < 30) with a NaN or infinite entry. */
static const long {f}_sizes_in[] = {{{n_in}}};
int {f}_lean(void** io) {{
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  const casadi_real* arg[{sz_arg} + 1];
  casadi_real* res[{sz_res} + 1];
  int mask = 0;
  for (int i = 0; i < {k}; ++i) {{
    arg[i] = (const casadi_real*)io[i];
    for (long e = 0; e < {f}_sizes_in[i]; ++e)
      if (!(arg[i][e] - arg[i][e] == 0)) return -1 - i;
  }}
  for (int j = 0; j < {r}; ++j) res[j] = (casadi_real*)io[{k} + j];
  if ({f}(arg, res, iw, w, 0)) return -1000;
  for (int j = 0; j < {r}; ++j)
    for (long e = 0; e < {f}_sizes_out[j]; ++e)
      if (!(res[j][e] - res[j][e] == 0)) {{
        mask |= 1 << (j < 30 ? j : 30);   /* (bit 30: output 30 or a later one) */
        break;
      }}
  return mask;
}}
"""


class NativeFunction:
    """f(x_1, ..., x_k) -> (y_1, ..., y_r) of a CasADi Function with dense vector inputs
    and outputs, compiled and called through ctypes. Thread-safe. With ``direct`` (the
    keywords of ``direct_source``: parts, lower, single, echo) the same library also holds
    the direct entry, made by ``make_direct`` (where Python's headers exist)."""

    def __init__(self, f: ca.Function, direct: dict | None = None):
        self.function = f
        self.n_in = [f.size1_in(i) * f.size2_in(i) for i in range(f.n_in())]
        self.n_out = [f.size1_out(i) * f.size2_out(i) for i in range(f.n_out())]
        name = f"redyn_native_{f.name()}"
        extra = None if direct is None else direct_source(f, **direct)
        lib = None
        if extra is not None:
            head, tail, key = extra
            with warnings.catch_warnings(record=True) as failed:
                warnings.simplefilter("always")
                lib = shared_library(name, f.serialize() + _WRAPPERS + key,
                                     lambda: head + self._source(name) + tail)
            if lib is None and failed:       # (the compiler's message, worded for this case)
                warnings.warn(f"the direct entry of {f.name()} did not compile; its calls "
                              f"take the checked ctypes path:\n{failed[0].message}",
                              RuntimeWarning, stacklevel=2)
        self._direct = lib
        self._direct_names = None if direct is None else (len(direct["parts"]) +
                                                          direct.get("echo", 0))
        if lib is None:
            lib = shared_library(name, f.serialize() + _WRAPPERS, lambda: self._source(name))
        if lib is None:
            raise RuntimeError("no working C compiler (or it failed): native functions are unavailable")
        self._lib = ctypes.CDLL(str(lib))
        self._flat = getattr(self._lib, f"{f.name()}_flat")
        self._batch = getattr(self._lib, f"{f.name()}_batch")
        self._flat.argtypes = [ctypes.c_void_p] * (len(self.n_in) + len(self.n_out))
        self._batch.argtypes = [ctypes.c_long] + self._flat.argtypes
        self._lean = getattr(self._lib, f"{f.name()}_lean")
        self._lean.argtypes = [ctypes.c_void_p]
        self._lean.restype = ctypes.c_int
        self._local = threading.local()

    def _source(self, name: str) -> str:
        f = self.function
        k, r = len(self.n_in), len(self.n_out)
        params = ", ".join([f"const casadi_real* x{i}" for i in range(k)] +
                           [f"casadi_real* y{j}" for j in range(r)])
        set_args = "\n".join([f"    arg[{i}] = x{i} + k * {n};" for i, n in enumerate(self.n_in)] +
                             [f"    res[{j}] = y{j} + k * {n};" for j, n in enumerate(self.n_out)])
        return c_source([f], name) + _WRAPPERS.format(
            f=f.name(), sz_iw=f.sz_iw(), sz_w=f.sz_w(), sz_arg=f.sz_arg(), sz_res=f.sz_res(),
            params=params, args=", ".join(f"x{i}" for i in range(k)),
            ress=", ".join(f"y{j}" for j in range(r)), set_args=set_args,
            n_out=", ".join(str(n) for n in self.n_out), r=r, k=k,
            n_in=", ".join(str(n) for n in self.n_in) or "0")

    def _buffers(self):
        """This thread's input and output buffers and their addresses, made once."""
        b = getattr(self._local, "buffers", None)
        if b is None:
            xs, ys = [np.empty(n) for n in self.n_in], [np.empty(n) for n in self.n_out]
            b = self._local.buffers = (xs, ys, [a.ctypes.data for a in xs + ys])
        return b

    def __call__(self, *args) -> np.ndarray | tuple:
        """One evaluation; inputs are vectors; returns new arrays of the output(s)."""
        xs, ys, pointers = self._buffers()
        for buf, a in zip(xs, args):
            buf[:] = a            # checks the size, converts to float64
        self._check(self._flat(*pointers))
        out = [y.copy() for y in ys]
        return out[0] if len(out) == 1 else tuple(out)

    def make_direct(self, fallback, into=None, default=None):
        """The direct entry (``direct``) with its fallback, ``into`` and ``default``; None
        where the library was built without one."""
        if self._direct is None:
            return None
        self_ = (fallback, default, None, None, (), (), ())
        if into is not None:
            cls, names, constants = into
            names = tuple(str(x) for x in names)
            if not isinstance(cls, type) or len(names) != self._direct_names:
                raise ValueError("into needs a class and a name for every part and echoed "
                                 "input")
            self_ = (fallback, default, object.__new__, cls, names,
                     tuple(str(x) for x in constants), tuple(constants.values()))
        make = getattr(ctypes.PyDLL(str(self._direct)), f"{self.function.name()}_make_direct")
        make.restype = ctypes.py_object
        make.argtypes = [ctypes.py_object] * 4
        capsule, _ = numpy_api()
        return make(self_, np.ndarray, np.dtype(np.float64), capsule)

    def lean(self) -> LeanCall:
        """This thread's ``LeanCall`` of the function (made once per thread)."""
        c = getattr(self._local, "lean", None)
        if c is None:
            c = self._local.lean = LeanCall(self)
        return c

    def lean_on(self, *inputs: np.ndarray) -> LeanCall:
        """A new ``LeanCall`` reading its inputs from the given arrays (contiguous float64
        of the input sizes; kept alive by it), e.g. a stepper's state: no copy in."""
        for a, n in zip(inputs, self.n_in):
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (n,)
                    and a.flags.c_contiguous):
                raise ValueError(f"lean_on needs contiguous float64 arrays of shape ({n},)")
        if len(inputs) != len(self.n_in):
            raise ValueError(f"lean_on needs {len(self.n_in)} input arrays")
        return LeanCall(self, list(inputs))

    def _check(self, status: int) -> None:
        if status == 2:
            raise ValueError(f"{self.function.name()}: a result is NaN or infinite at this input")
        if status:
            raise RuntimeError(f"{self.function.name()} failed")

    def batch(self, *args) -> np.ndarray | tuple:
        """N evaluations of row-stacked inputs (N, n_i) -> outputs (N, n_j), looped in C."""
        xs = [np.ascontiguousarray(a, dtype=float) for a in args]
        N = xs[0].shape[0]
        for x, n in zip(xs, self.n_in):
            if x.shape != (N, n):
                raise ValueError(f"expected an array of shape ({N}, {n}), got {x.shape}")
        ys = [np.empty((N, n)) for n in self.n_out]
        self._check(self._batch(N, *[x.ctypes.data for x in xs], *[y.ctypes.data for y in ys]))
        return ys[0] if len(ys) == 1 else tuple(ys)


class LeanCall:
    """One thread's lean call of a NativeFunction: inputs ``x`` and outputs ``y`` (lists of
    flat float arrays, preallocated), ``call()`` -> the status of the C entry: 0, -1 - i
    (input i not finite, not evaluated), -1000 (failed), or the bit mask of the outputs
    that are not finite. The caller copies what it keeps: the next call overwrites ``y``.
    ``views`` is the caller's to keep shaped views of ``y`` in (None until set)."""

    __slots__ = ("_io", "_keep", "call", "views", "x", "y")

    def __init__(self, fn: NativeFunction, x: list | None = None):
        self.x = x if x is not None else [np.zeros(n) for n in fn.n_in]
        self.y = [np.zeros(n) for n in fn.n_out]
        self._io = (ctypes.c_void_p * (len(self.x) + len(self.y)))(
            *[a.ctypes.data for a in self.x + self.y])
        address = ctypes.c_void_p(ctypes.addressof(self._io))
        lean = fn._lean
        self._keep = fn            # (keeps the library loaded)
        self.call = lambda: lean(address)
        self.views = None          # the caller's: e.g. shaped views of y, made once


def direct(f: ca.Function, fallback, parts, lower=None, single=False, echo=0, into=None,
           default=None):
    """A builtin function g(*inputs) of ``f`` (dense vector inputs and outputs) in one C
    call from Python, or None where it cannot be built (no Python headers, no compiler).

    g(x_1, ..., x_k), with every x_i a C-contiguous float64 ndarray of f's input size i
    without NaN or inf, evaluates f, requires every output finite and, where ``lower``
    {j: bound} gives one, every entry of output j >= bound, and returns new arrays: one per
    ``parts`` entry (output j, start, stop, shape or None), the first alone with
    ``single``, else a tuple of them followed by the first ``echo`` inputs themselves —
    or, with ``into`` (cls, names, constants {name: value}), a new ``cls`` instance made by
    ``object.__new__`` (its ``__init__`` and ``__setattr__`` bypassed: a plain class or a
    dataclass, frozen or not, without __slots__) with these as its attributes ``names``
    and the constants beside them. Called with the last input left out, it takes
    ``default`` there (an array, kept; without one the call goes to the fallback). In
    every other case (other types, shapes, a NaN, a bound not met) it returns
    ``fallback(*inputs)`` (with the default appended): the checked path, which gives the
    same results or raises. (``NativeFunction(f, direct=...)`` builds the same entry and
    the lean one in one library.)"""
    if single and into is not None:
        raise ValueError("single returns one part alone")
    try:
        fn = NativeFunction(f, direct={"parts": parts, "lower": lower, "single": single,
                                       "echo": echo})
    except RuntimeError:
        return None
    return fn.make_direct(fallback, into=into, default=default)
