"""The self-tuned PI is stable in the motions its reference visits (issue 27 point 1,
issue 22's "PI that does not ring"): on the forging manipulator's demonstration the gains
tuned at rest grew at +5..+10 1/s linearized in retracting motion and ran a limit cycle
between the valve limits (46 % of the periods saturated, chambers below 1 bar)."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.control.demo import DEMANDING
from redyn.control.linearize import linearize
from redyn.control.trim import trim
from redyn.control.tuning import GAIN_MARGIN
from redyn.plant import reuse

DURATION = 12.0
# The demonstration's fastest retracting speeds, from its expressions by hand:
# lift 0.02 (π/2) sin(πt/2), horizontal 0.03 (π/1.5) sin(πt/1.5) (m/s).
RETRACTING = {"lift": -0.02 * np.pi / 2, "horizontal": -0.03 * np.pi / 1.5}


@pytest.fixture(scope="module")
def run(forging):
    return redyn.simulate(forging, controller="pi", control_period=1e-3, reference=DEMANDING,
                          duration=DURATION, output_period=1e-3)


def _tuned_kp(r) -> np.ndarray:
    """The proportional gains (V/m) the run's self-tuned PI states in its stats."""
    text = r.stats["tuning"]
    return np.array([float(x) for x in text.split("kp = [")[1].split("]")[0].split(",")])


def closed_loop_eigenvalues(system, op, p, kp) -> np.ndarray:
    """Eigenvalues (1/s) of the plant linearized at the operating point op with the loop
    u = kp (d_ref − d) closed on every cylinder length (kp (m,) V/m)."""
    names, m = system.state_names(), len(kp)
    Cd = np.zeros((m, system.n_z))
    for i, a in enumerate(system.actuator_names):
        Cd[i, names.index(f"d_{a}")] = 1.0
    lin = linearize(system, op.z, op.u, p)
    return np.linalg.eigvals(lin.A - lin.B @ np.diag(kp) @ Cd)


def test_tuned_loop_is_stable_at_the_fastest_retracting_speed(forging, run):
    """Linearized in steady retraction at the reference's fastest speed (trimmed, an
    independent path from the tuning's own checks, which also see half that speed and
    the extension), the loop u = kp (d_ref - d) has every eigenvalue in the left half
    plane, and stays so with kp raised by most of the gain margin."""
    kp = _tuned_kp(run)
    system = reuse.plant(forging, None, None).system
    p, m = system.parameter_vector(), forging.n_act
    for i, a in enumerate(forging.actuator_names):
        ddot = np.zeros(m)
        ddot[i] = RETRACTING[a]
        op = trim(system, run.d[0], ddot, p)
        for factor in (1.0, 0.9 * GAIN_MARGIN):
            ev = closed_loop_eigenvalues(system, op, p, kp * factor)
            oil = ev[np.abs(ev.imag) > 1.0]            # the oil columns' modes
            assert len(oil) >= 1
            assert oil.real.max() < -0.1, (a, factor, oil.real.max())
            assert ev.real.max() < 1e-3, (a, factor, ev.real.max())


