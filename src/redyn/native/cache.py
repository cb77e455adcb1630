"""C from CasADi functions, compiled once with the system C compiler and cached on disk.

``c_source(functions, name)`` is the one generator of C text in redyn (libm only);
``shared_library(name, key_text, source)`` the one compile step: the library is cached
under ``$REDYN_CACHE`` (default ``~/.cache/redyn``) by a hash of the key text, the
compiler's identity (path and ``--version``), its flags and CasADi's version, so a second
run of the same model loads in milliseconds and a changed compiler rebuilds. Concurrent
builders (threads or processes) each write a uniquely named temporary file and rename it
into place atomically; the cache is bounded (``CACHE_BYTES``), oldest libraries first out.
``external(entry, library, key_text, functions)`` loads one of several functions compiled
together; without a working compiler the CasADi virtual machine is used (still exact).
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import casadi as ca

from redyn.native.split import pieces_for, split_source

#: Optimization of every compiled library: -O2, or $REDYN_OPT (the test suite uses -O1,
#: which compiles the largest machines' code about twice as fast; results are the same
#: IEEE arithmetic, and the benchmarks run at the default).
OPTIMIZATION = os.environ.get("REDYN_OPT", "-O2")
#: -fno-semantic-interposition lets the compiler inline CasADi's small helpers (sq, sign,
#: fmax, ...) of a shared library, which it must otherwise call through the PLT.
COMPILE_FLAGS = (OPTIMIZATION, "-shared", "-fPIC", "-fno-math-errno",
                 "-fno-semantic-interposition")
#: CasADi's fmax/fmin helpers call libm's (never inlined without -ffinite-math-only, which
#: would break NaN checks); the same C99 semantics inline: the other operand when one is
#: NaN. (The closed loop's model-based run: 12 % fewer instructions.)
_INLINE_HELPERS = (("  return fmax(x, y);", "  return x > y || y != y ? x : y;"),
                   ("  return fmin(x, y);", "  return x < y || y != y ? x : y;"))
#: Optimization of the partners of an ``external`` entry (its jac_, fwd1_ functions), which
#: are evaluated far less often than the entry itself: the same IEEE arithmetic, a shorter
#: compile.
PARTNER_OPTIMIZATION = "-O0"
#: Optimization of the pieces of an entry too long for one unit (``split.split_source``):
#: straight-line code, where -O2 costs twice -O1's compile time for no faster code. The
#: excavator's sensitivities in 6 pieces: 1.8 s of compiler CPU against 4.3 s whole at
#: -O2, an evaluation 3.6 µs against 3.5 µs, the same doubles.
SPLIT_OPTIMIZATION = os.environ.get("REDYN_OPT", "-O1")
CACHE_BYTES = 2 * 1024**3        # bound of the on-disk cache; the oldest files go first
#: The suffix of a shared library by ``sys.platform`` (else ".so"): the one table of it.
LIBRARY_SUFFIXES = {"darwin": ".dylib", "win32": ".dll", "cygwin": ".dll"}
_COMPILE_TIME = threading.local()   # wall time spent in the C compiler, per thread


def compile_seconds() -> float:
    """Wall time (s) this thread has spent in the C compiler so far."""
    return getattr(_COMPILE_TIME, "total", 0.0)


def cache_dir() -> Path:
    return Path(os.environ.get("REDYN_CACHE", Path.home() / ".cache" / "redyn"))


def library_suffix() -> str:
    """The suffix of the shared libraries of this platform (".so"; ".dylib" on macOS, ".dll"
    on Windows): what the caches name their libraries (this one's and the FMU binaries'
    ``$REDYN_CACHE/fmu``) and what ``bound_cache`` bounds."""
    return LIBRARY_SUFFIXES.get(sys.platform, ".so")


def compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


@functools.lru_cache(maxsize=8)
def compiler_identity(cc: str) -> str:
    """The compiler's path and the first line of its ``--version`` (part of the cache key)."""
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        first = (out.stdout or out.stderr).splitlines()[:1]
    except (OSError, subprocess.SubprocessError):
        first = []
    return f"{shutil.which(cc) or cc} {' '.join(first)}"


def c_source(functions: list[ca.Function], name: str, header: bool = False) -> str | tuple:
    """Self-contained C source of the functions (depends on libm only); with ``header``,
    (source, header text)."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": header, "casadi_real": "double"})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        text = Path(tmp, f"{name}.c").read_text()
        for libm_call, inline in _INLINE_HELPERS:
            text = text.replace(libm_call, inline)
        return (text, Path(tmp, f"{name}.h").read_text()) if header else text


#: Compilers that failed in this process (warned once each).
_FAILED: set[str] = set()


def _cached(name: str, key_text: str, cc: str) -> Path:
    """The cache path of library ``name`` (its folder made): keyed by ``key_text``, the
    compiler, its flags, the inlined helpers and CasADi's version."""
    key = hashlib.sha256(f"{key_text}\0{compiler_identity(cc)}\0{COMPILE_FLAGS}\0"
                         f"{_INLINE_HELPERS}\0{ca.__version__}".encode()).hexdigest()[:16]
    lib = cache_dir() / f"{name}_{key}{library_suffix()}"
    lib.parent.mkdir(parents=True, exist_ok=True)
    return lib


def _warn_failed(cc: str, name: str, stderr: str) -> None:
    """The warning that compiling ``name`` with ``cc`` failed: once per compiler, not once
    per library; stacklevel: the caller of ``shared_library``/``shared_library_parts``."""
    if cc not in _FAILED:
        _FAILED.add(cc)
        warnings.warn(f"compiling with {cc} failed (first: {name}); redyn uses the "
                      "slower CasADi virtual machine where it cannot compile:\n"
                      + stderr[-2000:], RuntimeWarning, stacklevel=4)


