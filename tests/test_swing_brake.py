"""The swing brake as a hybrid element (issue 26 point 3; plant/brake.py,
plant/brake_events.py): engaged it locks the swing exactly, its torque the reaction that
holds the carriage against the front's inertial and centrifugal coupling, checked against
an independent computation from the model's joint-space dynamics M q̈ + C q̇ + G = Jᵀ f
with ψ̈ = 0; it slips when that torque exceeds the rated one, is released on command, and
its lock is a plastic impact (the front's momenta kept, ½ ψ̇²/g of kinetic energy lost)."""

from __future__ import annotations

import re
from importlib import resources

import numpy as np
import pytest
from test_modelfile import expect_error, mutate, write

import redyn
from redyn.errors import InputError
from redyn.plant.brake_events import BrakeRun
from redyn.plant.simulate import valve_inputs
from redyn.plant.simulator import Simulator
from redyn.plant.system import HydraulicSystem

SLEWING = (resources.files("redyn.models") / "slewing_excavator.toml").read_text()
#: The swing held (command 0), the front swung hard: boom up, arm in, bucket curl, then
#: reversed: the front's inertia loads the locked swing.
FRONT = {"swing": "0", "boom": "8*(1 - 2*step(t - 0.6))", "arm": "-8*(1 - 2*step(t - 0.5))",
         "bucket": "8*(1 - 2*step(t - 0.4))"}
DURATION, H = 1.0, 0.005


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.fixture(scope="module")
def held(model):
    """The front moving with the swing locked from t = 0 (at rest, command 0)."""
    return redyn.simulate(model, FRONT, duration=DURATION, output_period=H, rtol=1e-9)


def needed_torque(model, r, i=0):
    """λ (N,) N m: the torque on ψ that keeps ψ̈ = 0, and the front's q̈ (N, n − 1), from
    M, C q̇, G of the model and the drives' torques without the brake (pressure force −
    friction), independently of the system's symbolic lock: M_rr q̈_r = rhs_r,
    λ = M_ψr q̈_r − rhs_ψ with rhs = Jᵀ f − C q̇ − G."""
    lam, qdd = [], []
    for k in range(len(r.t)):
        q, qd = r.q[k], r.qdot[k]
        M, Cqd, G = model.joint_space(q, qd)
        J = model.kinematics(q)[1]
        f = r.pressure_force[k] - r.friction[k] + r.end_stop[k]
        rhs = J.T @ f - Cqd - G
        keep = [j for j in range(model.n) if j != i]
        qr = np.linalg.solve(M[np.ix_(keep, keep)], rhs[keep])
        lam.append(M[i, keep] @ qr - rhs[i])
        qdd.append(qr)
    return np.array(lam), np.array(qdd)


def test_locked_swing_holds_exactly(model, held):
    """Engaged at rest, the swing stays put to the last bit while the front swings; the
    brake's torque is the independent λ, large (the coupling loads the swing) and within
    the rated 40 kN m; the front's accelerations are those of the locked machine."""
    r = held
    assert r.brake["state"].tolist() == [1] * len(r.t)          # engaged throughout
    assert [e[1] for e in r.brake["events"]] == ["engaged"] and r.brake["events"][0][0] == 0
    assert np.all(r.q[:, 0] == r.q[0, 0]) and np.all(r.qdot[:, 0] == 0.0)
    assert np.all(r.z[:, 0] == r.z[0, 0])
    lam, qdd = needed_torque(model, r)
    assert np.abs(lam).max() > 2e3                                # the front loads it
    assert np.abs(r.brake["torque"]).max() < 40e3
    assert np.allclose(r.brake["torque"], lam, rtol=1e-7, atol=1e-6 * np.abs(lam).max())
    assert np.allclose(r.brake["needed"], lam, rtol=1e-7, atol=1e-6 * np.abs(lam).max())
    assert np.allclose(r.qddot[:, 1:], qdd, rtol=1e-7, atol=1e-7 * np.abs(qdd).max())
    assert np.ptp(np.degrees(r.q[:, 1:]), axis=0).min() > 1.0   # the front did move


