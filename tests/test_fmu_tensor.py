"""The exported FMU refuses a start whose slewing link's inertia tensor (the tunable
``links.NAME.inertia``, ``inertia_xx`` ... ``inertia_yz``) is not positive definite or
breaks the triangle inequality, as redyn's Python side does
(``inertial_spatial.check_tensors``): ten margins per link, its leading minors > 0
(Sylvester) and the principal minors of tr(T)/2 - T >= 0 (export/fmu/initial.py
``tensor_margins``), checked with the other rules between parameters. Before, only a link's mass > 0 was checked and
the FMU started with a tensor no rigid body has.

slewing_excavator's boom: I_xx = 360, I_yy = 4960, I_zz = 5200 kg m^2 (I_xy 150)."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.export.fmu.initial import margins_function, tensor_margins
from redyn.plant.system import HydraulicSystem

BOOM = "links.boom"


@pytest.fixture(scope="module")
def system():
    return HydraulicSystem(redyn.load_model("slewing_excavator"))


def test_the_margins_agree_with_the_eigenvalues(system):
    """Sylvester's minors > 0 exactly when numpy's smallest eigenvalue is > 0; the
    triangle's minors >= 0 exactly when numpy's moments obey it."""
    names = system.parameter_names
    rules = [r.text for r in tensor_margins(system)]
    boom = [i for i, t in enumerate(rules) if f"'{BOOM}'" in t]
    assert len(rules) == 10 * 6 and len(boom) == 10     # carriage and five links
    f = margins_function(system, "m")
    first = f.numel_out(0) - len(rules)                  # the tensors' margins come last
    rng = np.random.default_rng(3)
    p0 = system.parameter_vector()
    seen = set()
    for _ in range(300):
        A = rng.normal(size=(3, 3))
        T = A @ A.T + rng.uniform(-1.5, 1.5) * np.eye(3)    # definite or not, about half each
        p = p0.copy()
        for key, (i, j) in {"xx": (0, 0), "yy": (1, 1), "xy": (0, 1), "xz": (0, 2),
                            "yz": (1, 2)}.items():
            p[names.index(f"{BOOM}.inertia_{key}")] = T[i, j]
        p[names.index(f"{BOOM}.inertia")] = T[2, 2]
        m = f(p).full().ravel()[first:][boom]
        lam = np.linalg.eigvalsh(T)
        definite, triangle = lam[0] > 0, lam[0] + lam[1] >= lam[2]
        seen.add((definite, triangle))
        assert bool(np.all(m[:3] > 0)) == definite, (T, m)
        assert bool(np.all(m[3:] >= 0)) == triangle, (T, m)
    # (the triangle inequality implies semidefinite: never (False, True) but on an edge)
    assert seen == {(True, True), (True, False), (False, False)}


def test_a_planar_machine_has_none():
    assert tensor_margins(HydraulicSystem(redyn.load_model("excavator"))) == []


# ---------------------------------------------------------------------------- the FMU
fmpy = pytest.importorskip("fmpy")

from fmpy.fmi1 import FMICallException  # noqa: E402
from fmu_runtime import Instance  # noqa: E402

from redyn.export.fmu import build_fmu  # noqa: E402
from redyn.native.cache import compiler  # noqa: E402


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory, shared_cache):
    if compiler() is None:
        pytest.skip("no C compiler")
    folder = tmp_path_factory.mktemp("slewing_excavator")
    b = build_fmu(redyn.load_model("slewing_excavator"), folder / "s.fmu", 2, "cs")
    with zipfile.ZipFile(b.path) as zf:
        zf.extractall(folder / "unzipped")
    return folder / "unzipped"


@pytest.mark.parametrize("entry, value, words", [
    ("inertia_xx", 0.0, "positive definite, as no rigid body's is otherwise: its leading "
     "minor 1 of 3"),                  # admitted alone (>= 0), not definite
    ("inertia_xy", 2000.0, "leading minor 2 of 3"),     # I_xx I_yy - I_xy^2 < 0
    ("inertia_xz", 1500.0, "leading minor 3 of 3"),     # the 2x2 minors > 0, det < 0
    ("inertia", 6000.0, "must obey the triangle inequality"),   # 360 + 4960 < 6000
])
def test_the_fmu_refuses_a_tensor_no_body_has(unzipped, system, entry, value, words):
    start = {f"{BOOM}.{entry}": value}
    with pytest.raises(InputError, match=f"inertia tensor of '{BOOM}'"):
        system.parameter_vector(start)
    inst = Instance(unzipped, "cs")
    try:
        with pytest.raises(FMICallException):
            inst.initialize(start)
        text = inst.messages[-1][1]
    finally:
        inst.free()
    assert f"the inertia tensor of '{BOOM}' ({BOOM}.inertia, " in text and words in text, text


def test_the_fmu_starts_with_a_changed_admissible_tensor(unzipped, system):
    start = {f"{BOOM}.inertia_xy": 600.0, f"{BOOM}.inertia_xx": 500.0}
    system.parameter_vector(start)                       # Python admits it
    inst = Instance(unzipped, "cs")
    try:
        inst.initialize(start)
    finally:
        inst.free()
