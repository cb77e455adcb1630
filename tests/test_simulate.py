"""Simulation of the electro-hydraulic machine (simulate.simulate, Simulator,
SimulationResult).

Independent references: the canonical [check] values of
tests/data/reference_forging_manipulator.toml; oil volume balance of each chamber written
out by hand from the result's series; the natural frequencies of the blocked cylinders
from numpy's eigenvalues of D_d^-1 (K_h + dG_d/dd), with K_h = diag(beta_e (A1^2/V1 +
A2^2/V2)); the joint-coordinate formulation (eq. 12) against the actuator-coordinate one
(eq. 15).

Compilation: each distinct input set compiles once (~3.5 s, cached in $REDYN_CACHE); the
simulators are module fixtures. Input sets used here: the paper's experiment (actuator
and joint coordinates), u = 0, and one end-stop drive.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from redyn import ExpressionError, InputError, SimulationError
from redyn.plant.inputs import ExpressionInput, TableInput, parse_input
from redyn.plant.result import UNITS
from redyn.plant.simulate import simulate
from redyn.plant.simulator import Simulator
from redyn.plant.system import HydraulicSystem

HERE = Path(__file__).resolve().parent
REF = tomllib.loads((HERE / "data" / "reference_forging_manipulator.toml").read_text())
CHECK = REF["check"]
ACT = REF["actuators"]
HYD = REF["hydraulics"]
P_S, P_T = HYD["supply_pressure"], HYD["tank_pressure"]
NAMES = ("lift", "horizontal")
ZERO = {"lift": "0", "horizontal": "0"}
# horizontal retracts into its end stop first, then the lift extends into its end stop
END_STOP = {"lift": "10*step(t-4)", "horizontal": "-10*step(t-0.2)"}
BLOCKED = {f"{a}.{k}": 0.0 for a in NAMES
           for k in ("leakage", "coulomb_friction", "viscous_friction")}


def make_simulator(model, inputs, coordinates=None, rtol=1e-6, atol=None, max_steps=200000,
                   method=None):
    system = HydraulicSystem(model, coordinates)
    return Simulator(system, [ExpressionInput.parse(inputs[a]) for a in model.actuator_names],
                     rtol, atol, True, max_steps, method)


def volumes(name, d):
    a = ACT[name]
    x = d - a["s_min"]
    return (a["dead_volume_cap"] + a["area_cap"] * x,
            a["dead_volume_rod"] + a["area_rod"] * (a["stroke"] - x))


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def experiment(forging):
    """The paper's 12 s validation run, all defaults."""
    return simulate(forging)


@pytest.fixture(scope="module")
def exp_sim(forging):
    return make_simulator(forging, forging.mechanism.experiment.inputs)


@pytest.fixture(scope="module")
def zero_sim(forging):
    """Both valves at 0 V, tight tolerances (for the natural frequencies)."""
    return make_simulator(forging, ZERO, rtol=1e-9, atol=1e-11)


@pytest.fixture(scope="module")
def end_stop_sim(forging):
    return make_simulator(forging, END_STOP)


@pytest.fixture(scope="module")
def end_stop_run(forging, end_stop_sim):
    return simulate(forging, duration=12.0, simulator=end_stop_sim)


# -------------------------------------------------------------- 1. the paper's experiment
def test_experiment_stays_inside_strokes_and_pressures(experiment):
    r = experiment
    assert r.status == "ok" and r.actuators == NAMES
    assert r.t[0] == 0 and r.t[-1] == pytest.approx(12.0) and len(r.t) == 1201
    for i, a in enumerate(NAMES):
        lo, hi = ACT[a]["s_min"], ACT[a]["s_min"] + ACT[a]["stroke"]
        assert lo < r.d[:, i].min() and r.d[:, i].max() < hi + 1e-12, a
        for series in (r.p_cap[:, i], r.p_rod[:, i]):
            assert P_T < series.min() and series.max() < P_S, a
        assert np.all(r.end_stop[:, i] == 0)
        assert r.d[-1, i] < r.d[0, i] - 0.05        # both inputs negative: both retract
    for key in ("d", "ddot", "p_cap", "p_rod", "q_a", "q_b", "force", "q", "z"):
        assert np.isfinite(getattr(r, key)).all(), key
    np.testing.assert_allclose(r.u[:, 0], -(0.5 * np.sin(np.pi * r.t / 3) + 3.8), atol=1e-14)
    np.testing.assert_allclose(r.u[:, 1], -(0.35 * np.sin(np.pi * r.t / 3) + 2.3), atol=1e-14)


