"""The C text of a direct entry: one model function callable from Python as a CPython
builtin (METH_FASTCALL) that reads float64 arrays in place, checks them, evaluates the
function on the stack, checks its outputs and returns new arrays, handing every other
case to a Python fallback (``NativeFunction.make_direct``, ``function.direct``).

It needs Python's headers (``python_header``) and numpy's C-API table (``numpy_api``);
without either there is no direct entry and the checked ctypes path serves every call.
No numpy headers: the few fields read are numpy's ABI (``PyArrayObject_fields``,
``PyArray_NewFromDescr`` from its C-API table, the same in numpy 1.x and 2.x).
"""

from __future__ import annotations

import functools
import re
import sys
import sysconfig
from pathlib import Path

import casadi as ca
import numpy as np

_DIRECT = """
/* redyn: {f}_direct, called from Python as a builtin function (METH_FASTCALL): the
 * inputs read in place from float64 arrays, f evaluated on the stack, every output checked
 * finite (and against its lower bound), the results returned as new arrays. Anything else
 * -- another type, shape, dtype or layout, a NaN or inf in or out, a bound not met, a
 * failure -- goes to the Python fallback (``self``) with the same arguments, which gives
 * the result or the error with its message. No numpy headers: the few fields read are
 * numpy's ABI (PyArrayObject_fields; PyArray_NewFromDescr from its C-API table). */
typedef struct {{
  PyObject_HEAD
  char* data;
  int nd;
  Py_ssize_t* dimensions;
  Py_ssize_t* strides;
  PyObject* base;
  PyObject* descr;
  int flags;
}} {f}_nd;
typedef PyObject* (*{f}_new_t)(PyTypeObject*, PyObject*, int, const Py_ssize_t*,
                                const Py_ssize_t*, void*, int, PyObject*);
static PyTypeObject* {f}_ndarray;
static PyObject* {f}_float64;
static {f}_new_t {f}_new;
static const long {f}_d_in[] = {{{n_in}}};
static const long {f}_d_out[] = {{{n_out}}};
static const double {f}_d_lower[] = {{{lower}}};   /* -inf: only finite */
static const int {f}_d_part_out[] = {{{part_out}}};
static const long {f}_d_part_start[] = {{{part_start}}};
static const int {f}_d_part_nd[] = {{{part_nd}}};
static const Py_ssize_t {f}_d_part_dims[] = {{{part_dims}}};   /* 3 per part */
/* self: (fallback, default of the last input or None, then with into: object.__new__,
 * cls, attribute names of the parts and echoed inputs, names of constant attributes, their
 * values -- the results as attributes of a new cls instance -- else four None). */

static PyObject* {f}_direct(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {{
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  const casadi_real* arg[{sz_arg} + 1];
  casadi_real* res[{sz_res} + 1];
  casadi_real y[{n_out_total} + 1];
  PyObject* out[{n_parts} + {k} + 1];
  PyObject* full[{k} + 1];
  long at = 0;
  if (nargs == {k} - 1 && PyTuple_GET_ITEM(self, 1) != Py_None) {{
    for (int i = 0; i + 1 < {k}; ++i) full[i] = args[i];
    full[{k} - 1] = PyTuple_GET_ITEM(self, 1);
    args = full;
    nargs = {k};
  }}
  if (nargs != {k}) goto slow;
  for (int i = 0; i < {k}; ++i) {{
    {f}_nd* a = ({f}_nd*)args[i];
    if (Py_TYPE(args[i]) != {f}_ndarray || a->nd != 1 || a->dimensions[0] != {f}_d_in[i] ||
        a->descr != {f}_float64 || (a->flags & 0x0101) != 0x0101) goto slow;
    arg[i] = (const casadi_real*)a->data;
    for (long e = 0; e < {f}_d_in[i]; ++e)
      if (!(arg[i][e] - arg[i][e] == 0)) goto slow;
  }}
  for (int j = 0; j < {r}; ++j) {{
    res[j] = y + at;
    at += {f}_d_out[j];
  }}
  if ({f}(arg, res, iw, w, 0)) goto slow;
  for (int j = 0; j < {r}; ++j)
    for (long e = 0; e < {f}_d_out[j]; ++e)
      if (!(res[j][e] - res[j][e] == 0 && res[j][e] >= {f}_d_lower[j])) goto slow;
  for (int p = 0; p < {n_parts}; ++p) {{
    const Py_ssize_t* dims = {f}_d_part_dims + 3 * p;
    Py_ssize_t size = 1;
    for (int q = 0; q < {f}_d_part_nd[p]; ++q) size *= dims[q];
    Py_INCREF({f}_float64);                  /* (NewFromDescr steals it) */
    out[p] = {f}_new({f}_ndarray, {f}_float64, {f}_d_part_nd[p], dims, NULL, NULL, 0, NULL);
    if (out[p] == NULL) {{
      for (int q = 0; q < p; ++q) Py_DECREF(out[q]);
      return NULL;
    }}
    if (size)
      memcpy((({f}_nd*)out[p])->data, res[{f}_d_part_out[p]] + {f}_d_part_start[p],
             (size_t)size * sizeof(double));
  }}
  if ({single}) return out[0];
  if (PyTuple_GET_ITEM(self, 3) != Py_None) {{
    PyObject* obj = PyObject_CallOneArg(PyTuple_GET_ITEM(self, 2), PyTuple_GET_ITEM(self, 3));
    int bad = obj == NULL;
    for (int p = 0; p < {n_parts}; ++p) {{
      if (!bad) bad = PyObject_GenericSetAttr(obj, PyTuple_GET_ITEM(PyTuple_GET_ITEM(self, 4), p), out[p]);
      Py_DECREF(out[p]);
    }}
    for (int i = 0; i < {echo} && !bad; ++i)
      bad = PyObject_GenericSetAttr(obj, PyTuple_GET_ITEM(PyTuple_GET_ITEM(self, 4), {n_parts} + i),
                                    args[i]);
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(PyTuple_GET_ITEM(self, 5)) && !bad; ++i)
      bad = PyObject_GenericSetAttr(obj, PyTuple_GET_ITEM(PyTuple_GET_ITEM(self, 5), i),
                                    PyTuple_GET_ITEM(PyTuple_GET_ITEM(self, 6), i));
    if (bad) {{
      Py_XDECREF(obj);
      return NULL;
    }}
    return obj;
  }}
  {{
    PyObject* t = PyTuple_New({n_parts} + {echo});
    if (t == NULL) {{
      for (int q = 0; q < {n_parts}; ++q) Py_DECREF(out[q]);
      return NULL;
    }}
    for (int p = 0; p < {n_parts}; ++p) PyTuple_SET_ITEM(t, p, out[p]);
    for (int i = 0; i < {echo}; ++i) {{
      Py_INCREF(args[i]);
      PyTuple_SET_ITEM(t, {n_parts} + i, args[i]);
    }}
    return t;
  }}
slow:
  return PyObject_Vectorcall(PyTuple_GET_ITEM(self, 0), args, (size_t)nargs, NULL);
}}

static PyMethodDef {f}_direct_def = {{"{f}", (PyCFunction)(void(*)(void)){f}_direct,
                                      METH_FASTCALL, "redyn direct entry of {f}"}};

PyObject* {f}_make_direct(PyObject* self, PyObject* ndarray, PyObject* float64,
                          PyObject* capsule) {{
  void** api = (void**)PyCapsule_GetPointer(capsule, NULL);
  if (api == NULL) return NULL;
  if (!PyTuple_Check(self) || PyTuple_GET_SIZE(self) != 7) {{
    PyErr_SetString(PyExc_TypeError, "{f}_make_direct: self is a tuple of 7");
    return NULL;
  }}
  if ({f}_ndarray == NULL) {{       /* (once per library; the GIL is held: ctypes.PyDLL) */
    Py_INCREF(ndarray);
    Py_INCREF(float64);
    {f}_float64 = float64;
    {f}_new = ({f}_new_t)api[{new_index}];
    {f}_ndarray = (PyTypeObject*)ndarray;
  }}
  return PyCFunction_New(&{f}_direct_def, self);
}}
"""


