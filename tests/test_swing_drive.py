"""The swing drive of a slewing base (issue 26, step 3): the hydraulic motor, its gear,
port reliefs and holding brake (hydraulics/swing_motor.py), in the circuit of the model
file, and the built-in slewing excavator's trench-and-swing cycle."""

from __future__ import annotations

import math
from importlib import resources

import casadi as ca
import numpy as np
import pytest
from commands import run_cli
from oracle_spatial import slewing_excavator
from test_modelfile import expect_error, mutate, write

import redyn
from redyn.hydraulics.swing_motor import RELIEF_BAND, RELIEF_GAIN, SwingBrake, SwingMotor
from redyn.plant.system import HydraulicSystem

SLEWING = (resources.files("redyn.models") / "slewing_excavator.toml").read_text()
REF = slewing_excavator().ref["swing"]


def _motor(**kw):
    args = dict(displacement=REF["displacement_per_rev"], gear_ratio=REF["gear_ratio"],
                efficiency=REF["efficiency"], dead_volume_cap=2e-3, dead_volume_rod=2e-3,
                leakage=0.0, bulk_modulus=1e9, relief_setting=25e6)
    args.update(kw)
    return SwingMotor(**args)


def _num(x):
    return float(ca.evalf(ca.SX(x)))


def test_motor_torque_flow_and_stiffness():
    """τ = η i D Δp / 2π: the reference's tau_max at 25 MPa; a motor turning as fast as the
    valve feeds it keeps its pressures (no oil lost); k_h = β a² (1/V_A + 1/V_B)."""
    m = _motor()
    assert _num(m.swallow) == pytest.approx(REF["gear_ratio"] * REF["displacement"], rel=1e-9)
    assert _num(m.pressure_force(25e6, 0.0)) == pytest.approx(REF["tau_max"], rel=1e-9)
    assert _num(_motor(efficiency=0.9).pressure_force(25e6, 0.0)) == pytest.approx(
        0.9 * REF["tau_max"], rel=1e-9)
    a, w = _num(m.swallow), 0.7
    rates = m.pressure_rates(0.0, w, 10e6, 5e6, a * w, -a * w)
    assert [_num(r) for r in rates] == pytest.approx([0.0, 0.0], abs=1e-6)
    # leakage: oil from A to B, as much as the B side gains
    leaky = _motor(leakage=1e-12)
    pa, pb = (_num(r) for r in leaky.pressure_rates(0.0, 0.0, 10e6, 5e6, 0.0, 0.0))
    assert pa == pytest.approx(-1e9 / 2e-3 * 5e-6, rel=1e-12) and pb == pytest.approx(-pa)
    assert _num(m.hydraulic_stiffness(0.0, 1e7, 1e7)) == pytest.approx(1e9 * a**2 * 1e3)


def test_port_reliefs_and_brake():
    m = _motor()
    assert _num(m.relief_flow(24.9e6, 0.0)) == 0.0
    over = 2e6
    assert _num(m.relief_flow(25e6 + over, 0.0)) == pytest.approx(
        RELIEF_GAIN * (over - RELIEF_BAND / 2))
    assert _num(m.relief_flow(0.0, 25e6 + over)) == pytest.approx(
        -RELIEF_GAIN * (over - RELIEF_BAND / 2))
    b = SwingBrake(40e3)
    assert _num(b.torque_on(1.0, 0.0)) == pytest.approx(40e3, rel=1e-6)      # applied
    assert _num(b.torque_on(-1.0, 0.01)) == pytest.approx(-40e3, rel=1e-6)
    assert _num(b.torque_on(1.0, 0.2)) == 0.0                                 # released
    assert _num(b.torque_on(0.0, 0.0)) == 0.0                                 # no torque at rest


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.fixture(scope="module")
def cycle(model):
    return redyn.simulate(model)