def shared_library(name: str, key_text: str, source) -> Path | None:
    """Path of the cached library ``name`` for ``key_text``, building it from
    ``source()`` (C text) on a miss; None when no C compiler works (with a warning when
    one exists but fails: once per compiler)."""
    cc = compiler()
    if cc is None:
        return None
    lib = _cached(name, key_text, cc)
    if lib.exists():
        return lib
    start = time.perf_counter()
    progress(f"compiling {name}")
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        c_file, tmp_lib = Path(tmp, f"{name}.c"), Path(tmp, lib.name)
        c_file.write_text(source())
        proc = subprocess.run([cc, *COMPILE_FLAGS, str(c_file), "-o", str(tmp_lib), "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            _warn_failed(cc, name, proc.stderr)
            return None
        os.replace(tmp_lib, lib)   # atomic: concurrent runs never see half a library
    _COMPILE_TIME.total = compile_seconds() + time.perf_counter() - start
    bound_cache(lib.parent, keep=lib)
    return lib


def shared_library_parts(name: str, key_text: str, parts) -> Path | None:
    """``shared_library`` of several translation units, compiled in parallel (one compiler
    process each, the machine's cores shared) and linked: ``parts()`` returns [(C text,
    optimization flag or None for ``OPTIMIZATION``)], e.g. a rarely called Jacobian at -O0
    beside the right-hand side at -O2 (the same IEEE arithmetic: the results do not
    change). Cached, atomic and bounded like ``shared_library``; None without a working
    compiler (warned once)."""
    cc = compiler()
    if cc is None:
        return None
    lib = _cached(name, f"parts\0{key_text}", cc)
    if lib.exists():
        return lib
    start = time.perf_counter()
    flags = COMPILE_FLAGS[1:]
    sources = parts()
    progress(f"compiling {name} ({len(sources)} parts in parallel)")
    with tempfile.TemporaryDirectory(dir=lib.parent, prefix=".build-") as tmp:
        procs, objects = [], []
        for i, (text, opt) in enumerate(sources):
            c_file, o_file = Path(tmp, f"{name}_{i}.c"), Path(tmp, f"{name}_{i}.o")
            c_file.write_text(text)
            objects.append(str(o_file))
            procs.append(subprocess.Popen([cc, opt or OPTIMIZATION, *flags, "-c", str(c_file),
                                           "-o", str(o_file)], stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True))
        errors = [p.communicate()[1] for p in procs]
        tmp_lib = Path(tmp, lib.name)
        failed = [e for p, e in zip(procs, errors) if p.returncode != 0]
        if not failed:
            link = subprocess.run([cc, *COMPILE_FLAGS, *objects, "-o", str(tmp_lib), "-lm"],
                                  capture_output=True, text=True)
            if link.returncode != 0:
                failed = [link.stderr]
        if failed:
            _warn_failed(cc, name, failed[0])
            return None
        os.replace(tmp_lib, lib)
    _COMPILE_TIME.total = compile_seconds() + time.perf_counter() - start
    progress(f"compiled {name} in {time.perf_counter() - start:.1f} s (cached for next time)")
    bound_cache(lib.parent, keep=lib)
    return lib


def progress(message: str) -> None:
    """A progress line on stderr while redyn builds, when stderr is a terminal (a
    pipe, a log or a test sees nothing)."""
    stream = sys.stderr
    if stream is not None and hasattr(stream, "isatty") and stream.isatty():
        print(f"redyn: {message}", file=stream, flush=True)


def bound_cache(folder: Path, keep: Path, limit: int | None = None) -> None:
    """Remove the least recently modified libraries (``library_suffix``) of ``folder`` until
    they fit in ``limit`` bytes (default ``CACHE_BYTES``); ``keep`` is never removed."""
    limit = CACHE_BYTES if limit is None else limit
    try:
        files = [(p.stat(), p) for p in folder.glob(f"*{library_suffix()}")]
    except OSError:
        return
    total = sum(st.st_size for st, _ in files)
    for st, p in sorted(files, key=lambda e: e[0].st_mtime):
        if total <= limit:
            break
        if p != keep:
            try:
                p.unlink()
                total -= st.st_size
            except OSError:
                pass


def external(entry: str, library: str, key_text: str, functions) -> ca.Function | None:
    """The function ``entry`` of the library ``redyn_<library>`` compiled from
    ``functions()`` (a list; ``entry`` among them, with partners such as its ``jac_``),
    cached under ``key_text``; None without a working compiler. ``functions`` is called
    only when the library must be built."""
    def parts():      # each function its own unit, compiled in parallel; the partners
        out = []                   # (Jacobians, forward derivatives) evaluated less often;
        for i, f in enumerate(functions()):      # a long entry cut into pieces (split.py)
            text = c_source([f], f"redyn_{library}_{i}")
            if f.name() != entry:
                out.append((text, PARTNER_OPTIMIZATION))
                continue
            pieces = split_source(text, pieces_for(text), f"redyn_{library}_{i}")
            out += [(t, None if len(pieces) == 1 else SPLIT_OPTIMIZATION) for t in pieces]
        return out

    lib = shared_library_parts(f"redyn_{library}", key_text, parts)
    return None if lib is None else ca.external(entry, str(lib))


def compiled(f: ca.Function, derivatives: bool = True) -> ca.Function:
    """A natively compiled equivalent of f (with its jac_ and fwd1_ derivatives, as
    CasADi's ``external`` expects), cached; f itself without a working compiler."""
    out = external(f.name(), f.name() + ("" if derivatives else "_only"),
                   f"{f.name()}\0{f.serialize()}\0{derivatives}",
                   lambda: [f, f.jacobian(), f.forward(1)] if derivatives else [f])
    return f if out is None else out