def test_slips_above_its_holding_torque(model, held):
    """Rated below the needed torque, the brake slips the moment the independent λ of
    the locked run crosses it, and the swing then turns."""
    lam, _ = needed_torque(model, held)
    rated = 0.5 * np.abs(lam).max()
    r = redyn.simulate(model, FRONT, duration=DURATION, output_period=H, rtol=1e-9,
                       parameters={"swing.brake_torque": rated})
    states = [e[1] for e in r.brake["events"]]
    assert states[:2] == ["engaged", "slipping"], r.brake["events"]
    t_slip = r.brake["events"][1][0]
    k = int(np.argmax(np.abs(lam) > rated))                     # crossing in the locked run
    a = (rated - abs(lam[k - 1])) / (abs(lam[k]) - abs(lam[k - 1]))
    assert t_slip == pytest.approx(held.t[k - 1] + a * H, abs=0.05 * H)
    before = r.t < t_slip
    assert np.all(r.q[before, 0] == r.q[0, 0])
    assert np.all(r.q[before] == held.q[before])                # the same run until then
    # then it turns, held by the oil in the motor's closed ports, the brake sliding at
    # most at its rated torque
    assert np.abs(r.qdot[~before, 0]).max() > 1e-6 and r.q[-1, 0] != r.q[0, 0]
    slipping = r.brake["state"] == 2
    assert slipping.any() and np.abs(r.brake["torque"][slipping]).max() <= rated * (1 + 1e-9)


def test_released_on_command(model):
    """A swing command ramping out of the release threshold (5 % of the spool: 0.5 V at
    a valve gain of 0.1/V) releases the brake at t = 0.1 s, and the swing turns."""
    r = redyn.simulate(model, {"swing": "5*t"}, duration=0.6, output_period=0.01)
    (t0, s0, _), (t1, s1, why) = r.brake["events"][:2]
    assert (t0, s0, s1) == (0.0, "engaged", "released") and "command" in why
    assert t1 == pytest.approx(0.1, abs=1e-6)
    assert np.all(r.q[r.t < t1, 0] == r.q[0, 0]) and r.q[-1, 0] > r.q[0, 0] + 1e-3
    assert r.brake["state"][r.t > t1 + 0.01].tolist() == [0] * int(np.sum(r.t > t1 + 0.01))
    cols = {name: unit for name, unit, _ in r.columns()}
    assert cols["brake_state_swing"] == "-" and cols["brake_torque_swing"] == "N m"


def test_lock_is_a_plastic_impact(model):
    """The lock's velocity jump (brake_impulse, applied by brake_events): ψ̇ to 0, the
    front's generalized momenta M_r· q̇ unchanged, kinetic energy lost ½ ψ̇²/g — checked
    with the model's M(q) and, in joint coordinates, the same jump."""
    for coordinates in ("actuator", "joint"):
        sim = Simulator(HydraulicSystem(model, coordinates), valve_inputs(model, {}),
                        1e-8, None)
        s, p = sim.system, sim.system.parameter_vector()
        q, qd = model.mechanism.q_reference, np.array([0.002, 0.3, -0.2, 0.25])
        z = s.state(q, qd, 12e6, 10e6)
        run = BrakeRun(sim, p)
        sig = run.signals(0.0, z / sim.scale, False)
        after = run.apply(0.0, z / sim.scale, sig, 0, "engaged: test") * sim.scale
        q2, qd2 = s.model.from_actuator(after[0:16:4], after[1:16:4]) if \
            coordinates == "actuator" else (after[:4], after[4:8])
        assert np.allclose(q2, q, atol=1e-12) and qd2[0] == pytest.approx(0, abs=1e-15)
        M = model.joint_space(q, qd)[0]
        assert np.allclose((M @ qd2)[1:], (M @ qd)[1:], rtol=1e-9, atol=1e-9)
        lost = 0.5 * qd @ M @ qd - 0.5 * qd2 @ M @ qd2
        g = np.linalg.inv(M)[0, 0]                         # g = e_ψᵀ M⁻¹ e_ψ
        assert sig["gain"][0] == pytest.approx(g, rel=1e-9)
        assert lost == pytest.approx(0.5 * qd[0] ** 2 / g, rel=1e-9) and lost > 0