def test_blocked_motor_is_a_torsional_spring(model):
    """Valves closed, brake, friction and leakage off: the carriage oscillates on its oil
    columns at ω = √(k_h / M_ψψ), k_h = β a² (1/V_A + 1/V_B) (the front, blocked too, is
    coupled by M_ψθ ~ 1 % of M_ψψ)."""
    sysm = HydraulicSystem(model)
    q0 = model.mechanism.q_reference
    qd0 = np.array([0.03, 0.0, 0.0, 0.0])
    _, _, G_d = model.actuator_space(model.kinematics(q0)[0], np.zeros(4))
    areas = [(a.hydraulics.area_cap, a.hydraulics.area_rod) for a in
             model.mechanism.actuators.values()]
    p_rod = np.full(4, 15e6)
    p_cap = np.array([(g + a2 * pr) / a1 for g, (a1, a2), pr in zip(G_d, areas, p_rod)])
    z0 = sysm.state(q0, qd0, p_cap, p_rod)
    off = {"swing.brake_torque": 0.0, "swing.coulomb_friction": 0.0,
           "swing.viscous_friction": 0.0, "swing.leakage": 0.0}
    r = redyn.simulate(model, inputs={k: 0.0 for k in model.actuator_names}, duration=2.0,
                       z0=z0, parameters=off, output_period=0.002, rtol=1e-8)
    w = r.qdot[:, 0]
    crossings = r.t[1:][(w[:-1] > 0) & (w[1:] <= 0)]
    period = float(np.mean(np.diff(crossings)))
    a = REF["gear_ratio"] * REF["displacement"]
    k = 1.0e9 * a**2 * 2 / 2.0e-3
    M = model.joint_space(q0, np.zeros(4))[0][0, 0]
    assert period == pytest.approx(2 * math.pi * math.sqrt(M / k), rel=0.02)


def test_trench_and_swing_cycle(model, cycle):
    """The default experiment: dig, swing ~90°, dump with the swing held by its brake,
    swing back; pressures within the supply's, every series finite."""
    psi = np.degrees(cycle.q[:, 0])
    assert 80 < psi.max() < 100
    assert abs(psi[-1]) < 5
    dump = (cycle.t > 6.5) & (cycle.t < 8.5)
    assert np.ptp(psi[dump]) < 1.0                    # held while dumping
    assert np.all(np.isfinite(cycle.z))
    assert cycle.p_cap.max() <= 30e6 * 1.001 and cycle.p_rod.max() <= 30e6 * 1.001
    cols = {name: unit for name, unit, _ in cycle.columns()}
    assert cols["d_swing"] == "rad" and cols["force_swing"] == "N m" and cols["d_boom"] == "m"
    theta3 = np.degrees(cycle.q[:, 3])
    assert theta3.max() - theta3.min() > 20           # the bucket curled and dumped