@functools.cache
def python_header() -> str | None:
    """Python.h's path, or None without Python's C headers (looked up once)."""
    h = Path(sysconfig.get_paths()["include"], "Python.h")
    return str(h) if h.is_file() else None


@functools.cache
def numpy_api():
    """(numpy's C-API capsule, the table index of PyArray_NewFromDescr), or None (read
    once: every direct entry's build and make ask)."""
    try:
        from numpy._core import _multiarray_umath as mu
    except ImportError:                     # numpy 1.x
        try:
            from numpy.core import _multiarray_umath as mu
        except ImportError:
            return None
    capsule = getattr(mu, "_ARRAY_API", None)
    if capsule is None:
        return None
    index = 94                              # fixed by numpy's ABI since 1.0
    try:
        text = Path(np.get_include(), "numpy", "__multiarray_api.h").read_text()
        found = re.search(r"#define PyArray_NewFromDescr \\\s*\n.*\n\s*PyArray_API\[(\d+)\]",
                          text)
        if found:
            index = int(found.group(1))
    except OSError:
        pass
    return capsule, index


def direct_source(f: ca.Function, parts, lower=None, single=False, echo=0):
    """(head, tail, key) of the C text of f's direct entry (see ``direct``), or None
    without Python's headers or numpy's C-API table."""
    header, api = python_header(), numpy_api()
    if header is None or api is None:
        return None
    _, new_index = api
    n_in = [f.size1_in(i) * f.size2_in(i) for i in range(f.n_in())]
    n_out = [f.size1_out(j) * f.size2_out(j) for j in range(f.n_out())]
    lower = lower or {}
    dims = []
    for j, start, stop, shape in parts:
        shape = (stop - start,) if shape is None else tuple(shape)
        if int(np.prod(shape)) != stop - start or len(shape) > 3 or stop > n_out[j]:
            raise ValueError(f"bad part {(j, start, stop, shape)} of {f.name()}")
        dims.append(shape)
    if single and (len(parts) != 1 or echo):
        raise ValueError("single returns one part alone")
    tail = _DIRECT.format(
        f=f.name(), k=len(n_in), r=len(n_out), sz_iw=f.sz_iw(), sz_w=f.sz_w(),
        sz_arg=f.sz_arg(), sz_res=f.sz_res(), n_out_total=sum(n_out),
        n_parts=len(parts), single=int(bool(single)), echo=int(echo),
        n_in=", ".join(map(str, n_in)) or "0", n_out=", ".join(map(str, n_out)) or "0",
        lower=", ".join(repr(float(lower[j])) if j in lower else "-INFINITY"
                        for j in range(len(n_out))) or "0",
        part_out=", ".join(str(p[0]) for p in parts) or "0",
        part_start=", ".join(str(p[1]) for p in parts) or "0",
        part_nd=", ".join(str(len(s)) for s in dims) or "0",
        part_dims=", ".join(", ".join(map(str, (*s, 1, 1, 1)[:3])) for s in dims) or "0",
        new_index=new_index)
    head = f'#define PY_SSIZE_T_CLEAN\n#include "{header}"\n#include <math.h>\n#include <string.h>\n'
    return head, tail, f"\0{head}{tail}\0{sys.version}\0{np.__version__}"