def test_experiment_initial_state_is_the_reference_equilibrium(experiment, forging):
    r = experiment
    np.testing.assert_allclose(r.p_cap[0], CHECK["initial_cap_pressure"], rtol=0, atol=0.01)
    np.testing.assert_array_equal(r.p_rod[0], [2.0e6, 2.0e6])
    np.testing.assert_allclose(r.d[0], CHECK["d"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.q[0], np.radians([-10.0, -80.0]), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r.ddot[0], [0, 0])
    # at rest: with u = 0 (valve closed) the mechanics does not accelerate
    s = HydraulicSystem(forging)
    zd = np.array(s.rhs(0.0, r.z[0], [0.0, 0.0], s.parameter_vector())).ravel()
    np.testing.assert_allclose(zd[[0, 1, 4, 5]], 0, atol=1e-9)
    for i, a in enumerate(NAMES):                            # pressures: leakage only
        v1, v2 = volumes(a, r.d[0, i])
        leak = ACT[a]["leakage"] * (r.p_cap[0, i] - r.p_rod[0, i])
        beta = HYD["bulk_modulus"]
        np.testing.assert_allclose(zd[[4 * i + 2, 4 * i + 3]], [-beta * leak / v1,
                                                                 beta * leak / v2], rtol=1e-9)
    # the pressure force holds gravity: A1 P1 - A2 P2 = G_d
    np.testing.assert_allclose(r.pressure_force[0], CHECK["G_actuator"], rtol=1e-8, atol=1e-6)


def test_tighter_tolerance_changes_positions_below_a_micrometre(experiment, forging):
    tight = simulate(forging, rtol=1e-7)
    assert tight.status == "ok"
    np.testing.assert_array_equal(tight.t, experiment.t)
    assert np.abs(tight.d - experiment.d).max() < 1e-6
    assert np.abs(tight.p_cap - experiment.p_cap).max() < 1e-4 * P_S


def test_joint_and_actuator_coordinates_agree(experiment, forging):
    joint = simulate(forging, coordinates="joint")
    assert joint.state_names[:4] == ("theta1", "theta2", "theta1_dot", "theta2_dot")
    assert experiment.state_names[0] == "d_lift"
    assert np.abs(joint.d - experiment.d).max() < 1e-6
    assert np.abs(joint.q - experiment.q).max() < 1e-6
    assert np.abs(joint.ddot - experiment.ddot).max() < 1e-4
    for key in ("p_cap", "p_rod"):
        assert np.abs(getattr(joint, key) - getattr(experiment, key)).max() < 1e-4 * P_S


def test_native_bdf_and_cvodes_agree(experiment, forging):
    """The default integrator (redyn's BDF in C) and CVODES, both at rtol 1e-6, and both
    against CVODES at rtol 1e-9: errors of the same size, well below a micrometre."""
    assert experiment.stats["method"] == "bdf"
    runs = {}
    for method, rtol in (("cvodes", 1e-6), ("cvodes", 1e-9)):
        sim = make_simulator(forging, forging.mechanism.experiment.inputs, rtol=rtol,
                             method=method)
        runs[method, rtol] = simulate(forging, simulator=sim)
        assert runs[method, rtol].stats["method"] == method
    ref = runs["cvodes", 1e-9]
    err_bdf = np.abs(experiment.d - ref.d).max()
    err_cvodes = np.abs(runs["cvodes", 1e-6].d - ref.d).max()
    assert err_bdf < 1e-6 and err_cvodes < 1e-6
    assert err_bdf < 5 * err_cvodes
    assert np.abs(experiment.p_cap - ref.p_cap).max() < 1e-4 * P_S


def test_cvodes_takes_over_where_the_bdf_fails(forging, experiment, monkeypatch):
    """A BDF that gives up at t = 5.005 s (stood in for by cutting its real solution
    there): CVODES continues from its last output, the run completes like a CVODES run,
    and the result says so in its stats and warnings."""
    sim = make_simulator(forging, forging.mechanism.experiment.inputs)
    real = sim.bdf.solve

    def gives_up(x0, p, t_out, **kw):
        sol = real(x0, p, t_out, **kw)
        k = int(np.searchsorted(t_out, 5.0, side="right"))
        stats = dict(sol.stats, t=5.005)
        return type(sol)(sol.x[:k], "too many steps", stats)
    monkeypatch.setattr(sim.bdf, "solve", gives_up)
    r = simulate(forging, simulator=sim)
    assert r.status == "ok" and len(r.t) == len(experiment.t)
    assert r.stats["fallbacks"] == ((5.005, "too many steps", pytest.approx(5.0)),)
    assert np.array_equal(r.z[:501], experiment.z[:501])            # the BDF's part
    assert np.abs(r.d - experiment.d).max() < 1e-6
    assert any("redyn's BDF integrator failed after t = 5.005 s (too many steps); CVODES "
               "continued from t = 5 s" in w for w in r.warnings)
    assert experiment.stats["fallbacks"] == ()


def test_a_failing_compiler_falls_back_to_cvodes(forging, monkeypatch, tmp_path):
    """A compiler that exists but fails: the default becomes CVODES on CasADi's virtual
    machine (with one warning for the compiler, not one per library); asking for the BDF
    explicitly is a clear error."""
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path))        # nothing cached to fall back on
    system = HydraulicSystem(forging)
    inputs = [ExpressionInput.parse("0")] * 2
    with pytest.warns(RuntimeWarning, match="compiling"):
        sim = Simulator(system, inputs, 1e-6, None)
    assert sim.method == "cvodes" and sim.bdf is None
    assert simulate(forging, duration=0.05, simulator=sim).status == "ok"
    with pytest.raises(InputError, match="working C compiler"):    # (warned once, above)
        Simulator(system, inputs, 1e-6, None, method="bdf")


