"""Compiling CasADi functions to native code, cached on disk per function.

``compiled(f)`` generates C for f together with its Jacobian and forward derivative
(named as CasADi's ``external`` expects: ``jac_<name>``, ``fwd1_<name>``), compiles it with
the system C compiler and loads it. The library is cached under ``$REDYN_CACHE`` (default
``~/.cache/redyn``) by a hash of the generated source, so a second run of the same model
loads in milliseconds. Without a working compiler the CasADi virtual machine is used.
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
