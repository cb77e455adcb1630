"""Operating points on every machine and circuit (issue 22 point 2): trim at rest and at a
tiny velocity, checked against the right-hand side and against the integrator (the point
held open loop stays put), and the underactuated luffing boom in joint coordinates with
its sway mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.control import linearize, trim
from redyn.errors import InputError
from redyn.plant import reuse
from redyn.plant.initial_state import initial_state
from redyn.plant.system import HydraulicSystem

DATA = Path(__file__).parent / "data"
MACHINES = ["forging_manipulator", "excavator", "excavator_arm", "wheel_loader",
            str(DATA / "crane_circuit.toml")]


@pytest.fixture(scope="module", params=MACHINES, ids=lambda s: Path(s).stem)
def machine(request):
    model = redyn.load_model(request.param)
    system = HydraulicSystem(model)
    z = initial_state(system).z
    return model, system, z[0:4 * model.n_act:4]


def _rates(system, op):
    """ż at the point from the system's own right-hand side (not trim's residual)."""
    zd = np.array(system.rhs(0, op.z, op.u, system.parameter_vector())).ravel()
    names = system.state_names()
    pressure = [k for k, n in enumerate(names) if n.startswith(("p_cap", "p_rod", "p_supply"))]
    accel = [k for k, n in enumerate(names) if n.startswith("ddot")]
    spool = [k for k, n in enumerate(names) if n.startswith(("x_v", "v_v"))]
    return (np.abs(zd[pressure]).max(), np.abs(zd[accel]).max(),
            np.abs(zd[spool]).max() if spool else 0.0)


@pytest.mark.parametrize("speed", [0.0, 1e-7, 2e-10])
def test_trim_at_rest_and_tiny_velocity_on_every_machine(machine, speed):
    """Fails on the old trim: at rest on excavator_arm and crane_circuit (no progress, or
    4/3 valves and spools refused), at 1e-7 m/s of a pulling cylinder."""
    model, system, d = machine
    for i in range(model.n_act):
        ddot = np.zeros(model.n_act)
        ddot[i] = speed
        op = trim(system, d, ddot)
        dp, acc, spool = _rates(system, op)
        assert dp < 1.0 and acc < 1e-7 and spool < 1e-6       # Pa/s, m/s², 1/s
        m = model.n_act
        assert np.allclose(op.z[0:4 * m:4], d) and np.allclose(op.z[1:4 * m:4], ddot)
        if speed:
            break


def test_trimmed_point_held_open_loop_stays_put(machine):
    """The independent check: the integrator (the closed loop's BDF with the inputs held),
    started at the trimmed rest point, leaves the lengths within a micrometre over 0.3 s."""
    model, system, d = machine
    op = trim(system, d)
    plant = reuse.plant(model)
    t = np.linspace(0.0, 0.3, 31)
    P = np.tile(np.r_[system.parameter_vector(), op.u], (len(t) - 1, 1))
    x = plant.bdf(plant.held_ode).solve_held(op.z / plant.scale, P, t, 1e-8, 1e-8).x
    z = x * plant.scale
    assert np.abs(z[:, 0:4 * model.n_act:4] - d).max() < 1e-6


def test_forging_manipulator_tiny_horizontal_velocity():
    """The issue's case: ḋ = [0, 1e-7] raised "no operating point" (an independent solve
    finds u ≈ [1.5176, −1.00406])."""
    model = redyn.load_model("forging_manipulator")
    system = HydraulicSystem(model)
    op = trim(system, [1.3021, 1.4824], ddot=[0, 1e-7])
    assert op.u == pytest.approx([1.5176, -1.00406], abs=2e-4)
    assert op.max_pressure_rate < 1.0


def test_trim_refusal_lists_every_cylinder_in_the_way():
    model = redyn.load_model("excavator")
    system = HydraulicSystem(model)
    d = initial_state(system).z[0::4][:3]
    p = system.parameter_vector({"supply_pressure": 2e6})
    with pytest.raises(InputError) as err:
        trim(system, d, p=p)
    assert "'boom'" in str(err.value) and "'bucket'" in str(err.value)


@pytest.fixture(scope="module")
def luffing():
    model = redyn.load_model("luffing_boom")
    return model, HydraulicSystem(model)


def test_underactuated_trim_and_sway_mode(luffing):
    """The luffing boom (2 coordinates, 1 cylinder) in joint space: trim at rest finds the
    hanging angle itself; the linearization there has the pendulum's sway, a lightly damped
    mode dominated by θ2 near the simple pendulum's √(g/L_eff)."""
    model, system = luffing
    z0 = initial_state(system).z
    d = np.asarray(system.output_function(0, z0, [0.0], system.parameter_vector())[0]).ravel()
    op = trim(system, d, q_guess=np.radians([20.0, -80.0]))
    assert np.degrees(op.z[1]) == pytest.approx(-90.0, abs=1e-6)     # hangs straight down
    assert op.max_acceleration < 1e-8 and op.max_pressure_rate < 1.0
    with pytest.raises(InputError, match="rest only"):
        trim(system, d, [0.01])
    lin = linearize(system, op.z, op.u)
    sway = [md for md in lin.modes() if md.oscillatory and md.dominant_state.startswith("theta2")]
    assert len(sway) == 1
    # the pendulum: 40 kg rope (com 0.75 m, I 7.5) and a 1000 kg load at 1.5 m (I 20)
    m_l, I_T = 40 * 0.75 + 1000 * 1.5, 7.5 + 40 * 0.75 ** 2 + 20 + 1000 * 1.5 ** 2
    w = np.sqrt(9.81 * m_l / I_T)
    assert sway[0].natural_frequency == pytest.approx(w, rel=0.1)
    assert sway[0].damping < 0.2


