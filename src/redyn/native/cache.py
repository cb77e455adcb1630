"""Compiling CasADi functions to native code, cached on disk per function.

``compiled(f)`` generates C for f together with its Jacobian and forward derivative
(named as CasADi's ``external`` expects: ``jac_<name>``, ``fwd1_<name>``), compiles it with
the system C compiler and loads it. The library is cached under ``$REDYN_CACHE`` (default
``~/.cache/redyn``) by a hash of the generated source, so a second run of the same model
loads in milliseconds. Without a working compiler the CasADi virtual machine is used.
``lift_constants`` turns the numbers of an expression into parameters, so that
expressions of one form (the valve inputs of many runs) share one library.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

COMPILE_FLAGS = ["-O2", "-shared", "-fPIC", "-fno-math-errno"]
COMPILE_SECONDS = {"total": 0.0}   # wall time spent in the C compiler by this process


def cache_dir() -> Path:
    return Path(os.environ.get("REDYN_CACHE", Path.home() / ".cache" / "redyn"))


def compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


def c_source(functions: list[ca.Function], name: str) -> str:
    """Self-contained C source of the functions (depends on libm only)."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        return Path(tmp, f"{name}.c").read_text()


def shared_library(name: str, key_text: str, source) -> Path | None:
    """Path of the cached library ``name`` for ``key_text``, building it from
    ``source()`` (C text) on a miss; None when no C compiler works."""
    cc = compiler()
    if cc is None:
        return None
    key = hashlib.sha256(f"{key_text} {COMPILE_FLAGS} {ca.__version__}".encode()).hexdigest()[:16]
    lib = cache_dir() / f"{name}_{key}.so"
    if lib.exists():
        return lib
    lib.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        c_file, tmp_lib = Path(tmp, f"{name}.c"), lib.with_suffix(f".{os.getpid()}.tmp")
        c_file.write_text(source())
        proc = subprocess.run([cc, *COMPILE_FLAGS, str(c_file), "-o", str(tmp_lib), "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            warnings.warn(f"compiling {name} failed, using the slower CasADi virtual machine:\n"
                          + proc.stderr[-2000:], RuntimeWarning, stacklevel=3)
            return None
        os.replace(tmp_lib, lib)   # atomic: concurrent runs never see half a library
    COMPILE_SECONDS["total"] += time.perf_counter() - start
    return lib


def compiled(f: ca.Function, derivatives: bool = True) -> ca.Function:
    """A natively compiled equivalent of f (with jac_ and fwd1_ derivatives), cached.

    Without a working compiler f itself is returned (the virtual machine, still exact).
    """
    name = f"redyn_{f.name()}"
    # The key is the function's full serialization: cheaper than generating the C.
    lib = shared_library(name, f"{f.serialize()} {derivatives}", lambda: c_source(
        [f, f.jacobian(), f.forward(1)] if derivatives else [f], name))
    return f if lib is None else ca.external(f.name(), str(lib))


def lift_constants(expr: ca.SX, x: ca.SX) -> tuple[ca.SX, ca.SX, np.ndarray]:
    """(expr in x and c, c, values): every numeric constant of ``expr`` (an SX function of
    the symbols x) replaced by an entry of the new symbol vector c, whose values (k,) are
    returned, so that expressions of one form with other numbers (u = -4 + 0.5 sin(t) and
    u = -3 + 0.6 sin(t)) become the same function of (x, c) and share compiled code.
    Integers and numbers repeated within one expression are part of the form, as CasADi
    simplifies and shares them when it builds the expression (2 t becomes t + t, 1 t
    becomes t). Expressions that call other functions (tables) are returned unchanged
    (densified), with no c."""
    expr = ca.densify(expr)          # every entry stored: the outputs in their places
    f = ca.Function("lift", [x], [expr])
    ids = [f.instruction_id(k) for k in range(f.n_instructions())]
    if ca.OP_CALL in ids:
        return expr, ca.SX(0, 1), np.zeros(0)
    values = [f.instruction_constant(k) for k, op in enumerate(ids) if op == ca.OP_CONST]
    c = ca.SX.sym("c", len(values))
    w, out, j = [None] * f.sz_w(), [ca.SX(0)] * expr.numel(), 0
    for k, op in enumerate(ids):
        a, r = f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_CONST:
            w[r[0]], j = c[j], j + 1
        elif op == ca.OP_INPUT:
            w[r[0]] = x[a[1]]
        elif op == ca.OP_OUTPUT:
            out[r[1]] = w[a[0]]
        elif len(a) == 1:
            w[r[0]] = ca.SX.unary(op, w[a[0]])
        else:
            w[r[0]] = ca.SX.binary(op, w[a[0]], w[a[1]])
    return ca.reshape(ca.vertcat(*out), expr.shape), c, np.array(values, dtype=float)
