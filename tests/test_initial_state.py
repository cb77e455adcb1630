"""The initial state, one rule everywhere (issue 22 point 5): plant/initial_state.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.plant.initial_state import BACK_PRESSURE, initial_state, static_forces
from redyn.plant.system import HydraulicSystem

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def forging_system(forging):
    return HydraulicSystem(forging)


def _areas(model):
    return (np.array([a.hydraulics.area_cap for a in model.mechanism.actuators.values()]),
            np.array([a.hydraulics.area_rod for a in model.mechanism.actuators.values()]))


def test_pulling_cylinder_held_by_its_rod_side(forging, forging_system):
    """One rod pressure for all cylinders where one pulls: the old rule (cap from the
    balance) refused 100 Pa on the horizontal cylinder with a negative cap pressure; now
    its rod side holds, the cap at the back pressure, and both balance G_d exactly."""
    q0 = forging.mechanism.experiment.initial_q
    with pytest.raises(InputError, match="cap pressure of -"):
        forging_system.equilibrium(q0, [2e6, 100.0])        # the old rule, kept as it was
    st = initial_state(forging_system, q=q0, back_pressure=[2e6, 100.0])
    assert st.pulling == ("horizontal",)
    z = st.z
    a1, a2 = _areas(forging)
    p1, p2 = z[2::4], z[3::4]
    assert p1[1] == 100.0 and p2[0] == 2e6
    f = static_forces(forging, q0)
    assert a1 * p1 - a2 * p2 == pytest.approx(f, rel=1e-12)
    # at rest there: the accelerations vanish (the simulator's own right-hand side)
    zd = np.array(forging_system.rhs(0, z, [0.0, 0.0], forging_system.parameter_vector())).ravel()
    assert np.abs(zd[1::4]).max() < 1e-9
    r = redyn.simulate(forging, duration=0.1, initial_rod_pressure=[2e6, 100.0])
    assert np.allclose(r.z[0], z)


def test_pulling_cylinder_below_tank_pressure_switches_sides():
    """The excavator's arm at 30 bar on its rod would need 0.18 MPa in its cap, below the
    3 bar tank: the rod side holds instead; every chamber lies in (P_T, P_s]."""
    model = redyn.load_model("excavator")
    system = HydraulicSystem(model)
    st = initial_state(system)
    assert st.rule == "balance" and st.pulling == ("arm",)
    p = np.r_[st.z[2::4][:3], st.z[3::4][:3]]
    assert np.all(p > 3e5) and np.all(p <= 30e6)


def test_file_pressures_win_and_a_state_wins_over_them():
    model = redyn.load_model(DATA / "crane_circuit.toml")
    system = HydraulicSystem(model)
    st = initial_state(system)
    assert st.rule == "file"
    assert st.z[2:4].tolist() == [8e6, 2e6] and st.z[6:8].tolist() == [3e6, 4e6]
    z = st.z.copy()
    z[2] = 7e6
    assert initial_state(system, z0=z).z[2] == 7e6
    with pytest.raises(InputError, match="z0 must be"):
        initial_state(system, z0=z[:-1])


def test_every_cylinder_that_cannot_be_held_is_named():
    system = HydraulicSystem(redyn.load_model("excavator"))
    p = system.parameter_vector({"supply_pressure": 3e6})
    with pytest.raises(InputError) as err:
        initial_state(system, p, back_pressure=2.5e6)
    msg = str(err.value)
    assert "'boom' needs 136.8 kN" in msg and "'arm' needs -23.89 kN" in msg   # both at once
    assert "'bucket'" not in msg
    assert "cannot be held at rest" in msg and "higher supply pressure" in msg


def test_default_back_pressure_without_a_stated_one(forging, forging_system):
    q0 = forging.mechanism.experiment.initial_q
    st = initial_state(forging_system, q=q0, back_pressure=None)
    assert st.z[3] == 2e6 == BACK_PRESSURE         # the file's 2 MPa, also the default