def test_simulator_methods_are_checked(forging):
    system = HydraulicSystem(forging)
    inputs = [ExpressionInput.parse("0")] * 2
    with pytest.raises(InputError, match="method must be one of bdf, cvodes"):
        Simulator(system, inputs, 1e-6, None, method="rk4")
    with pytest.raises(InputError, match="needs compile=True"):
        Simulator(system, inputs, 1e-6, None, compile=False, method="bdf")
    assert Simulator(system, inputs, 1e-6, None, compile=False).method == "cvodes"


# ------------------------------------------------------------------ 2. oil volume balance
def test_oil_volume_balance(forging, exp_sim):
    """Per chamber: V dP/beta = (q_in - A ddot -+ C_t (P1 - P2)) dt, pointwise from the rhs and
    integrated over the run (trapezoid rule on a 2 ms grid)."""
    r = simulate(forging, output_period=2e-3, simulator=exp_sim)
    s = exp_sim.system
    p = s.parameter_vector()
    N = len(r.t)
    zdot = np.array(s.rhs.map(N)(r.t[None, :], r.z.T, r.u.T, np.repeat(p[:, None], N, 1))).T
    beta = HYD["bulk_modulus"]
    for i, a in enumerate(NAMES):
        A1, A2, ct = ACT[a]["area_cap"], ACT[a]["area_rod"], ACT[a]["leakage"]
        v1, v2 = volumes(a, r.d[:, i])
        p1, p2 = r.p_cap[:, i], r.p_rod[:, i]
        leak = ct * (p1 - p2)
        dd = r.d[-1, i] - r.d[0, i]
        # pointwise, eq. 30 (pressures far above the cavitation band)
        pd1, pd2 = zdot[:, 4 * i + 2], zdot[:, 4 * i + 3]
        net1 = r.q_a[:, i] - A1 * r.ddot[:, i] - leak
        net2 = r.q_b[:, i] + A2 * r.ddot[:, i] + leak
        np.testing.assert_allclose(v1 * pd1 / beta, net1, rtol=1e-10,
                                   atol=1e-12 * np.abs(r.q_a[:, i]).max())
        np.testing.assert_allclose(v2 * pd2 / beta, net2, rtol=1e-10,
                                   atol=1e-12 * np.abs(r.q_b[:, i]).max())
        # integrated: oil in minus swept volume = oil compressed
        compressed = np.trapezoid(np.abs(v1 * pd1 / beta), r.t)   # scale of the balance
        assert compressed > 1e-6                                   # m^3, not trivially zero
        in1 = np.trapezoid(r.q_a[:, i] - leak, r.t) - A1 * dd
        in2 = np.trapezoid(r.q_b[:, i] + leak, r.t) + A2 * dd
        assert in1 == pytest.approx(np.trapezoid(v1, p1) / beta, abs=1e-4 * compressed), a
        assert in2 == pytest.approx(np.trapezoid(v2, p2) / beta, abs=1e-4 * compressed), a
        # and the swept volume is a real part of it: without it the balance fails
        assert abs(A1 * dd) > 100 * 1e-4 * compressed


