"""``export_fmu``: a machine as a Functional Mock-up Unit (FMI 2.0 or 3.0), compiled and
zipped.

The FMU holds modelDescription.xml, the binary for this platform (compiled from the
sources beside it with the system C compiler; libm only) and ``sources/`` with every C
file and header (and, in FMI 3.0, buildDescription.xml), so that it can be rebuilt on
any platform with a C99 compiler. Nothing of redyn, CasADi or Python is needed to run it.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

from redyn.errors import InputError, OutputError, RedynError, refuse_existing
from redyn.export.c import exported_functions
from redyn.export.fmu.csource import FMI_HEADERS, PREFIX, fmu_sources
from redyn.export.fmu.model_description import build_description, model_description
from redyn.export.fmu.variables import Interface
from redyn.io.files import atomic_write
from redyn.mechanics.model import Model
from redyn.native.cache import (OPTIMIZATION, bound_cache, cache_dir, compiler,
                                compiler_identity, library_suffix)

KINDS = ("both", "cs", "me")
#: Flags of the binary: redyn's own (native.cache), C99, only the FMI functions exported.
#: Bound of the cache of compiled FMU binaries ($REDYN_CACHE/fmu), oldest first out.
FMU_CACHE_BYTES = 512 * 1024**2
CFLAGS = (OPTIMIZATION, "-fno-math-errno", "-fPIC", "-shared", "-std=c99", "-fvisibility=hidden")


@dataclass(frozen=True)
class FmuBuild:
    """What ``build_fmu`` wrote: the file, its variables, the binary's platform folder,
    and the seconds spent generating and compiling."""

    path: Path
    fmi_version: int
    interface: Interface
    platform: str
    generate_seconds: float
    compile_seconds: float


def export_fmu(model: Model, path, fmi_version: int = 2, kind: str = "both",
               overwrite: bool = False) -> Path:
    """Write ``model`` as the FMU ``path`` (a .fmu file) and return its path; any circuit
    redyn simulates (docs/fmu.md).

    fmi_version: 2 or 3; kind: "both" (co-simulation and model exchange in one file),
    "cs" or "me". Inputs are the valve voltages u_<cylinder> (V); outputs the cylinder
    lengths d_, velocities ddot_, chamber pressures p_cap_, p_rod_ (of a slewing machine's
    swing drive: the slew angle in rad, rad/s and its motor's ports A, B), joint angles q_ and,
    for a supply whose pressure is a state, p_supply; tunable parameters every hydraulic
    parameter of the model file (named as ``HydraulicSystem.parameter_names``), each
    declared with the range the FMU accepts; fixed ones the initial state of the file's
    experiment (initial.q_*, initial.p_rod_* and, with given pressures, initial.qdot_*,
    initial.p_cap_*; initial.p_supply; as ``redyn.simulate``), and rtol of the
    co-simulation step. Raises OutputExistsError if ``path`` exists and not
    ``overwrite``, OutputError if it is a folder or lies below a file, InputError for a
    model without hydraulics (listing every missing part) or bad arguments, and
    RedynError without a working C compiler.
    """
    return build_fmu(model, path, fmi_version, kind, overwrite).path


def build_fmu(model: Model, path, fmi_version: int = 2, kind: str = "both",
              overwrite: bool = False, announce=None) -> FmuBuild:
    """``export_fmu``, returning what was built (``FmuBuild``); ``announce(text)`` is
    called once the arguments are checked, before the slow part (generating, compiling)."""
    version, path, problems = _version(fmi_version), Path(path), []
    if version is None:
        problems.append(f"the FMI version must be 2 or 3, not {fmi_version!r}")
    if kind not in KINDS:
        problems.append(f"kind must be one of {', '.join(KINDS)}, not {kind!r}")
    if path.suffix.lower() != ".fmu":
        problems.append(f"{path}: an FMU's file name ends in .fmu (write NAME.fmu)")
    if problems:                                     # every one in one message
        raise InputError("; ".join(problems))
    refuse_existing([path], overwrite)
    _check_destination(path)
    cc = _compiler()
    _check_drives(model)
    if announce is not None:
        announce(f"exporting {model.name} as an FMI {version}.0 FMU (generating C, compiling "
                 "with " + Path(cc).name + ")...")
    start = time.perf_counter()
    exported = exported_functions(model, PREFIX)
    if exported[2] is None:
        raise InputError(f"model '{model.name}' has no state-space form to export as an FMU: "
                         f"{exported[1].get('state space (rhs, jac_rhs)', '')}; the FMU "
                         "carries every circuit redyn simulates, so fix that first")
    sources = fmu_sources(model, version, kind, exported)
    generated = time.perf_counter()
    folder, suffix = _platform(version)
    with tempfile.TemporaryDirectory(prefix="redyn-fmu-") as tmp:
        root = Path(tmp)
        src = root / "sources"
        src.mkdir()
        for name, text in sources.files.items():
            (src / name).write_text(text)
        if version == 3:
            (src / "buildDescription.xml").write_text(
                build_description(sources.model_identifier, list(sources.compile)))
        binary = root / "binaries" / folder / f"{sources.model_identifier}{suffix}"
        binary.parent.mkdir(parents=True)
        _compile(cc, src, sources.compile, binary)
        compiled = time.perf_counter()
        (root / "modelDescription.xml").write_text(model_description(
            sources.interface, version, sources.token, sources.model_identifier,
            list(sources.compile)))
        licenses = root / "documentation" / "licenses"
        licenses.mkdir(parents=True)
        shutil.copy(FMI_HEADERS / "LICENSE.txt", licenses / "fmi-headers-BSD-2-Clause.txt")
        refuse_existing([path], overwrite)
        _zip(root, path)
    return FmuBuild(path, version, sources.interface, folder, generated - start,
                    compiled - generated)


def _check_drives(model: Model) -> None:
    """InputError listing every part an FMU needs and the model lacks: the [hydraulics]
    section and each cylinder's hydraulic fields (an FMU simulates the drives, eq. 33)."""
    mech = model.mechanism
    missing = ([] if mech.supply is not None else ["the [hydraulics] section"]) + [
        f"the hydraulic fields of [actuators.{name}]" for name, act in mech.actuators.items()
        if act.hydraulics is None]
    if not mech.actuators:
        missing.append("a cylinder ([actuators.NAME])")
    if missing:
        raise InputError(
            f"model '{model.name}' cannot be exported as an FMU: an FMU simulates the "
            f"electro-hydraulic drives (eq. 33), and the model lacks {'; '.join(missing)}. "
            "Write them (docs/model-format.md, 'Hydraulic circuits': tank_pressure, a supply, "
            "the fluid and, per cylinder, area_cap, area_rod, dead volumes, leakage, friction "
            "and a valve), or export the mechanics alone with 'redyn codegen' or "
            "'redyn export mjcf'")


def _check_destination(path: Path) -> None:
    """OutputError, before any work, if ``path`` is a folder or lies below a file."""
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give the FMU's file name (NAME.fmu)")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{path}: cannot be written, {parent} is a file and not a "
                                  "folder; choose another --out")
            return