def _servo_crane(tmp_path):
    """tests/data/crane_circuit.toml with the lift on a servo valve and a second-order
    spool (as tests/test_valve_kinds.py writes it)."""
    text = (DATA / "crane_circuit.toml").read_text()
    start = text.index("[actuators.lift.valve]\n") + len("[actuators.lift.valve]\n")
    text = (text[:start] + 'kind = "servo"\nvalve_gain = 0.1\nrated_flow = "40 L/min"\n'
            'rated_pressure_drop = "70 bar"\nspool = "second_order"\n'
            'spool_bandwidth = "30 Hz"\nspool_damping = 0.8\n\n'
            + text[text.index("[actuators.jib]"):])
    path = tmp_path / "servo.toml"
    path.write_text(text)
    return redyn.load_model(path)


@pytest.mark.parametrize("circuit", ["pump_relief", "load_sensing", "servo_second_order"])
def test_trim_and_closed_loop_on_other_circuits(tmp_path, circuit):
    """Supplies whose pressure is a state (pump with relief valve, load sensing) and a servo
    valve with a second-order spool: trim at rest (the supply pressure and the spool
    states among the unknowns; the old trim refused all three), ż = 0 from the right-hand
    side, and the tuned PI holds the machine there."""
    from test_supply import LS, PUMP, crane_with

    model = (_servo_crane(tmp_path) if circuit == "servo_second_order" else
             crane_with(tmp_path, PUMP if circuit == "pump_relief" else LS, circuit,
                        compensated=circuit == "load_sensing"))
    system = HydraulicSystem(model)
    d = initial_state(system).z[0:4 * model.n_act:4]
    op = trim(system, d)
    dp, acc, spool = _rates(system, op)
    assert dp < 1.0 and acc < 1e-7 and spool < 1e-6
    names = system.state_names()
    if circuit != "servo_second_order":
        assert names[-1] == "p_supply" and 0 < op.z[-1] <= system._supply(None).highest_pressure()
    r = redyn.simulate(model, controller="pi", control_period=1e-3, duration=0.5, z0=op.z)
    assert r.stats["initial_state"] == "the given state z0"
    assert np.abs(r.error).max() < 1e-5 and np.abs(r.u[-1] - op.u).max() < 0.05
