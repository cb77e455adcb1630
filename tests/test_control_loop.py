"""Feedforward and closed-loop simulation at controller rates (redyn.control)."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.control import (
    ModelBasedController,
    PIController,
    feedforward,
    simulate_closed_loop,
)
from redyn.errors import InputError, SimulationError
from redyn.plant.compile import Plant
from redyn.plant.inputs import TableInput
from redyn.plant.system import HydraulicSystem

# A smooth test motion of both cylinders from the experiment's start (C∞, at rest at t=0).
D0 = (1.30213126, 1.48235376)
SMOOTH = {"lift": f"{D0[0]} - 0.03*(1-cos(pi*t/3))", "horizontal": f"{D0[1]} + 0.03*(1-cos(pi*t/2))"}
DEMANDING = {"lift": f"{D0[0]} - 0.02*(1-cos(pi*t/2))",
             "horizontal": f"{D0[1]} + 0.03*(1-cos(pi*t/1.5))"}


@pytest.fixture(scope="module")
def plant(forging):
    return Plant(HydraulicSystem(forging))


def test_feedforward_tracks_open_loop_within_1_mm(forging):
    ff = feedforward(forging, SMOOTH, duration=6.0)
    assert ff.warnings == ()
    inputs = {a: TableInput(ff.t, ff.u[:, i], a) for i, a in enumerate(forging.actuator_names)}
    r = redyn.simulate(forging, inputs=inputs, duration=6.0, z0=ff.initial_state())
    err = np.abs(r.d - ff.d[::10][:len(r.t)])
    assert err.max() < 1e-3
    assert err.max() < 1e-4                     # in fact to a few hundredths of a mm
    # the forces are eq. 15 along the motion; the pressures deliver them
    D_d, Cd, G_d = forging.actuator_space(ff.d[1500], ff.ddot[1500])
    assert ff.force[1500] == pytest.approx(D_d @ ff.dddot[1500] + Cd + G_d, rel=1e-9)


def test_feedforward_reports_what_the_valve_cannot_deliver(forging):
    fast = {"lift": f"{D0[0]} + 0.05*(1-cos(2*pi*t))", "horizontal": D0[1]}
    ff = feedforward(forging, fast, duration=1.0)
    assert ff.limited["valve"][:, 0].any()
    assert any("lift: the demanded flow exceeds the fully open valve" in w for w in ff.warnings)
    assert np.abs(ff.u[:, 0]).max() == pytest.approx(10.0)


def test_trajectory_outside_the_stroke_is_refused_naming_the_time(forging):
    with pytest.raises(InputError, match=r"leaves its stroke .* at t = 2\.02"):
        feedforward(forging, {"lift": "1.30 + 0.1*t", "horizontal": D0[1]}, duration=4.0)
    with pytest.raises(InputError, match=r"at t = "):
        simulate_closed_loop(forging, "pi", 1e-3, {"lift": "1.30 - 0.2*t"}, duration=3.0)


def test_builtin_and_python_controllers_agree(forging, plant):
    """The compiled PI law and the same law in Python give the same run."""
    c = PIController(kp=1000.0, ki=0.0, deadband_compensation=False)
    compiled = simulate_closed_loop(forging, c, 1e-3, DEMANDING, duration=1.0, plant=plant)
    python = simulate_closed_loop(forging, lambda t, y: np.clip(1000.0 * (y.d_ref - y.d), -10, 10),
                                  1e-3, DEMANDING, duration=1.0, plant=plant)
    assert compiled.stats["compiled_controller"] and not python.stats["compiled_controller"]
    assert np.allclose(compiled.d, python.d, atol=1e-7)
    assert np.allclose(compiled.u, python.u, atol=1e-4)
    assert {f"error_{a}" for a in forging.actuator_names} <= {c[0] for c in compiled.columns()}


@pytest.mark.parametrize("controller", [PIController(kp=1000.0, ki=500.0),
                                        ModelBasedController(kp=600.0, ki=600.0)],
                         ids=["pi", "model-based"])
def test_closed_loop_integration_within_its_tolerance(forging, plant, controller):
    """The closed loop's plant integration (the BDF carried across the 1 ms periods,
    re-based on each new input) against the same held inputs integrated at rtol 1e-10:
    within 1e-6 m, and closer than the BDF restarted at every sample (the former path)."""
    r = simulate_closed_loop(forging, controller, 1e-3, DEMANDING, duration=2.0, plant=plant,
                             output_period=1e-3)
    p = plant.system.parameter_vector()
    P = np.column_stack([np.tile(p, (len(r.t) - 1, 1)), r.u[:-1]])
    bdf, x0 = plant.bdf(plant.held_ode), r.z[0] / plant.scale
    ref = bdf.solve_held(x0, P, r.t, 1e-10, 1e-10, carry=False).x * plant.scale
    restarted = bdf.solve_held(x0, P, r.t, 1e-6, 1e-6, carry=False).x * plant.scale
    d = [0, 4]                                                   # the two cylinder lengths
    err = np.abs(r.z[1:, d] - ref[:, d]).max()
    assert err < 1e-6
    assert err < np.abs(restarted[:, d] - ref[:, d]).max()
    assert r.stats["njev"] <= 5 and r.stats["nfev"] < 4 * (len(r.t) - 1)


def test_model_based_beats_pi(forging, plant):
    pi = simulate_closed_loop(forging, "pi", 1e-3, DEMANDING, duration=4.0, plant=plant)
    mb = simulate_closed_loop(forging, ModelBasedController(), 1e-3, DEMANDING, duration=4.0,
                              plant=plant)
    for a in forging.actuator_names:
        assert mb.tracking()[a]["max"] < 0.2 * pi.tracking()[a]["max"]
    assert mb.tracking()["lift"]["max"] < 1e-3


def test_noise_and_quantization_reach_the_controller(forging, plant):
    seen = []

    def spy(t, y):
        seen.append(y.d.copy())
        return np.zeros(2)

    simulate_closed_loop(forging, spy, 1e-3, duration=0.05, plant=plant, z0=None,
                         noise={"d": 5e-4}, quantization={"d": 1e-4}, seed=3)
    d = np.array(seen)
    assert np.allclose(d / 1e-4, np.round(d / 1e-4), atol=1e-6)
    assert 2e-4 < d[:, 0].std() < 1e-3


@pytest.mark.parametrize("bad, match", [
    (lambda t, y: 1 / 0 if t > 0.0105 else np.zeros(2), r"raised ZeroDivisionError.*t = 0\.011"),
    (lambda t, y: np.zeros(3), r"shape \(3,\), expected \(2,\)"),
    (lambda t, y: np.array([np.nan, 0.0]) if t >= 0.02 else np.zeros(2), r"non-finite .* t = 0\.02"),
])
def test_a_bad_controller_stops_the_run_keeping_the_partial_result(forging, plant, bad, match):
    with pytest.raises(SimulationError, match=match) as info:
        simulate_closed_loop(forging, bad, 1e-3, duration=0.1, plant=plant, output_period=1e-3)
    r = info.value.result
    assert r is not None and r.status == "failed" and r.t[-1] == pytest.approx(info.value.t)
    assert len(r.t) >= 1


# -- redyn.simulate(..., controller=...) and `redyn simulate --controller` ----------------------
def test_redyn_simulate_with_a_controller_is_the_closed_loop(forging, plant):
    """The façade gives simulate_closed_loop's run (on the model's reused plant), for a
    built-in and a Python controller; a repeated call compiles nothing."""
    direct = simulate_closed_loop(forging, "pi", 1e-3, DEMANDING, duration=0.5, plant=plant)
    via = redyn.simulate(forging, duration=0.5, controller="pi", control_period=1e-3,
                         reference=DEMANDING)
    assert via.stats["compiled_controller"] and via.stats["controller"] == "pi"
    np.testing.assert_allclose(via.d, direct.d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(via.error, direct.error, rtol=0, atol=1e-12)
    again = redyn.simulate(forging, duration=0.5, controller="pi", control_period=1e-3,
                           reference=DEMANDING)
    assert again.stats["prepare_seconds"] < 0.5
    python = redyn.simulate(forging, duration=0.2, control_period=2e-3, reference=DEMANDING,
                            controller=lambda t, y: 1000.0 * (y.d_ref - y.d))
    assert not python.stats["compiled_controller"] and python.t[-1] == pytest.approx(0.2)
    assert np.diff(python.t)[0] == pytest.approx(0.01)      # the default output period


@pytest.mark.parametrize("kwargs, match", [
    ({"control_period": 1e-3}, r"control_period need a controller"),
    ({"reference": {"lift": 1.3}, "noise": {"d": 1e-4}}, r"reference, noise need a controller"),
    ({"controller": "pi"}, r"needs control_period"),
    ({"controller": "pi", "control_period": 1e-3, "inputs": {"lift": "0"}}, r"inputs cannot"),
    ({"controller": "pi", "control_period": 1e-3, "method": "cvodes"}, r"method cannot"),
    ({"controller": "pid", "control_period": 1e-3}, r"unknown controller 'pid'"),
    ({"controller": "pi", "control_period": -1.0}, r"control period must be a positive"),
    ({"controller": "pi", "control_period": 1e-3, "rtol": 0.0}, r"rtol must lie in"),
])
def test_redyn_simulate_refuses_what_a_closed_loop_cannot_take(forging, kwargs, match):
    with pytest.raises(InputError, match=match):
        redyn.simulate(forging, duration=0.1, **kwargs)


def test_cli_simulate_with_a_controller_writes_the_tracking_error(tmp_path):
    from commands import run_cli

    run = run_cli("simulate", "forging_manipulator", "--controller", "model-based",
                  "--reference", f"lift={DEMANDING['lift']}", "--reference",
                  f"horizontal={DEMANDING['horizontal']}", "--duration", "1",
                  "--out", str(tmp_path), cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "tracking error max" in run.stdout and "model-based" in run.stdout
    header = (tmp_path / "simulation.csv").read_text().splitlines()
    names = [n.strip() for n in next(x for x in header if not x.startswith("#")).split(",")]
    assert {"error_lift [m]", "d_ref_horizontal [m]"} <= set(names)
    assert (tmp_path / "simulation.png").exists()
    bad = run_cli("simulate", "--controller", "pi", "--input", "lift=0", "--out",
                  str(tmp_path / "b"), cwd=tmp_path)
    assert bad.returncode == 2 and "--input cannot be given with --controller" in bad.stderr
    bad = run_cli("simulate", "--reference", "lift=1.3", "--out", str(tmp_path / "c"),
                  cwd=tmp_path)
    assert bad.returncode == 2 and "--reference needs --controller" in bad.stderr