def test_cycle_engages_while_the_swing_rests(model):
    """The built-in trench-and-swing cycle: engaged at the start, released at each swing
    command (3 s, 9 s), engaged again once the reliefs and the sliding brake have stopped
    the carriage; the carriage does not move while engaged (the smooth brake of before let
    it creep 0.4 mrad while dumping)."""
    r = redyn.simulate(model)
    ev = r.brake["events"]
    assert [e[1] for e in ev] == ["engaged", "released", "engaged", "released", "engaged"]
    assert [e[0] for e in ev][:2] == [0.0, pytest.approx(3.0, abs=1e-6)]
    assert ev[3][0] == pytest.approx(9.0, abs=1e-6) and 5 < ev[2][0] < 8.5 < 11 < ev[4][0]
    for a, b in ((ev[2][0], ev[3][0]), (ev[4][0], r.t[-1] + 1)):
        on = (r.t > a) & (r.t < b)
        assert np.all(r.brake["state"][on] == 1) and np.ptp(r.q[on, 0]) == 0.0
    assert np.all(np.isfinite(r.brake["torque"])) and np.abs(r.brake["needed"]).max() > 0


def test_unchanged_where_it_never_engages(model):
    """A swing commanded throughout (never within the release threshold): no switch, and
    the run is the plain integration of the released system (the model of before)."""
    inputs = {"swing": "8", "boom": "6", "arm": "5", "bucket": "-4"}
    r = redyn.simulate(model, inputs, duration=0.5, output_period=0.01, rtol=1e-10)
    assert r.brake["events"] == () and set(r.brake["state"]) == {0}
    sim = Simulator(HydraulicSystem(model), valve_inputs(model, inputs), 1e-10, None)
    X = sim.step(r.z[0] / sim.scale, sim.system.parameter_vector(), 0.0, r.t) * sim.scale
    assert np.allclose(X, r.z[1:], rtol=1e-7, atol=1e-9 * np.abs(r.z).max(axis=0))


@pytest.mark.parametrize("old,new,field,words", [
    ('brake_torque = "40 kN m"        # holding brake',
     'brake_torque = "40 kN m"\nbrake_release = 1.5', "actuators.swing.brake_release",
     ("(0, 1]",)),
    ('brake_torque = "40 kN m"        # holding brake',
     'brake_torque = "40 kN m"\nbrake_engage_speed = "-1 deg/s"',
     "actuators.swing.brake_engage_speed", ("> 0",)),
    ('brake_torque = "40 kN m"        # holding brake', 'brake_release = 0.1',
     "actuators.swing.brake_release", ("needs brake_torque",)),
])
def test_bad_brake_fields(tmp_path, old, new, field, words):
    expect_error(write(tmp_path, mutate(SLEWING, old, new)), field, *words)


def test_brake_fields_and_state_parameter(tmp_path, model):
    """The fields in the file's units reach the parameters; the brake's state parameter
    takes 0 or 1 only."""
    m = redyn.load_model(str(write(tmp_path, mutate(
        SLEWING, 'brake_torque = "40 kN m"        # holding brake',
        'brake_torque = "40 kN m"\nbrake_release = 0.08\nbrake_engage_speed = "0.5 deg/s"'))))
    par = HydraulicSystem(m).nominal
    assert par["swing.brake_release"] == 0.08
    assert par["swing.brake_engage_speed"] == pytest.approx(np.radians(0.5))
    with pytest.raises(InputError, match="brake_locked.*0 \\(released\\) or 1"):
        redyn.simulate(model, duration=0.1, parameters={"swing.brake_locked": 0.5})


def test_a_given_state_holds_for_the_run(model):
    """parameters={"swing.brake_locked": ...} fixes the brake's state (as in the FMU,
    which does not switch it): 1 locks the swing even when commanded, 0 is the released
    or sliding brake throughout (the model of before), with no switch either way."""
    inputs = {"swing": "8", "boom": "6"}
    locked = redyn.simulate(model, inputs, duration=0.3, parameters={"swing.brake_locked": 1})
    assert locked.brake == {} and np.all(locked.q[:, 0] == locked.q[0, 0])
    free = redyn.simulate(model, {"swing": "0", "boom": "6"}, duration=0.3,
                          parameters={"swing.brake_locked": 0})
    assert free.brake == {} and free.q[-1, 0] != free.q[0, 0]     # the sliding brake creeps


