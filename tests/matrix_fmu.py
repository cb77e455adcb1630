"""The FMU cells of the capability matrix (``matrix_cells``): FMI 2 and 3, co-simulation
and model exchange, each validated by FMPy and run against ``redyn.simulate``."""

from __future__ import annotations

import functools
import zipfile
from pathlib import Path

import numpy as np

import redyn
from matrix_cells import model


@functools.lru_cache(maxsize=None)
def _fmu(name, version, folder):
    from redyn.export.fmu.package import export_fmu

    path = export_fmu(model(name), Path(folder) / f"{name}_fmi{version}.fmu", version)
    unzip = Path(folder) / f"{name}_fmi{version}"
    with zipfile.ZipFile(path) as z:
        z.extractall(unzip)
    return path, unzip


def _fmu_cell(name, work, version, kind):
    """FMPy validates the FMU; held inputs for 0.3 s, its d and p against redyn.simulate."""
    import fmpy

    m = model(name)
    path, unzip = _fmu(name, version, str(Path(work).parent / "fmus"))
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(path))
    assert not problems, problems
    u = {f"u_{a}": 2.0 * (-1) ** i for i, a in enumerate(m.actuator_names)}
    ref = redyn.simulate(m, inputs={a: str(v) for a, v in zip(m.actuator_names, u.values())},
                         duration=0.3, output_period=0.01)
    t = np.array([0.0, 0.3])
    from fmu_runtime import signals
    res = fmpy.simulate_fmu(str(unzip), fmi_type="CoSimulation" if kind == "cs" else
                            "ModelExchange", stop_time=0.3, output_interval=0.01,
                            input=signals(t, {k: [v, v] for k, v in u.items()}),
                            output=[f"d_{a}" for a in m.actuator_names]
                            + [f"p_cap_{a}" for a in m.actuator_names],
                            **({"solver": "CVode"} if kind == "me" else {}))
    tol_d, tol_p = (1e-5, 2e4) if kind == "cs" else (1e-4, 2e5)
    for i, a in enumerate(m.actuator_names):
        got = np.interp(ref.t, res["time"], res[f"d_{a}"])
        assert np.abs(got - ref.d[:, i]).max() < tol_d, f"d_{a} differs"
        got = np.interp(ref.t, res["time"], res[f"p_cap_{a}"])
        assert np.abs(got - ref.p_cap[:, i]).max() < tol_p, f"p_cap_{a} differs"
    return f"FMI {version} {kind.upper()}: FMPy-valid, = simulate"


def fmu2_cs(name, work):
    return _fmu_cell(name, work, 2, "cs")


def fmu2_me(name, work):
    return _fmu_cell(name, work, 2, "me")


def fmu3_cs(name, work):
    return _fmu_cell(name, work, 3, "cs")


def fmu3_me(name, work):
    return _fmu_cell(name, work, 3, "me")


