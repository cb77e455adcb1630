"""The exported FMU checks a swing drive's cylinders at initialization as redyn's initial
state does (plant/rest.py ``strokes``, ``check_lengths``): a rack's cylinder at its travel
x = r ψ + x_0 within [0, rack_stroke] (both run-time parameters), a two-cylinder slew's two
at d_k(ψ). Before, the FMU gave swing drives ±inf strokes and started from there.

tests/data/slewing_rack.toml: r = 0.25 m, x_0 = 0.55 m, stroke 1.1 m, so ψ = 2.5 rad puts the
cylinder at 1.175 m, outside (the Python initial state refuses it); ψ = 2.1 rad at 1.075 m,
inside. tests/data/slewing_twin.toml: ψ = ±80° takes cylinder 1 (2) 3.6 mm past its
extended end (at ±78°, tests/test_swing_twin.py), the pair still holding the slew."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy.fmi1 import FMICallException  # noqa: E402
from fmu_runtime import Instance  # noqa: E402

import redyn  # noqa: E402
from redyn.errors import InputError  # noqa: E402
from redyn.export.fmu import build_fmu  # noqa: E402
from redyn.native.cache import compiler  # noqa: E402
from redyn.plant.initial_state import initial_state  # noqa: E402
from redyn.plant.system import HydraulicSystem  # noqa: E402

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")
DATA = Path(__file__).parent / "data"


def _built(tmp_path_factory, name):
    model = redyn.load_model(DATA / f"{name}.toml")
    folder = tmp_path_factory.mktemp(name)
    b = build_fmu(model, folder / f"{name}.fmu", 2, "cs")
    with zipfile.ZipFile(b.path) as zf:
        zf.extractall(folder / "unzipped")
    return model, folder / "unzipped"


@pytest.fixture(scope="module")
def rack(tmp_path_factory, shared_cache):
    return _built(tmp_path_factory, "slewing_rack")


@pytest.fixture(scope="module")
def twin(tmp_path_factory, shared_cache):
    return _built(tmp_path_factory, "slewing_twin")


def _refused(unzipped, start) -> str:
    inst = Instance(unzipped, "cs")
    try:
        with pytest.raises(FMICallException):
            inst.initialize(start)
        return inst.messages[-1][1]
    finally:
        inst.free()


def _starts(unzipped, start) -> None:
    inst = Instance(unzipped, "cs")
    inst.initialize(start)
    inst.free()


def _python_refuses(model, psi, parameters=None) -> str:
    system = HydraulicSystem(model)
    q = np.array(model.mechanism.experiment.initial_q, float)
    q[0] = psi
    with pytest.raises(InputError) as info:
        initial_state(system, system.parameter_vector(parameters), q=q)
    return str(info.value)


def test_the_fmu_refuses_the_rack_cylinder_outside_its_stroke(rack):
    model, unzipped = rack
    python = _python_refuses(model, 2.5)
    assert "the rack cylinder of swing drive 'swing'" in python and "1.175 m" in python
    text = _refused(unzipped, {"initial.q_psi": 2.5})
    for words in ("inconsistent initial state: the rack cylinder of swing drive 'swing' at "
                  "its travel x = r psi + x_0 = 1.175 m", "initial.q_psi = 143.2",
                  "lies outside its stroke [0, 1.1] m"):
        assert words in text, text
    _starts(unzipped, {"initial.q_psi": 2.1})             # inside (beyond the slew range)
    # the stroke and the radius are the run's parameters, as in Python
    _starts(unzipped, {"initial.q_psi": 2.5, "swing.rack_stroke": 1.2})
    python = _python_refuses(model, 2.1, {"swing.pinion_radius": 0.3})
    text = _refused(unzipped, {"initial.q_psi": 2.1, "swing.pinion_radius": 0.3})
    assert "x_0 = 1.18 m" in python and "x_0 = 1.18 m" in text, text


def test_the_fmu_refuses_a_twin_cylinder_outside_its_stroke(twin):
    model, unzipped = twin
    for k, deg in ((1, 80.0), (2, -80.0)):
        psi = math.radians(deg)
        python = _python_refuses(model, psi)
        assert f"cylinder {k} of swing drive 'swing' is 1.5652 m long" in python
        text = _refused(unzipped, {"initial.q_psi": psi})
        for words in (f"inconsistent initial state: cylinder {k} of swing drive 'swing' length "
                      "1.5652 m", f"initial.q_psi = {deg:g} deg",
                      "lies outside its stroke [0.95, 1.5616] m"):
            assert words in text, text
    _starts(unzipped, {"initial.q_psi": math.radians(30.0)})