def test_cli_simulate_runs_the_cycle(tmp_path, cycle):
    done = run_cli("simulate", "slewing_excavator", "--out", "out", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "swing" in done.stdout and " rad," in done.stdout
    assert "swing brake: engaged at 0 s, released at 3 s, engaged at 6.6" in done.stdout
    header = (tmp_path / "out" / "simulation.csv").read_text().splitlines()[1]
    assert "d_swing [rad]" in header and "q_psi [rad]" in header


@pytest.mark.parametrize("old,new,field,words", [
    ('gear_ratio = 150.0', 'gear_ratio = -150.0', "actuators.swing.gear_ratio", ("> 0",)),
    ('efficiency = 1.0                # mechanical', 'efficiency = 1.2',
     "actuators.swing.efficiency", ("(0, 1]",)),
    ('dead_volume_cap = "2.0 L"       # lines valve - motor, port A', 'dead_volume_cap = 0.0',
     "actuators.swing.dead_volume_cap", ("> 0",)),
    ('displacement = "120 cm^3"       # per motor revolution\n', '',
     "actuators.swing.displacement", ("missing",)),
    ('brake_torque = "40 kN m"', 'brake_torque = "40 kN"', "actuators.swing.brake_torque",
     ("torque",)),
])
def test_bad_swing_drive(tmp_path, old, new, field, words):
    expect_error(write(tmp_path, mutate(SLEWING, old, new)), field, *words)


def test_closed_loop_tracks_a_swing(model):
    """The built-in PI loop (colleagues' control/) closes on the swing drive too: a swing
    ramp of 0.3 rad/s tracked within 50 mrad, its reference and error in rad."""
    r = redyn.simulate(model, controller="pi", reference={"swing": "0.3*t"}, duration=2.0,
                       control_period=1e-3)
    e = r.tracking()["swing"]
    assert e["max"] < 0.05 and e["rms"] < 0.02
    assert abs(r.q[-1, 0] - 0.6) < 0.05
    cols = {name: unit for name, unit, _ in r.columns()}
    assert cols["d_ref_swing"] == "rad" and cols["error_boom"] == "m"


def test_feedforward_of_a_swing(model):
    """The feedforward inverse of the swing motor: a swing towards +ψ opens the valve
    towards port A (u > 0), finite everywhere; efficiency η ≠ 1 (refused before) needs
    the torque's pressure difference / η (tests/test_feedforward_motor_efficiency.py)."""
    from redyn.control.feedforward import feedforward
    ff = feedforward(model, {"swing": "0.3*t"}, duration=2.0)
    i = list(model.actuator_names).index("swing")
    assert np.all(np.isfinite(ff.u)) and np.median(ff.u[50:, i]) > 0
    lossy = feedforward(model, {"swing": "0.3*t"}, duration=2.0,
                        parameters={"swing.efficiency": 0.9})
    dp, dp_lossy = (np.mean((f.p_cap - f.p_rod)[50:, i]) for f in (ff, lossy))
    assert np.isfinite(lossy.u).all() and dp_lossy == pytest.approx(dp / 0.9, rel=0.02)


def test_tuning_keeps_the_swing_mode_apart(model):
    """The built-in loop's tuning on a slewing machine: the lowest oil-column mode is the
    swing's (1.1 Hz), which sets the swing's crossover only; the cylinders' crossover is a
    tenth of the lowest mode a cylinder leads (before: the swing's for every channel, the
    boom 5 mm behind a 10 mm step after 1.5 s)."""
    from redyn.control.linearize import linearize
    from redyn.control.trim import trim
    from redyn.control.tuning import BANDWIDTH_FRACTION, hydraulic_modes, tune

    sysm = HydraulicSystem(model)
    p = sysm.parameter_vector()
    op = trim(sysm, model.kinematics(model.mechanism.experiment.initial_q)[0])
    modes = hydraulic_modes(linearize(sysm, op.z, op.u, p))
    assert modes[0][1] == "ddot_swing" and len(modes) == 4
    tu = tune(sysm, op.z, op.u, p, 1e-3)
    assert tu.swing[0] == pytest.approx(modes[0][0])
    front = [w for w, s in modes if s != "ddot_swing"]
    assert tu.hydraulic_mode == pytest.approx(min(front)) and tu.mode_state != "ddot_swing"
    crossover = tu.kp * tu.velocity_gain
    i = list(model.actuator_names).index("swing")
    assert crossover[i] == pytest.approx(BANDWIDTH_FRACTION * modes[0][0])
    assert np.allclose(np.delete(crossover, i), BANDWIDTH_FRACTION * min(front))
    assert "swing drive's mode" in tu.describe()


def test_validation_gives_the_swing_in_rad(model, tmp_path):
    """validate on a slewing machine: the swing drive's position and velocity metrics, its
    summary line and its series columns in rad (mrad), the cylinders' in m (mm)."""
    meas, _ = redyn.synthesize(model, seed=2, spool=None, duration=0.4, sample_period=0.01)
    v = redyn.validate(model, meas, settle=0.05, tail=0.05)
    units = {(x.actuator, x.signal): x.unit for x in v.metrics}
    assert units["swing", "position"] == "rad" and units["swing", "velocity"] == "rad/s"
    assert units["boom", "position"] == "m" and units["boom", "velocity"] == "m/s"
    line = next(x for x in v.summary().splitlines() if x.strip().startswith("swing")
                and "position" in x)
    assert "mrad" in line
    header = v.series_to_csv(tmp_path / "s.csv").read_text().splitlines()[0]
    assert "d_model_swing [rad]" in header and "v_rts_swing [rad/s]" in header
    assert "d_model_boom [m]" in header
