"""The C co-simulation master of ``fmi_harness.c`` for bench_fmu.py, and an FMU's copy
whose doStep does nothing (to measure an importer's own per-step overhead).

``Harness(folder)`` compiles fmi_harness.c into ``folder`` (cc -O2); ``.master(unzipped,
inputs, outputs).run(u_table, h, rtol)`` runs one FMI 2.0 co-simulation of an extracted
FMU entirely in C and returns (outputs (n + 1, n_y), loop seconds, seconds inside doStep).
``null_step_copy(unzipped, dest)``: the FMU recompiled from its own sources/ with
``fmi2DoStep`` returning at once (the state never moves), everything else unchanged.
"""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
from fmpy import read_model_description

HERE = Path(__file__).resolve().parent
_P = ctypes.POINTER


def _headers() -> Path:
    from redyn.export.fmu.csource import FMI_HEADERS  # noqa: PLC0415
    return FMI_HEADERS


def _cc() -> str:
    from redyn.native.cache import compiler  # noqa: PLC0415
    return compiler() or "cc"


class Harness:
    """fmi_harness.c compiled into ``folder`` and loaded."""

    def __init__(self, folder):
        lib = Path(folder) / "fmi_harness.so"
        subprocess.run([_cc(), "-O2", "-shared", "-fPIC", f"-I{_headers()}",
                        str(HERE / "fmi_harness.c"), "-o", str(lib), "-ldl"], check=True)
        self.lib = ctypes.CDLL(str(lib))
        f = self.lib.fmi_harness_run
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint,
                      ctypes.c_double, ctypes.c_int, _P(ctypes.c_uint), _P(ctypes.c_double),
                      ctypes.c_int, _P(ctypes.c_uint), _P(ctypes.c_double), ctypes.c_long,
                      ctypes.c_double, _P(ctypes.c_double)]

    def master(self, unzipped, inputs, outputs) -> "Master":
        """The extracted FMU's co-simulation by this harness, setting ``inputs`` and
        reading ``outputs`` (variable names) at every communication point."""
        return Master(self.lib, Path(unzipped), list(inputs), list(outputs))


class Master:
    """One FMU's co-simulation run by ``fmi_harness_run`` (``Harness.master``)."""

    def __init__(self, lib, unzipped: Path, inputs: list, outputs: list):
        md = read_model_description(str(unzipped))
        vrs = {v.name: v.valueReference for v in md.modelVariables}
        ident = md.coSimulation.modelIdentifier
        self._run = lib.fmi_harness_run
        self._fixed = (str(unzipped / "binaries" / "linux64" / f"{ident}.so").encode(),
                       md.guid.encode(), (unzipped / "resources").as_uri().encode(),
                       vrs["rtol"])
        self._vr_u = (ctypes.c_uint * len(inputs))(*[vrs[k] for k in inputs])
        self._vr_y = (ctypes.c_uint * len(outputs))(*[vrs[k] for k in outputs])
        self.n_u, self.n_y = len(inputs), len(outputs)

    def run(self, u_table, h: float, rtol: float):
        """len(u_table) steps of h s in C, u_table (n, n_u) [V]: (y (n + 1, n_y), the
        loop's seconds, the seconds inside fmi2DoStep), both timed in C."""
        u = np.ascontiguousarray(u_table, float)
        if u.ndim != 2 or u.shape[1] != self.n_u:
            raise ValueError(f"u_table must be (n, {self.n_u}), got {u.shape}")
        y = np.zeros((u.shape[0] + 1, self.n_y))
        sec = (ctypes.c_double * 2)()
        library, guid, resources, vr_rtol = self._fixed
        code = self._run(library, guid, resources, vr_rtol, rtol, self.n_u, self._vr_u,
                         u.ctypes.data_as(_P(ctypes.c_double)), self.n_y, self._vr_y,
                         y.ctypes.data_as(_P(ctypes.c_double)), u.shape[0], h, sec)
        if code != 0:
            raise RuntimeError(f"fmi_harness_run failed with code {code}")
        return y, sec[0], sec[1]


_DO_STEP = re.compile(r"(fmi2Status fmi2DoStep\([^)]*\)\s*\{)")


def null_step_copy(unzipped, dest) -> Path:
    """A copy of the extracted FMU at ``dest`` whose fmi2DoStep returns fmi2OK at once."""
    unzipped, dest = Path(unzipped), Path(dest)
    shutil.copytree(unzipped, dest)
    src = dest / "sources"
    text = (src / "fmi2.c").read_text()
    patched, count = _DO_STEP.subn(r"\1\n  return fmi2OK;", text)
    if count != 1:
        raise RuntimeError("fmi2DoStep not found in the FMU's fmi2.c")
    (src / "fmi2.c").write_text(patched)
    md = read_model_description(str(dest))
    ident = md.coSimulation.modelIdentifier
    files = sorted(p for p in src.glob("*.c"))
    subprocess.run([_cc(), "-O2", "-fPIC", "-shared", "-std=c99", "-fvisibility=hidden",
                    "-w", f"-I{src}", *map(str, files), "-o",
                    str(dest / "binaries" / "linux64" / f"{ident}.so"), "-lm"], check=True)
    return dest