# --------------------------------------------------------- 3. blocked-cylinder frequencies
def _modal_prediction(model, d, parameters):
    """(f (2,) Hz with gravity stiffness, f without it (2,), modes (2, 2), S = K + G')."""
    pars = dict(zip(HydraulicSystem(model).parameter_names,
                    HydraulicSystem(model).parameter_vector(parameters)))
    beta = pars["bulk_modulus"]
    k = []
    for i, a in enumerate(NAMES):
        v1, v2 = volumes(a, d[i])
        k.append(beta * (ACT[a]["area_cap"] ** 2 / v1 + ACT[a]["area_rod"] ** 2 / v2))
    K = np.diag(k)
    D, _, _ = model.actuator_space(d, [0.0, 0.0])
    h = 1e-6
    Gp = np.column_stack([(model.actuator_space(d + h * e, [0, 0])[2]
                           - model.actuator_space(d - h * e, [0, 0])[2]) / (2 * h)
                          for e in np.eye(2)])
    S = K + Gp
    w2, modes = np.linalg.eig(np.linalg.solve(D, S))
    w2_plain = np.linalg.eigvals(np.linalg.solve(D, K))
    order = np.argsort(w2)
    return (np.sqrt(w2[order]) / (2 * np.pi), np.sort(np.sqrt(w2_plain)) / (2 * np.pi),
            modes[:, order], S)


@pytest.mark.parametrize("mode", [0, 1])
def test_blocked_cylinder_natural_frequency(forging, zero_sim, mode):
    s = zero_sim.system
    p = s.parameter_vector(BLOCKED)
    z_eq = s.equilibrium(np.radians([-10.0, -80.0]), 2.0e6, p)
    d_eq = z_eq[[0, 4]]
    f_pred, f_plain, modes, S = _modal_prediction(forging, d_eq, BLOCKED)
    # gravity stiffness is small: it moves the frequencies by well under 1 %
    np.testing.assert_allclose(f_pred, f_plain, rtol=1e-2)
    assert 3.0 < f_pred[0] < f_pred[1] < 40.0
    # a pressure step on the cap sides whose static response is the chosen mode shape
    v = modes[:, mode] / np.abs(modes[:, mode]).max()
    amp = 5e-5                                                # m
    df = S @ v * amp
    z0 = z_eq.copy()
    z0[[2, 6]] += df / np.array([ACT[a]["area_cap"] for a in NAMES])
    r = simulate(forging, duration=1.0, output_period=2e-4, z0=z0, parameters=BLOCKED,
                 simulator=zero_sim)
    assert np.all(r.q_a == 0) and np.all(r.q_b == 0)          # valve closed: no flow at all
    i = int(np.argmax(np.abs(v)))
    x = r.d[:, i] - d_eq[i] - amp * v[i]                      # about the shifted equilibrium
    assert np.abs(x).max() == pytest.approx(amp * abs(v[i]), rel=0.02)   # undamped
    # modal coordinates: only the chosen mode oscillates
    W = modes / np.abs(modes).max(axis=0)
    eta = np.linalg.solve(W, (r.d - d_eq - amp * v).T)
    assert np.abs(eta[mode]).max() == pytest.approx(amp, rel=0.02)
    assert np.abs(eta[1 - mode]).max() < 0.02 * amp
    k = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
    tc = r.t[k] - x[k] * (r.t[k + 1] - r.t[k]) / (x[k + 1] - x[k])
    assert len(tc) >= 10
    f_meas = (len(tc) - 1) / (2 * (tc[-1] - tc[0]))
    assert f_meas == pytest.approx(f_pred[mode], rel=2e-3)
    assert f_meas == pytest.approx(f_plain[mode], rel=1e-2)