def test_demonstration_has_no_limit_cycle(forging, run):
    """The valve commands of the 12 s run: no period at full opening, no chamber below
    1 bar, and no sustained oscillation — the commands' power above 4 Hz (the oil
    columns ring at 8-14 Hz) is a small part of their variation, and the command's
    increments change sign rarely (a limit cycle at 8-14 Hz reverses them 16-28 times
    a second)."""
    system = reuse.plant(forging, None, None).system
    from redyn.control.circuit import valve_numbers
    nums = valve_numbers(system, system.parameter_vector())
    u_max = np.array([1 / nums[f"{a}.valve_gain"] for a in forging.actuator_names])
    u = run.u[:-1]
    assert np.mean(np.any(np.abs(u) >= u_max * (1 - 1e-9), axis=1)) < 0.01
    pressures = [k for k, n in enumerate(run.state_names) if n.startswith("p_")]
    assert np.mean(run.z[:, pressures].min(axis=1) < 1e5) < 0.01
    T = run.stats["control_period"]
    for i in range(forging.n_act):
        x = u[:, i] - u[:, i].mean()
        power = np.abs(np.fft.rfft(x)) ** 2
        f = np.fft.rfftfreq(len(x), T)
        assert power[f > 4].sum() < 0.01 * power.sum(), forging.actuator_names[i]
        du = np.diff(u[:, i])
        du = du[np.abs(du) > 1e-6]
        reversals = np.sum(np.sign(du[1:]) != np.sign(du[:-1])) / DURATION
        assert reversals < 5, (forging.actuator_names[i], reversals)
    assert run.stats["nfev"] < 2 * DURATION / T       # (and the integrator's work shows it)


def test_tuning_states_the_motion_check(run):
    """stats["tuning"] says the gains were checked in the reference's motions."""
    assert "in the reference's motions" in run.stats["tuning"]
    assert "gain margin >= " in run.stats["tuning"]


def test_motion_checks_gain_and_critical_gain(forging, run):
    """A checked motion's incremental velocity gain is the slope of trimmed steady motions
    (central difference at ±5 %), and its critical gain is where the loop's largest real
    part crosses zero: stable just below, unstable just above."""
    from redyn.control.motion_margin import check_motions
    system = reuse.plant(forging, None, None).system
    p = system.parameter_vector()
    kp = _tuned_kp(run)
    v = RETRACTING["lift"]
    (c,) = [c for c in check_motions(system, run.d[0], p, kp, ([v * 1.5, 0.0], [0.0, 0.0]),
                                     8.0) if not c.at_rest][:1]       # (not the rest creeps)
    assert c.actuator == "lift" and c.velocity == pytest.approx(v * 1.5)
    u = [trim(system, run.d[0], [c.velocity * f, 0.0], p).u[0] for f in (0.95, 1.05)]
    assert c.velocity_gain() == pytest.approx(0.1 * c.velocity / (u[1] - u[0]), rel=0.02)
    k = kp.copy()
    k[0] = 0.98 * c.critical_kp
    assert c.growth(k) < 1e-3
    k[0] = 1.02 * c.critical_kp
    assert c.growth(k) > 1e-3 and c.oscillatory_growth(k) > 0


def test_tune_caps_only_with_a_velocity_range(forging, run):
    """tune() without a velocity range is the tuning at rest (the forging manipulator's
    2423 / 1366 V/m); with the demonstration's range each kp is at most half its least
    critical gain, the capped one exactly, and the loop's oil columns decay in every
    checked motion at the tuned gains."""
    from redyn.control.tuning import tune
    system = reuse.plant(forging, None, None).system
    p = system.parameter_vector()
    z0, u0 = run.z[0], run.u[0]
    rest = tune(system, z0, u0, p, 1e-3)
    assert rest.motions == () and rest.kp == pytest.approx([2423.1, 1365.6], abs=1.0)
    speeds = np.array([[RETRACTING["lift"], 0.0], [0.0, -RETRACTING["horizontal"]]])
    speeds[0, 1] = RETRACTING["horizontal"]
    t = tune(system, z0, u0, p, 1e-3, velocity_range=speeds)
    assert len(t.motions) == 8            # the 2 rest points; lift retracting, horizontal
    assert sum(c.at_rest for c in t.motions) == 2    # both ways, x (1, 1/2)
    assert np.all(t.margins() >= GAIN_MARGIN * (1 - 1e-6))
    assert np.all(t.kp <= rest.kp) and t.kp[0] < rest.kp[0] / 4
    assert t.growth_in_motion() < 0
    assert np.allclose(t.ki, t.kp ** 2 * t.velocity_gain / 2)      # the PI zero at ω_c/2
