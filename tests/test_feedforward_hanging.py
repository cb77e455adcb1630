"""Feedforward on an underactuated machine (control/hanging.py): the cylinder forces of the
constrained joint-space motion equal eq. 15's on a fully actuated machine, and on the
luffing boom with its hanging load they, applied as cylinder forces to the mechanism
(redyn.plant.mechanical.simulate_forces, an independent integrator), reproduce the
reference motion and the swing."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.control.feedforward import _forces
from redyn.control.hanging import hanging_forces
from redyn.control.trajectory import trajectory
from redyn.plant.inputs import TableInput
from redyn.plant.mechanical import simulate_forces
from redyn.plant.system import HydraulicSystem

RAMP = "(3*sat((t-0.1)/0.5, 0, 1)^2 - 2*sat((t-0.1)/0.5, 0, 1)^3)"


def _start(m):
    exp = m.mechanism.experiment
    q0 = np.asarray(exp.initial_q if exp else m.mechanism.q_reference, float)
    return q0, m.kinematics(q0)[0]


def _reference(m, d0, amount=0.01):
    ref = {a: float(x) for a, x in zip(m.actuator_names, d0)}
    a0 = m.actuator_names[0]
    ref[a0] = f"{float(d0[0])!r} + {amount}*{RAMP}"
    return ref


def test_constrained_forces_equal_eq15_on_a_fully_actuated_machine():
    m = redyn.load_model("forging_manipulator")
    q0, d0 = _start(m)
    ref = {a: float(x) for a, x in zip(m.actuator_names, d0)}
    ref["lift"] = f"{float(d0[0])!r} + 0.01*(1 - cos(2*pi*t))"   # smooth: RK4's order holds
    traj = trajectory(m, ref)
    t = np.linspace(0, 0.8, 401)
    joint = HydraulicSystem(m, "joint")
    f, _ = hanging_forces(joint, joint.parameter_vector(), traj, t, q0)
    act = HydraulicSystem(m, "actuator")
    d, dd, ddd, _ = traj.evaluate(t)
    f15 = _forces(act, act.parameter_vector(), d, dd, ddd)
    assert np.abs(f - f15).max() < 1e-4 * np.abs(f15).max()


def test_hanging_load_forces_replayed_reproduce_the_motion_and_the_swing():
    m = redyn.load_model("luffing_boom")
    assert not m.fully_actuated
    q0, d0 = _start(m)
    traj = trajectory(m, _reference(m, d0))
    t = np.linspace(0, 1.0, 1001)
    system = HydraulicSystem(m)
    f, Q = hanging_forces(system, system.parameter_vector(), traj, t, q0)
    hanging = [j for j in range(m.n) if np.ptp(Q[:, j]) > 0]
    assert np.ptp(Q, axis=0).min() > 1e-4, "the load does not swing"
    forces = {a: TableInput(t, f[:, i], f"f_{a}") for i, a in enumerate(m.actuator_names)}
    r = simulate_forces(m, forces, duration=1.0, initial_q=Q[0], output_period=1e-3)
    d_ref = traj.evaluate(r.t)[0]
    assert np.abs(r.d - d_ref).max() < 5e-4          # m, of a 10 mm move
    Qr = np.column_stack([np.interp(r.t, t, Q[:, j]) for j in range(m.n)])
    swing = np.ptp(Q, axis=0).max()
    assert np.abs(r.q - Qr)[:, hanging].max() < 0.05 * swing