# ---------------------------------------------------------------------------- 5. end stops
def test_end_stops_hold_the_pistons(end_stop_run):
    r = end_stop_run
    assert r.status == "ok"
    for key in ("d", "ddot", "p_cap", "p_rod", "q_a", "q_b", "end_stop", "z"):
        assert np.isfinite(getattr(r, key)).all(), key
    # horizontal retracted into its stop before the lift moves
    h_lo = ACT["horizontal"]["s_min"]
    at = (r.t >= 2.6) & (r.t <= 4.0)
    assert np.abs(r.d[at, 1] - h_lo).max() < 3e-3
    assert r.d[at, 1].min() > h_lo - 1e-3
    assert np.all(r.end_stop[at, 1] > 0)                      # pushing outwards
    assert np.abs(r.ddot[(r.t >= 3.0) & (r.t <= 4.0), 1]).max() < 1e-3
    assert r.ddot[r.t < 2.0, 1].min() < -0.1                  # it did travel fast before
    # lift extended into its stop
    l_hi = ACT["lift"]["s_min"] + ACT["lift"]["stroke"]
    at = r.t >= 10.0
    assert np.abs(r.d[at, 0] - l_hi).max() < 3e-3
    assert r.d[at, 0].max() < l_hi + 1e-3
    assert np.all(r.end_stop[at, 0] < 0)                      # pushing inwards
    assert np.abs(r.ddot[at, 0]).max() < 1e-4
    # the pump holds the stalled piston at supply pressure, the cap side never above it much
    assert r.p_cap[at, 0].max() == pytest.approx(P_S, rel=1e-3)
    # never below the cavitation floor (0 Pa) by more than the integrator tolerance
    assert min(r.p_cap.min(), r.p_rod.min()) > -100.0


# ----------------------------------------------------------------------- 6. bad input
@pytest.mark.parametrize("inputs,exc,pattern", [
    ({"lift": "sin(t"}, ExpressionError, r"input 'lift'.*expected"),
    ({"lift": "__import__('os')"}, ExpressionError, r"unknown function '__import__'"),
    ({"lift": "os.system('true')"}, ExpressionError, r"input 'lift'"),
    ({"lift": "x*t"}, ExpressionError, r"unknown name 'x'"),
    ({"foo": "0"}, InputError, r"unknown input 'foo'.*lift, horizontal"),
    ({"lift": [1, 2]}, InputError, r"input 'lift' must be"),
])
def test_bad_inputs(forging, inputs, exc, pattern):
    with pytest.raises(exc, match=pattern):
        simulate(forging, inputs, duration=0.1, compile=False)


@pytest.mark.parametrize("kwargs,pattern", [
    (dict(duration=0.0), "duration must be a positive"),
    (dict(duration=-1.0), "duration must be a positive"),
    (dict(duration=float("nan")), "duration must be a positive"),
    (dict(duration=float("inf")), "duration must be a positive"),
    (dict(duration="1"), "duration must be a positive"),
    (dict(duration=1.0, output_period=0.0), "output period"),
    (dict(duration=1.0, output_period=float("nan")), "output period"),
    (dict(duration=1.0, rtol=0.0), "rtol"),
    (dict(duration=1.0, rtol=float("nan")), "rtol"),
    (dict(duration=1e300), "samples"),
    (dict(duration=12.0, output_period=1e-9), "samples"),
])
def test_bad_run_settings(forging, exp_sim, kwargs, pattern):
    with pytest.raises(InputError, match=pattern):
        simulate(forging, simulator=exp_sim, **kwargs)


@pytest.mark.parametrize("kwargs,pattern", [
    (dict(initial_rod_pressure=3.0e7), r"inconsistent initial state.*rod pressure of 'lift'"),
    (dict(initial_rod_pressure=-1.0e7), r"inconsistent initial state.*rod pressure"),
    # ([2e6, 100] Pa now holds: the horizontal cylinder pulls, test_initial_state.py)
    (dict(initial_rod_pressure=float("nan")), r"inconsistent initial state"),
    (dict(initial_q=np.radians([15.0, -80.0])), r"cylinder 'lift' length .* outside its stroke"),
    (dict(z0=np.zeros(7)), r"z0 must be 8 finite numbers \(d_lift"),
    (dict(z0=np.full(8, np.nan)), r"z0 must be 8 finite"),
    (dict(z0=np.zeros((2, 4))), r"z0 must be 8"),
])
def test_inconsistent_initial_state(forging, exp_sim, kwargs, pattern):
    with pytest.raises(InputError, match=pattern):
        simulate(forging, duration=0.1, simulator=exp_sim, **kwargs)