def test_closed_loop_switches_the_brake(model):
    """The built-in PI loop on the slewing excavator (control/brake_loop.py): the brake
    engages once the swing's command falls inside the threshold with the swing at rest,
    is released when the ramp of the reference pulls the command out, both at control
    samples; the swing is locked in between."""
    d0 = model.kinematics(model.mechanism.experiment.initial_q)[0]
    ref = {"swing": "0.3*(t - 0.5)*step(t - 0.5)", "boom": f"{d0[1]} + 0.05*t",
           "arm": f"{d0[2]}", "bucket": f"{d0[3]}"}
    T = 1e-3
    r = redyn.simulate(model, controller="pi", reference=ref, duration=1.2, control_period=T,
                       output_period=T)
    ev = r.brake["events"]
    assert [e[1] for e in ev][:2] == ["engaged", "released"], ev
    for t, _, _ in ev:
        assert abs(t / T - round(t / T)) < 1e-6
    on = (r.t >= ev[0][0]) & (r.t < ev[1][0])
    assert on.sum() > 3 and np.all(r.brake["state"][on] == 1)
    assert np.all(r.q[on, 0] == r.q[on, 0][0]) and np.all(r.qdot[on, 0] == 0)
    assert np.abs(r.brake["torque"][on]).max() > 0
    assert r.q[-1, 0] > r.q[on, 0][0] + 1e-3                      # released, it follows
    # the swing's tuning bound in its own units (it was printed as V/m at mm/s)
    assert re.search(r"swing [\d.e+-]+ V/rad at [+-][\d.]+ mrad/s", r.stats["tuning"])


def test_python_controller_loop_switches_the_brake(model):
    """A Python controller (closed_loop._python_loop, brake_loop.held_switch): the swing's
    command 0 holds it engaged from the start, exactly, while the boom moves; a command of
    3 V from 0.2 s releases it at the first control sample after."""
    def law(t, y):
        return np.array([3.0 if t >= 0.2 else 0.0, 5.0, 0.0, 0.0])
    r = redyn.simulate(model, controller=law, duration=0.4, control_period=1e-3,
                       output_period=1e-3)
    ev = r.brake["events"]
    assert [(round(t, 9), s) for t, s, _ in ev] == [(0.0, "engaged"), (0.201, "released")]
    on = r.t <= 0.2
    assert np.all(r.q[on, 0] == r.q[0, 0]) and np.ptp(r.q[on, 1]) > 1e-4
    assert r.q[-1, 0] != r.q[0, 0]


def test_locked_power_balance(model, held):
    """While engaged, the brake does no work: the front's kinetic energy changes by the
    work of the drives and gravity, ΔT = ∫ q̇ᵀ (Jᵀ f − G) dt (the power identity
    q̇ᵀ(Ṁ/2 − C) q̇ = 0), with f the drives' torques and forces with or without the
    brake's reaction alike (ψ̇ = 0), from the model's M, G and J."""
    r = held
    T, P, P_free = [], [], []
    for k in range(len(r.t)):
        q, qd = r.q[k], r.qdot[k]
        M, _, G = model.joint_space(q, qd)
        J = model.kinematics(q)[1]
        T.append(0.5 * qd @ M @ qd)
        P.append(qd @ (J.T @ r.force[k] - G))
        free = r.force[k].copy()
        free[0] -= r.brake["torque"][k]
        P_free.append(qd @ (J.T @ free - G))
    T, P = np.array(T), np.array(P)
    assert np.array_equal(P, np.array(P_free))
    dt = np.diff(r.t)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (P[1:] + P[:-1]) * dt)])
    scale = np.cumsum(np.r_[0.0, 0.5 * np.abs(P[1:] + P[:-1]) * dt])[-1]
    assert np.abs(T - T[0] - work).max() < 2e-3 * scale and T.max() > 0