def _version(fmi_version) -> int | None:
    """2 or 3 from "2", "2.0", 3, ...; None for anything else."""
    text = str(fmi_version).strip()
    return 2 if text in ("2", "2.0") else 3 if text in ("3", "3.0") else None


def _compiler() -> str:
    """The C compiler's path, or RedynError naming what was looked for."""
    cc = compiler()
    found = shutil.which(cc) if cc else None
    if found is None:
        looked = f"CC={os.environ['CC']!r} is not an executable" if os.environ.get("CC") \
            else "neither gcc nor cc is on the PATH"
        raise RedynError(f"no C compiler: an FMU carries a binary compiled from its C "
                         f"sources, and {looked}; install gcc or clang, or set CC")
    return found


def _platform(version: int) -> tuple[str, str]:
    """(binaries/ folder, library suffix) of this platform in FMI ``version``."""
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "x64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    system = {"linux": "linux", "darwin": "darwin", "win32": "windows"}.get(
        sys.platform, sys.platform)
    suffix = library_suffix()          # (the cache of binaries is bounded by it too)
    if version == 3:
        return f"{arch}-{system}", suffix
    bits = "64" if sys.maxsize > 2**32 else "32"
    return {"windows": f"win{bits}"}.get(system, f"{system}{bits}"), suffix


def _compile(cc: str, src: Path, files, binary: Path) -> None:
    """Compile the FMU's binary from its sources, or copy it from ``$REDYN_CACHE/fmu``
    where the same sources (every file of sources/), compiler and flags built it before:
    the identical binary, without the compile (a repeated export, the test suite's cells)."""
    key = hashlib.sha256("\0".join([compiler_identity(cc), *CFLAGS, *files]).encode())
    for f in sorted(src.rglob("*")):
        if f.is_file():
            key.update(f"\0{f.relative_to(src).as_posix()}\0".encode() + f.read_bytes())
    cached = cache_dir() / "fmu" / f"{binary.stem}_{key.hexdigest()[:20]}{binary.suffix}"
    if cached.is_file():
        shutil.copyfile(cached, binary)
        return
    command = [cc, *CFLAGS, f"-I{src}", *(str(src / f) for f in files), "-o", str(binary),
               "-lm"]
    try:
        proc = subprocess.run(command, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise RedynError(f"the C compiler {cc} cannot run: {exc.strerror}") from None
    if proc.returncode != 0:
        raise RedynError(f"compiling the FMU's binary with {cc} failed:\n"
                         + proc.stderr.strip()[-3000:])
    try:                       # a unique name renamed into place: concurrent exports agree
        cached.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=cached.parent, prefix=".build-")
        os.close(fd)
        shutil.copyfile(binary, tmp)
        os.replace(tmp, cached)
        bound_cache(cached.parent, keep=cached, limit=FMU_CACHE_BYTES)
    except OSError:            # a cache that cannot be written costs the next compile only
        pass


def _zip(root: Path, path: Path) -> None:
    """Zip ``root`` into ``path`` atomically (a temporary file renamed into place)."""
    with atomic_write(path, overwrite=True, mode="wb") as fh:
        with zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
            for file in sorted(p for p in root.rglob("*") if p.is_file()):
                zf.write(file, file.relative_to(root).as_posix())