@pytest.mark.parametrize("q0", [[0.1], [float("nan"), -1.4]])
def test_bad_initial_q_is_an_input_error(forging, exp_sim, q0):
    with pytest.raises(InputError):
        simulate(forging, duration=0.1, simulator=exp_sim, initial_q=q0)


@pytest.mark.parametrize("atol", [-1.0, 0.0, float("nan")])
def test_bad_atol_is_an_input_error(forging, atol):
    with pytest.raises(InputError):
        simulate(forging, duration=0.1, atol=atol)


def test_table_inputs_bad_and_good(forging, tmp_path):
    with pytest.raises(InputError, match="not found"):
        parse_input(f"table:{tmp_path / 'missing.csv'}", where="input 'lift'")
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s], u [V]\n0, 1\n0.5, abc\n")
    with pytest.raises(InputError, match=r"line 3.*'abc'"):
        parse_input(f"table:{bad}", where="input 'lift'")
    back = tmp_path / "back.csv"
    back.write_text("t [s], u [V]\n0, 1\n0.5, 2\n0.4, 3\n")
    with pytest.raises(InputError, match="does not increase"):
        parse_input(f"table:{back}", where="input 'lift'")
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x01garbage")
    with pytest.raises(InputError):
        parse_input(f"table:{binary}", where="input 'lift'")
    good = tmp_path / "good.csv"
    good.write_text("t [s], u [V]\n0, 0\n0.2, -4\n1, -4\n")
    table = parse_input(f"table:{good}", where="input 'lift'")
    assert isinstance(table, TableInput)
    r = simulate(forging, {"lift": table, "horizontal": 0.0}, duration=0.4, compile=False)
    np.testing.assert_allclose(r.u[:, 0], np.interp(r.t, [0, 0.2, 1], [0, -4, -4]), atol=1e-12)
    np.testing.assert_array_equal(r.u[:, 1], 0.0)
    assert r.d[-1, 0] < r.d[0, 0]                    # -4 V opens the lift valve: it retracts


@pytest.mark.parametrize("method", ["bdf", "cvodes"])
def test_integrator_failure_keeps_partial_result(forging, method):
    """max_steps tiny: at rest (u = 0 until 0.2 s) the integrator copes, the valve step
    kills it."""
    sim = make_simulator(forging, END_STOP, max_steps=10, method=method)
    with pytest.raises(SimulationError) as info:
        simulate(forging, duration=2.0, simulator=sim)
    e = info.value
    r = e.result
    assert r is not None and r.status == "failed"
    assert 0 < e.t <= 0.2 + 1e-9
    assert len(r.t) > 1 and r.t[-1] == e.t
    np.testing.assert_array_equal(e.state, r.z[-1])
    assert np.isfinite(r.z).all()
    np.testing.assert_allclose(r.d[:, 0], r.d[0, 0], atol=1e-5)  # still at rest
    msg = str(e)
    assert f"t = {e.t:.6g} s" in msg
    for name in sim.system.state_names():
        assert f"{name} = " in msg
    assert r.message == msg
    assert np.all(np.diff(r.t) > 0)


def test_absurd_parameter_fails_cleanly(forging, exp_sim):
    """A negative bulk modulus makes the pressures run away: the run stops with a
    SimulationError that keeps what was computed (or, better, is refused up front)."""
    try:
        simulate(forging, parameters={"bulk_modulus": -8.0e8}, simulator=exp_sim)
    except InputError as exc:
        assert "bulk_modulus" in str(exc)
        return
    except SimulationError as e:
        assert e.t is not None and 0 < e.t < 12.0
        assert e.result.t[-1] == e.t and len(e.result.t) > 1
        np.testing.assert_array_equal(e.state, e.result.z[-1])
        assert f"t = {e.t:.6g} s" in str(e) and "p_cap_lift = " in str(e)
        return
    pytest.fail("a negative bulk modulus simulated without complaint")


