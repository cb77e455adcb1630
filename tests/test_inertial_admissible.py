"""Run-time inertial parameters refused as the model file refuses them
(mechanics/mechanism.py ``admissible_parameter``, mechanics/inertial.py ``check_values``):
a link's mass ≤ 0, a slewing link's tensor not positive definite (a thin rod's
diag(0, I, I) obeys the triangle inequality, and was accepted as merely semidefinite).
Before, ``parameters={"links.carriage.mass": 0}`` ran (mass is ≥ 0 by its kind,
NON_NEGATIVE, which holds for cylinder parts and the payload)."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.io.measurement import Measurement
from redyn.plant.system import nominal_parameters

pytestmark = pytest.mark.usefixtures("shared_cache")   # tests/conftest.py

ROD = {"links.carriage.inertia_xx": 0.0, "links.carriage.inertia_xy": 0.0,
       "links.carriage.inertia_xz": 0.0, "links.carriage.inertia_yz": 0.0}


@pytest.fixture(scope="module")
def planar():
    return redyn.load_model("forging_manipulator")


@pytest.fixture(scope="module")
def slewing():
    return redyn.load_model("slewing_excavator")


def _record(model):
    """A valid (resting) record: the start's lengths held for 0.2 s."""
    exp = model.mechanism.experiment
    d = model.kinematics(np.asarray(exp.initial_q, float))[0]
    t = np.arange(0.0, 0.2 + 1e-9, 0.01)
    m = len(model.actuator_names)
    return Measurement(t, np.zeros((len(t), m)), np.tile(d, (len(t), 1)),
                       tuple(model.actuator_names))


@pytest.mark.parametrize("value", [0.0, -5.0])
def test_a_massless_link_is_refused_by_simulate_and_identify(planar, value):
    name = "links.gripper.mass"
    with pytest.raises(InputError, match=rf"'{name}' must be (finite and )?> 0"):
        redyn.simulate(planar, parameters={name: value}, duration=0.1)
    with pytest.raises(InputError, match=rf"'{name}' must be (finite and )?> 0"):
        redyn.identify(planar, _record(planar), fit=["lift.leakage"], starts=1,
                       parameters={name: value})


def test_massless_cylinder_parts_and_payload_stay_allowed(planar):
    known = nominal_parameters(planar)
    allowed = {k: 0.0 for k in known if k.endswith((".barrel.mass", ".rod.mass"))}
    if "payload.mass" in known:
        allowed["payload.mass"] = 0.0
    assert allowed
    system = redyn.HydraulicSystem(planar)
    p = system.parameter_vector(allowed)
    assert all(p[system.parameter_names.index(k)] == 0.0 for k in allowed)


def test_a_slewing_machines_carriage_mass_and_tensor(slewing):
    for bad, words in [({"links.carriage.mass": 0.0},
                        r"'links.carriage.mass' must be (finite and )?> 0"),
                       ({"links.boom.mass": -1.0}, r"'links.boom.mass' must be (finite and )?> 0"),
                       ({**ROD, "links.carriage.inertia_yy": 1e4,
                         "links.carriage.inertia": 1e4},
                        r"tensor of 'links.carriage'.*positive definite")]:
        with pytest.raises(InputError, match=words):
            redyn.simulate(slewing, parameters=bad, duration=0.1)
        with pytest.raises(InputError, match=words):
            redyn.identify(slewing, _record(slewing), fit=["swing.leakage"], starts=1,
                           parameters=bad)
    # the triangle inequality, as before
    with pytest.raises(InputError, match="triangle"):
        redyn.simulate(slewing, parameters={**ROD, "links.carriage.inertia_xx": 1.0,
                                            "links.carriage.inertia_yy": 1.0,
                                            "links.carriage.inertia": 1e4}, duration=0.1)


def test_the_fmus_rule_refuses_a_massless_link():
    from redyn.export.fmu.variables import rule
    assert rule("links.boom.mass") == "positive"
    assert rule("boom.rod.mass") == rule("payload.mass") == "non_negative"
