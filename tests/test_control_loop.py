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
    c = PIController(deadband_compensation=False, ki=0.0)
    compiled = simulate_closed_loop(forging, c, 1e-3, DEMANDING, duration=1.0, plant=plant)
    python = simulate_closed_loop(forging, lambda t, y: np.clip(1000.0 * (y.d_ref - y.d), -10, 10),
                                  1e-3, DEMANDING, duration=1.0, plant=plant)
    assert compiled.stats["compiled_controller"] and not python.stats["compiled_controller"]
    assert np.allclose(compiled.d, python.d, atol=1e-7)
    assert np.allclose(compiled.u, python.u, atol=1e-4)
    assert {f"error_{a}" for a in forging.actuator_names} <= {c[0] for c in compiled.columns()}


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
