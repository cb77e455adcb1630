"""One lever per drive (plant/rest.py ``levers``): the drive's force f = a1 P1 − a2 P2 through
the same (a1, a2) in every rest state and in the weighing and the feedforward, a rack's
radius and a swing motor's η, i, D read from the run-time parameters.

Machines on an 11.5° slope (tests/data/slewing_rack.toml, slewing_excavator with its motor):
the swing holds the gravity torque G_ψ ≠ 0 at rest. The independent path is the simulator's
own right-hand side at the run-time parameters: at rest the accelerations vanish. Before, the
weighing's areas and the feedforward's fallback start took the file's radius
(``Hydraulics.levers``) and every rest state held a swing motor as if η = 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.plant.initial_state import initial_state
from redyn.plant.rest import levers
from redyn.plant.system import HydraulicSystem

RACK = Path(__file__).parent / "data" / "slewing_rack.toml"
VERTICAL = "axis = [0.0, 0.0, 1.0]          # the slew axis: vertical"
SLOPE = "axis = [0.0, 0.2, 0.9797958971]"
A1, A2 = 0.01227184630, 0.008423782471          # the rack's cylinder, m²
CHANGED = {"swing.pinion_radius": 0.31}           # the file's 0.25 m
MOTOR = {"swing.efficiency": 0.85, "swing.displacement": 1.3e-4}   # the file's 1, 1.2e-4


def _tilted_file(tmp_path_factory, text, name):
    assert text.count(VERTICAL) == 1
    path = tmp_path_factory.mktemp(name) / f"{name}.toml"
    path.write_text(text.replace(VERTICAL, SLOPE))
    return HydraulicSystem(redyn.load_model(path))


@pytest.fixture(scope="module")
def rack(tmp_path_factory):
    return _tilted_file(tmp_path_factory, RACK.read_text(), "rack")


@pytest.fixture(scope="module")
def motor(tmp_path_factory):
    from redyn.io.load import model_path
    return _tilted_file(tmp_path_factory, Path(model_path("slewing_excavator")).read_text(),
                        "motor")


def _q(system, psi=0.6):
    q = np.array(system.model.mechanism.experiment.initial_q, float)
    q[0] = psi
    return q


def _accelerations(system, z, p):
    zd = np.array(system.rhs(0.0, z, np.zeros(system.n_act), p)).ravel()
    return zd[1:4 * system.n_act:4]


def _torque(system, q):
    return system.model.joint_space(q, np.zeros(system.model.n))[2][0]


def _rest_states(system, p, q):
    """z of every rest state at q on the parameter vector p (actuator space)."""
    from redyn.control.trim import trim
    from redyn.export.fmu.initial import initial_function
    from redyn.plant.compile import Plant

    n, m = system.model.n, system.n_act
    d = system.model.kinematics(q)[0]
    rest = Plant(system, compile=False).rest_state
    fmu = initial_function(system, "initial")
    back = [2e7] + [3e6] * (m - 1)        # the swing's rod side pulls on this slope
    return {
        "equilibrium": system.equilibrium(q, back, p),
        "initial_state": initial_state(system, p, q=q, back_pressure=3e6).z,
        "Plant.rest_state": np.array(rest(d, back, p)[0]).ravel(),
        "fmu initial": np.array(fmu(q, np.zeros(n), np.zeros(m), [3e6] * m, 0.0,
                                    p)[0]).ravel(),
        "trim": trim(system, d, np.zeros(m), p).z,
    }


def test_every_rest_state_holds_the_rack_with_the_changed_radius(rack):
    p = rack.parameter_vector(CHANGED)
    q = _q(rack)
    tau = _torque(rack, q)
    assert abs(tau) > 1e4
    # the file's radius held at rest is not at rest with the changed one
    assert np.abs(_accelerations(rack, rack.equilibrium(q, [2e7] + [3e6] * 3), p))[0] > 1e-3
    for name, z in _rest_states(rack, p, q).items():
        assert 0.31 * (A1 * z[2] - A2 * z[3]) == pytest.approx(tau, rel=1e-9), name
        assert np.abs(_accelerations(rack, z, p)).max() < 1e-9, name


def test_every_rest_state_holds_the_motor_with_its_efficiency(motor):
    """τ = η i D / (2π) (p_A − p_B): before, every rest state held η = 1 (and the file's D)."""
    p = motor.parameter_vector(MOTOR)
    q = _q(motor)
    tau = _torque(motor, q)
    a = 0.85 * 150.0 * 1.3e-4 / (2 * np.pi)
    assert abs(tau) > 1e4
    for name, z in _rest_states(motor, p, q).items():
        assert a * (z[2] - z[3]) == pytest.approx(tau, rel=1e-9), name
        assert np.abs(_accelerations(motor, z, p)).max() < 1e-9, name


def test_the_joint_space_rest_state_reads_the_radius(rack):
    """JointRest (identification/joint_space.py): the radius of p, and ∂z/∂r by differences."""
    from redyn.identification.joint_space import JointRest

    system = HydraulicSystem(rack.model, "joint")
    q = _q(system)
    d = system.model.kinematics(q)[0]
    rest = JointRest(system)
    p = system.parameter_vector(CHANGED)
    z, _, _, dz_dp = rest(d, np.full(4, 3e6), p)
    names = system.state_names()
    pc, pr = (z[names.index(f"{c}_swing")] for c in ("p_cap", "p_rod"))
    assert 0.31 * (A1 * pc - A2 * pr) == pytest.approx(_torque(system, q), rel=1e-8)
    k = system.parameter_names.index("swing.pinion_radius")
    p2 = p.copy()
    p2[k] += 1e-4
    fd = (rest(d, np.full(4, 3e6), p2)[0] - z) / 1e-4
    assert np.abs(fd).max() > 1e7 and dz_dp[:, k] == pytest.approx(fd, rel=1e-3, abs=1.0)
    assert np.abs(np.delete(dz_dp, k, axis=1)).max() == 0


def test_the_weighing_sees_the_held_torque_through_the_changed_radius(rack):
    from redyn.identification.weigh_record import areas

    p = rack.parameter_vector(CHANGED)
    q = _q(rack)
    z = rack.equilibrium(q, [2e7] + [3e6] * 3, p)
    d = z[0::4][None, :4]
    a1, a2 = areas(rack.model.mechanism, d, rack.values(p))
    f = rack.static_forces(q, p)[1]
    assert a1[0] * z[2::4][:4] - a2[0] * z[3::4][:4] == pytest.approx(f, rel=1e-9)
    a1, a2 = areas(rack.model.mechanism, d)         # the file's radius without parameters
    assert a1[0, 0] == pytest.approx(0.25 * A1, rel=1e-12)


def test_the_feedforwards_fallback_start_holds_the_changed_radius(rack, monkeypatch):
    """Without a trimmed start (``_trimmed`` refusing), the inverse starts from the static
    balance through the drive's levers at the run's radius: held still, it stays at rest."""
    import importlib
    ff = importlib.import_module("redyn.control.feedforward")

    def refuse(*a):
        raise InputError("no trim")
    monkeypatch.setattr(ff, "_trimmed", refuse)
    q = _q(rack)
    d0 = rack.model.kinematics(q)[0]
    ref = {a: float(x) for a, x in zip(rack.model.actuator_names, d0)}
    res = ff.feedforward(rack.model, ref, np.arange(0, 0.02 + 1e-9, 1e-3), parameters=CHANGED)
    z = res.initial_state()
    assert z[3] == 2e6
    assert np.abs(_accelerations(rack, z, rack.parameter_vector(CHANGED))).max() < 1e-9


def test_levers_of_each_kind(rack, motor):
    """The lever's numbers by kind, symbolic in the parameters as the FMU needs them."""
    import casadi as ca

    mech = rack.model.mechanism
    act = mech.actuators["swing"]
    r = ca.SX.sym("r")
    a1, a2 = levers("swing", act, 0.3, {"swing.pinion_radius": r})
    assert float(ca.substitute(a1, r, 2.0)) == pytest.approx(2 * A1)
    assert levers("boom", mech.actuators["boom"], 2.0) == (
        mech.actuators["boom"].hydraulics.area_cap, mech.actuators["boom"].hydraulics.area_rod)
    m = motor.model.mechanism.actuators["swing"]
    assert levers("swing", m, 0.0)[0] == pytest.approx(m.hydraulics.area_cap, rel=1e-12)
