"""A machine without [hydraulics] simulates with cylinder forces (and joint torques) as
inputs (issue 22, point 3): checked by the work-energy balance of the integrated motion,
by static holding under G_d, and on the command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from commands import run_cli

import redyn
from redyn.plant.mechanical import simulate_forces

SLIDER = Path(__file__).parent / "data" / "slider_machine.toml"


@pytest.fixture(scope="module")
def slider():
    return redyn.load_model(SLIDER)


def _kinetic(model, q, qd):
    return 0.5 * qd @ model.joint_space(q, qd)[0] @ qd


def test_work_energy_balance(slider):
    """KE(T) − KE(0) = ∫ q̇ᵀ (Jᵀ f + τ − G) dt: C q̇ does no work; f, τ and gravity do."""
    r = simulate_forces(slider, {"push": "300*sin(3*t)", "lift": "9000 + 800*cos(5*t)"},
                        0.8, torques={"theta1": "20*sin(2*t)"}, output_period=1e-3)
    power = np.empty(len(r.t))
    for k, (q, qd) in enumerate(zip(r.q, r.qdot)):
        _, J, _ = slider.kinematics(q)
        G = slider.joint_space(q, qd)[2]
        power[k] = qd @ (J.T @ r.force[k] + r.torque[k] - G)
    from scipy.integrate import simpson
    work = simpson(power, x=r.t)
    dke = _kinetic(slider, r.q[-1], r.qdot[-1]) - _kinetic(slider, r.q[0], r.qdot[0])
    assert np.ptp(r.q[:, 0]) > 0.01 and abs(dke) > 1.0
    assert abs(dke - work) < 1e-6 * max(abs(work), 1.0)


def test_static_forces_hold_and_outputs_are_consistent(slider, tmp_path):
    d0 = slider.kinematics(slider.mechanism.q_reference)[0]
    G_d = slider.actuator_space(d0, np.zeros(2))[2]
    r = simulate_forces(slider, dict(zip(slider.actuator_names, G_d)), 0.5)
    assert np.abs(r.q - r.q[0]).max() < 1e-9 and not r.warnings
    r = simulate_forces(slider, {"push": "-1000", "lift": G_d[1]}, 1.0)     # pulled in
    assert any("'push' leaves its stroke" in w for w in r.warnings), r.warnings
    with pytest.raises(redyn.SimulationError, match=r"failed at t = 0\.\d+ s"):
        simulate_forces(slider, {"push": G_d[0]}, 1.0)      # the arm falls to its toggle
    k = len(r.t) // 2
    d, J, _ = slider.kinematics(r.q[k])
    assert np.allclose(r.d[k], d) and np.allclose(r.ddot[k], J @ r.qdot[k])
    path = r.to_csv(tmp_path / "run.csv")
    assert "force_push [N]" in path.read_text().splitlines()[1]
    with pytest.raises(redyn.OutputExistsError):
        r.to_csv(path)


def test_bad_inputs_are_named(slider):
    with pytest.raises(redyn.InputError, match="unknown cylinder 'jib'"):
        simulate_forces(slider, {"jib": 1.0}, 0.1)
    with pytest.raises(redyn.InputError, match="no \\[experiment\\]: give the duration"):
        simulate_forces(slider, {})
    with pytest.raises(redyn.ExpressionError):
        simulate_forces(slider, {"push": "2*"}, 0.1)


def test_cli_simulates_a_machine_without_hydraulics(tmp_path):
    r = run_cli("simulate", str(SLIDER), "--cylinder-force", "push=227.4",
                "--cylinder-force", "lift=9527.5+500*sin(pi*t)", "--duration", "0.5",
                "--out", "o", cwd=tmp_path)
    assert r.returncode == 0, r.stderr                 # was: "has no [hydraulics] section"
    text = (tmp_path / "o" / "simulation.csv").read_text().splitlines()
    assert len(text) == 2 + 51
    r = run_cli("simulate", str(SLIDER), "--input", "push=1", "--duration", "0.5",
                "--out", "o2", cwd=tmp_path)
    assert r.returncode == 2 and "--cylinder-force" in r.stderr and "Traceback" not in r.stderr
