"""Rest states of slewing machines (plant/rest.py, plant/initial_state.py): a swing drive's
d is the slew angle, not a cylinder length.

* A swing motor has no stroke: psi = 3.5 rad (beyond the half turn the file declares) is
  a rest state; the old stroke check ran over the swing drive and called the slew angle
  "cylinder 'swing' length 3.5 m".
* A rack's cylinder is a cylinder: on tests/data/slewing_rack.toml (r = 0.25 m, x_0 =
  0.55 m, stroke 1.1 m) psi = 2.1 rad puts it at x = 1.075 m, inside its stroke (the old
  check refused it by the slew range), psi = 2.5 rad at x = 1.175 m, outside (the
  equilibrium accepted it): named as the rack's, in both rules and both coordinates.
* Its cylinder holds the torque τ = r (A1 P1 − A2 P2): on a tilted slew axis (τ ≠ 0 at
  rest) the old balance set A1 P1 − A2 P2 = τ. The independent path is the simulator's
  own right-hand side: at rest the accelerations vanish.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.plant.initial_state import initial_state, static_forces
from redyn.plant.system import HydraulicSystem

RACK = Path(__file__).parent / "data" / "slewing_rack.toml"
A1, A2, R, X0 = 0.01227184630, 0.008423782471, 0.25, 0.55


@pytest.fixture(scope="module")
def rack():
    return HydraulicSystem(redyn.load_model(RACK))


@pytest.fixture(scope="module")
def tilted(tmp_path_factory):
    """slewing_rack with its slew axis tilted 11.5 deg (a machine on a slope)."""
    text = RACK.read_text()
    vertical = "axis = [0.0, 0.0, 1.0]          # the slew axis: vertical"
    assert text.count(vertical) == 1
    path = tmp_path_factory.mktemp("tilted") / "tilted.toml"
    path.write_text(text.replace(vertical, "axis = [0.0, 0.2, 0.9797958971]"))
    return HydraulicSystem(redyn.load_model(path))


def _q(system, psi):
    q = np.array(system.model.mechanism.experiment.initial_q, float)
    q[0] = psi
    return q


def _accelerations(system, z):
    zd = np.array(system.rhs(0.0, z, np.zeros(system.n_act), system.parameter_vector()))
    return zd.ravel()[1:4 * system.n_act:4]


def test_a_swing_motor_has_no_stroke():
    system = HydraulicSystem(redyn.load_model("slewing_excavator"))
    q = _q(system, 3.5)
    for back in (None, 3e6):
        st = initial_state(system, q=q, back_pressure=back)
        assert st.z[0] == 3.5 and st.rule == "balance"
    assert system.equilibrium(q, 3e6)[0] == 3.5
    # a cylinder beyond its stroke is still named as one
    q[1] = np.radians(80.0)
    with pytest.raises(InputError, match=r"cylinder 'boom' length [\d.]+ m lies outside its "
                                         r"stroke \[1.95, 3.608\] m"):
        initial_state(system, q=q)


def test_the_rack_cylinder_inside_its_stroke_beyond_the_slew_range(rack):
    q = _q(rack, 2.1)
    assert not q[0] <= rack.model.mechanism.coordinates[0].upper     # beyond +120 deg
    st = initial_state(rack, q=q)
    assert st.z[0] == 2.1
    assert np.abs(_accelerations(rack, st.z)).max() < 1e-9
    assert np.allclose(rack.equilibrium(q, 3e6)[:2], [2.1, 0.0])


@pytest.mark.parametrize("coordinates", ["actuator", "joint"])
def test_the_rack_cylinder_outside_its_stroke_is_named_as_the_racks(rack, coordinates):
    system = rack if coordinates == "actuator" else HydraulicSystem(rack.model, "joint")
    q = _q(system, 2.5)
    words = (r"the rack cylinder of swing drive 'swing' lies outside its stroke \[0, 1.1\] "
             r"m: its travel x = r psi \+ x_0 = 1.175 m at psi = 143.2 deg")
    for call in (lambda: initial_state(system, q=q), lambda: system.equilibrium(q, 3e6)):
        with pytest.raises(InputError, match=words) as info:
            call()
        assert "length 2.5" not in str(info.value)
    # the stroke is the parameter vector's: a longer rack holds it
    p = system.parameter_vector({"swing.rack_stroke": 1.2})
    assert initial_state(system, p, q=q).z[0] == 2.5


def test_the_rack_holds_the_torque_of_a_tilted_slew_axis(tilted):
    q = _q(tilted, 0.6)
    f = static_forces(tilted.model, q)
    tau = tilted.model.joint_space(q, np.zeros(4))[2][0]          # G_psi, all on the swing
    assert abs(tau) > 1e4 and f[0] == pytest.approx(tau, rel=1e-9)
    st = initial_state(tilted, q=q)                  # the rod side holds: F = tau / r < 0
    assert st.pulling == ("swing",)
    p_cap, p_rod = st.z[2], st.z[3]
    assert A1 * p_cap - A2 * p_rod == pytest.approx(tau / R, rel=1e-9)
    assert np.abs(_accelerations(tilted, st.z)).max() < 1e-9
    z = tilted.equilibrium(q, [2e7, 3e6, 3e6, 3e6])
    assert A1 * z[2] - A2 * z[3] == pytest.approx(tau / R, rel=1e-9)
    assert np.abs(_accelerations(tilted, z)).max() < 1e-9


def test_the_identifications_rest_state_holds_the_rack_too(tilted):
    """``Plant.rest_state`` (symbolic in p, for the sensitivities): the same balance."""
    from redyn.plant.compile import Plant

    q = _q(tilted, 0.6)
    tau = tilted.model.joint_space(q, np.zeros(4))[2][0]
    d = tilted.model.kinematics(q)[0]
    rest = Plant(tilted, compile=False).rest_state
    z = np.array(rest(d, [1.4e7, 3e6, 3e6, 3e6], tilted.parameter_vector())[0]).ravel()
    assert A1 * z[2] - A2 * z[3] == pytest.approx(tau / R, rel=1e-9)
    assert np.abs(_accelerations(tilted, z)).max() < 1e-9


def test_the_fmus_initial_state_holds_the_rack_too(tilted):
    """The FMU's initial(q, ...) (export/fmu/initial.py, symbolic): the same balance."""
    from redyn.export.fmu.initial import initial_function

    q = _q(tilted, 0.6)
    tau = tilted.model.joint_space(q, np.zeros(4))[2][0]
    f = initial_function(tilted, "initial")
    z = np.array(f(q, np.zeros(4), np.zeros(4), [3e6] * 4, 0.0,
                   tilted.parameter_vector())[0]).ravel()
    assert z[2] == 3e6 and A1 * z[2] - A2 * z[3] == pytest.approx(tau / R, rel=1e-9)
    assert np.abs(_accelerations(tilted, z)).max() < 1e-9