# --------------------------------------------------------------- output grid, progress
def test_output_grid_ends_at_the_duration(forging, exp_sim):
    r = simulate(forging, duration=0.104, output_period=0.01, simulator=exp_sim)
    assert r.t[-1] == pytest.approx(0.104, abs=1e-12)
    np.testing.assert_allclose(np.diff(r.t[:-1]), 0.01, atol=1e-12)


@pytest.mark.parametrize("duration", [0.106, 0.006])
def test_output_grid_never_passes_the_duration(forging, exp_sim, duration):
    r = simulate(forging, duration=duration, output_period=0.01, simulator=exp_sim)
    assert r.t[-1] == pytest.approx(duration, abs=1e-12)


def test_progress_reports_fractions_up_to_one(forging, zero_sim):
    calls = []
    z = zero_sim.system.equilibrium(np.radians([-10.0, -80.0]), 2.0e6)
    simulate(forging, duration=40.0, output_period=0.1, z0=z, simulator=zero_sim,
             progress=calls.append)
    assert len(calls) >= 3                      # 15 s chunks
    assert np.all(np.diff(calls) > 0) and calls[-1] == pytest.approx(1.0)
    assert 0 < calls[0] < 1


# --------------------------------------------------------------------- 8. units, CSV
def test_result_columns_have_units(experiment):
    cols = experiment.columns()
    names = [c[0] for c in cols]
    assert len(names) == len(set(names))
    for name, unit, values in cols:
        assert isinstance(unit, str) and unit.strip(), name
        assert values.shape == experiment.t.shape, name
    units = {n: u for n, u, _ in cols}
    expected = {"t": "s", "d_lift": "m", "d_horizontal": "m", "ddot_lift": "m/s",
                "dddot_lift": "m/s^2", "p_cap_lift": "Pa", "p_rod_horizontal": "Pa",
                "q_a_lift": "m^3/s", "q_b_horizontal": "m^3/s", "force_lift": "N",
                "friction_lift": "N", "end_stop_lift": "N", "pressure_force_lift": "N",
                "u_lift": "V", "q_theta1": "rad", "qdot_theta2": "rad/s",
                "qddot_theta1": "rad/s^2"}
    for k, u in expected.items():
        assert units[k] == u, k
    series = {"u", "d", "ddot", "dddot", "p_cap", "p_rod", "q_a", "q_b", "force",
              "pressure_force", "friction", "end_stop", "x_v"}
    assert {f"{s}_{a}" for s in series for a in NAMES} <= set(names)
    assert set(UNITS) >= series | {"t", "q", "qdot", "qddot"}


def test_to_csv_writes_units_and_refuses_overwrite(experiment, tmp_path):
    path = tmp_path / "run.csv"
    assert experiment.to_csv(path) == path
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#") and "ok" in lines[0]
    header = [h.strip() for h in lines[1].split(",")]
    cols = experiment.columns()
    assert header == [f"{n} [{u}]" for n, u, _ in cols]
    assert "d_lift [m]" in header and "p_cap_horizontal [Pa]" in header
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    assert data.shape == (len(experiment.t), len(cols))
    np.testing.assert_allclose(data[:, header.index("d_lift [m]")], experiment.d[:, 0],
                               rtol=1e-9)
    before, mtime = path.read_bytes(), path.stat().st_mtime_ns
    with pytest.raises(FileExistsError):
        experiment.to_csv(path)
    assert path.read_bytes() == before and path.stat().st_mtime_ns == mtime
    experiment.to_csv(path, overwrite=True)
    assert path.read_bytes() == before


def test_series_never_return_nan(forging, exp_sim):
    """A state outside the workspace (the lift cylinder shorter than |GQ| - l6) has no q:
    the derived series raise, naming the time, instead of returning NaN."""
    r = simulate(forging, duration=0.1, simulator=exp_sim)
    Z = r.z.copy()
    Z[5:, 0] = 1.0                      # d_lift = 1.0 m < 1.127 m: unreachable
    U = r.u
    p = exp_sim.system.parameter_vector()
    with pytest.raises(SimulationError, match=r"not finite from t = 0.05 s"):
        exp_sim.outputs(r.t, Z, U, p)
