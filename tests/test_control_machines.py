"""Controllers that suit the machine (issue 22 point 3, issue 23): built-in controllers
tune themselves from the linearized plant at the start; a 10 mm step with a smooth ramp
settles on every machine without sustained oscillation and with the valves unsaturated;
gains are validated; the closed loop starts from the file's state or a trimmed one and
says which; sizes are bounded before any allocation; the anti-sway example damps the
luffing boom's hanging load."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.control import PIController, linearize, simulate_closed_loop, trim
from redyn.control.anti_sway import anti_sway
from redyn.control.circuit import valve_numbers
from redyn.control.closed_loop import MAX_PERIODS
from redyn.control.tuning import hydraulic_mode
from redyn.errors import InputError
from redyn.plant.initial_state import initial_state
from redyn.plant.system import HydraulicSystem

DATA = Path(__file__).parent / "data"
STEP = 0.01          # m
RAMP = 0.5           # s, the smooth ramp (1 − cos) of the step, from t = 0.2 s


def _start(model):
    system = HydraulicSystem(model)
    p = system.parameter_vector()
    z = initial_state(system).z
    return system, p, np.asarray(system.output_function(0, z, np.zeros(model.n_act), p)[0]).ravel()


def _step(model, d0):
    ref = {}
    for i, (a, act) in enumerate(model.mechanism.actuators.items()):
        sign = 1 if d0[i] + 2 * STEP < act.s_min + act.stroke else -1
        ref[a] = (f"{float(d0[i])!r} + {sign * STEP / 2}*(1 - cos(pi*min(max(t - 0.2, 0)"
                  f"/{RAMP}, 1)))")
    return ref


@pytest.mark.parametrize("name,duration", [
    ("forging_manipulator", 6.0), ("excavator", 10.0), ("excavator_arm", 6.0),
    ("wheel_loader", 4.0), ("luffing_boom", 3.0), (str(DATA / "crane_circuit.toml"), 5.0)],
    ids=lambda x: Path(str(x)).stem if isinstance(x, str) else str(x))
def test_tuned_pi_step_settles_on_every_machine(name, duration):
    """Fails on the old fixed gains (kp 1000, ki 500): the excavator's boom rang at
    ±25-30 mm with saturated valves. (Durations since issue 27: the gains stable in the
    step's motion, half the critical gain there, settle in 2-8 s, not 0.6-2.8 s.)"""
    model = redyn.load_model(name)
    system, p, d0 = _start(model)
    r = simulate_closed_loop(model, "pi", 1e-3, _step(model, d0), duration=duration)
    assert r.stats["tuning"].startswith("tuned from the linearized plant")
    nums = valve_numbers(system, p)
    u_max = np.array([1 / nums[f"{a}.valve_gain"] for a in model.actuator_names])
    last = r.t >= duration - 1.0
    err = np.abs(r.error)
    assert err[-1].max() < 0.05 * STEP                           # settled within 5 %
    assert np.ptp(r.error[last], axis=0).max() < 0.05 * STEP     # no sustained oscillation
    direction = np.sign(r.d_ref[-1] - r.d_ref[0])
    overshoot = ((r.d - r.d_ref[-1]) * direction).max(axis=0)
    assert (overshoot < 0.35 * STEP).all()                       # overshoot under 35 %
    assert (np.abs(r.u[last]) < 0.5 * u_max).all()               # unsaturated at steady state


def test_tuning_is_below_the_oil_column_mode():
    """The forging manipulator's blocked-cylinder modes (docs/control.md, textbook
    ω² = eig(D_d⁻¹ K_h)): 8.6 Hz the lowest; the crossover a tenth of it."""
    model = redyn.load_model("forging_manipulator")
    system, p, d0 = _start(model)
    op = trim(system, d0)
    w, state = hydraulic_mode(linearize(system, op.z, op.u))
    # independently: k_h = β (A1²/V1 + A2²/V2) on each cylinder, D_d from the model
    beta = p[system.parameter_names.index("bulk_modulus")]
    K = []
    for i, (a, act) in enumerate(model.mechanism.actuators.items()):
        h = act.hydraulics
        x = d0[i] - act.s_min
        v1 = p[system.parameter_names.index(f"{a}.dead_volume_cap")] + h.area_cap * x
        v2 = p[system.parameter_names.index(f"{a}.dead_volume_rod")] + h.area_rod * (act.stroke - x)
        K.append(beta * (h.area_cap ** 2 / v1 + h.area_rod ** 2 / v2))
    D_d, _, _ = model.actuator_space(d0, np.zeros(2))
    w_ref = np.sqrt(np.linalg.eigvals(np.linalg.solve(D_d, np.diag(K))).real.min())
    assert w == pytest.approx(w_ref, rel=0.02)
    assert w / (2 * np.pi) == pytest.approx(8.6, abs=0.2)


def test_gains_from_the_api_are_validated(forging):
    with pytest.raises(InputError, match="the gain kp must be a number"):
        PIController(kp="fast")
    with pytest.raises(InputError, match="the gain ki must be finite and >= 0"):
        PIController(ki=-1.0)
    with pytest.raises(InputError, match="kp must be a number.*; the gain ki .*; width"):
        PIController(kp="fast", ki=float("inf"), width=0)           # all at once
    with pytest.raises(InputError, match="kp has 3 values; give one number or 2"):
        simulate_closed_loop(forging, PIController(kp=[1.0, 2.0, 3.0], ki=1.0), 1e-3,
                             duration=0.01)
    r = simulate_closed_loop(forging, PIController(kp=[1000.0, 800.0], ki=0.0), 1e-3,
                             duration=0.02)
    assert r.stats["tuning"] == ""


def test_control_period_bounded_before_any_allocation(forging):
    """Issue 23: 1e-9 s asked for 89 GiB (MemoryError), 1e-7 s std::bad_alloc."""
    for period in (1e-9, 1e-7):
        with pytest.raises(InputError, match=r"control_period \(--control-period\).*"
                           r"at least 1e-06 s and at most 1e\+06 periods"):
            simulate_closed_loop(forging, "pi", period, duration=12.0)
    assert MAX_PERIODS == 1_000_000


def test_linearize_refuses_infinite_inputs_on_every_call(forging):
    """Issue 23: finite for the first 100 calls (the virtual machine's path), refused
    once compiled."""
    system = HydraulicSystem(forging)
    op = trim(system, [1.3021, 1.4824])
    for _ in range(130):
        with pytest.raises(InputError, match="not finite: u"):
            linearize(system, op.z, [np.inf, 0.0])
        linearize(system, op.z, op.u)


def test_closed_loop_keeps_the_files_pressures():
    """Issue 22: with a reference the file's initial_pressures were ignored (and trim's
    refusal of 4/3 valves and spools swallowed): the loop now starts from them and says so."""
    model = redyn.load_model(DATA / "crane_circuit.toml")
    system, p, d0 = _start(model)
    ref = {a: float(x) for a, x in zip(model.actuator_names, d0)}
    r = simulate_closed_loop(model, "pi", 1e-3, ref, duration=0.05)
    assert r.stats["initial_state"] == "the model file's initial_pressures"
    assert r.p_cap[0].tolist() == [8e6, 3e6] and r.p_rod[0].tolist() == [2e6, 4e6]
    # a reference elsewhere: trimmed there, stated
    ref = {a: float(x) + 0.005 for a, x in zip(model.actuator_names, d0)}
    r = simulate_closed_loop(model, "pi", 1e-3, ref, duration=0.05)
    assert r.stats["initial_state"].startswith("trimmed at the reference's start")
    assert np.abs(r.ddot[0]).max() == 0.0


def test_a_refused_start_says_why(forging):
    ref = {"lift": "1.3021 + 0.2*t", "horizontal": 1.4824}      # 0.2 m/s: beyond the valve
    with pytest.raises(InputError, match="cannot start at the reference's start: trim: .*"
                       "fully open valve"):
        simulate_closed_loop(forging, "pi", 1e-3, ref, duration=0.1)


def test_anti_sway_damps_the_hanging_load(boom):
    """The luffing boom (underactuated) under a position loop that sees the sway (q̇ of the
    pendulum) against the plain tuned PI: the swing left after the motion is halved."""
    system, p, d0 = _start(boom)
    ref = {"lift": f"{float(d0[0])!r} + 0.0125*(1 - cos(pi*min(max(t - 0.2, 0)/1.0, 1)))"}
    plain = simulate_closed_loop(boom, "pi", 1e-3, ref, duration=8.0)
    op = trim(system, d0)
    ctrl = anti_sway(system, op.z, op.u, p, 1e-3, sway_gain=0.05, angle_gain=-0.8)
    assert ctrl.sway == 1 and ctrl.q_rest == pytest.approx(-np.pi / 2)
    damped = simulate_closed_loop(boom, ctrl, 1e-3, ref, duration=8.0, z0=op.z)
    late = (plain.t > 3.0) & (plain.t < 6.0)
    sway = lambda r: np.ptp(r.q[late, 1])
    assert sway(damped) < 0.35 * sway(plain)                     # measured: 24 %
    assert np.abs(damped.q[:, 1] + np.pi / 2).max() < 0.6 * np.abs(plain.q[:, 1] + np.pi / 2).max()
    # the position comes back to the reference on average while the tip damps the swing
    assert abs(np.mean(damped.error[damped.t > 6.0])) < 4e-3          # measured: 2.6 mm


def test_cli_gains_bounds_and_stated_start(tmp_path):
    from commands import run_cli

    r = run_cli("simulate", "--controller", "pi", "--control-period", "1e-9", "--out",
                str(tmp_path / "a"), cwd=tmp_path)
    assert r.returncode == 2 and "--control-period" in r.stderr and "Traceback" not in r.stderr
    assert "at least 1e-06 s" in r.stderr and not (tmp_path / "a").exists()
    r = run_cli("simulate", "--controller", "pi", "--kp", "fast", "--out", str(tmp_path / "b"),
                cwd=tmp_path)
    assert r.returncode == 2 and "--kp needs a number" in r.stderr
    r = run_cli("simulate", "--controller", "pi", "--kp", "1,2,3", "--duration", "0.05",
                "--out", str(tmp_path / "c"), cwd=tmp_path)
    assert r.returncode == 2 and "kp has 3 values" in r.stderr
    r = run_cli("simulate", "--kd", "1", "--out", str(tmp_path / "d"), cwd=tmp_path)
    assert r.returncode == 2 and "--kd needs --controller" in r.stderr
    r = run_cli("simulate", "--controller", "pi", "--duration", "0.05", "--out",
                str(tmp_path / "e"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "initial state: trimmed at the reference's start" in r.stderr
    assert "gains tuned from the linearized plant" in r.stderr
    r = run_cli("simulate", "--controller", "pi", "--kp", "1000,800", "--ki", "500",
                "--duration", "0.05", "--out", str(tmp_path / "f"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "gains tuned" not in r.stderr


def test_reference_starting_at_a_tiny_velocity_starts_the_loop():
    """Issue 22: a reference starting at 2e-10 m/s failed (no operating point) where one
    at rest ran; now trimmed at that velocity, stated."""
    model = redyn.load_model("excavator")
    system, p, d0 = _start(model)
    ref = {a: f"{float(x)!r} + 2e-10*t" for a, x in zip(model.actuator_names, d0)}
    r = simulate_closed_loop(model, "pi", 1e-3, ref, duration=0.05)
    assert "ḋ = [0.0, 0.0, 0.0] m/s" in r.stats["initial_state"]       # (rounded to 1e-6)
    assert r.ddot[0] == pytest.approx(2e-10, abs=1e-15)
    assert np.abs(r.error).max() < 1e-6
