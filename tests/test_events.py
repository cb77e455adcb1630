"""Warnings of a simulation (redyn.plant.events): each event is found where it happens, with
its first time, and an uneventful run has none."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import redyn
from redyn.mechanics.singularity import NEAR_TOGGLE
from redyn.plant.events import simulation_warnings
from redyn.plant.simulate import simulate
from redyn.plant.system import HydraulicSystem

INTO_END_STOPS = {"lift": "10*step(t-4)", "horizontal": "-10*step(t-0.2)"}


def test_the_papers_experiment_is_uneventful(forging):
    assert simulate(forging).warnings == ()


@pytest.fixture(scope="module")
def violent(forging):
    """The horizontal cylinder slams into its end stop, then the lift into its own."""
    return simulate(forging, INTO_END_STOPS)


def test_end_stops_are_reported_at_first_contact(violent):
    r = violent
    for i, a in enumerate(r.actuators):
        k = int(np.argmax(r.end_stop[:, i] != 0))
        assert k > 0
        [w] = [w for w in r.warnings if w.startswith(f"'{a}' runs into an end stop")]
        assert f"at t = {r.t[k]:.4g} s" in w


def test_leaving_the_working_range_is_reported(violent, forging):
    c = forging.mechanism.coordinates[1]                         # theta2, lower bound -130 deg
    k = int(np.argmax(violent.q[:, 1] < c.lower))
    assert k > 0
    [w] = [w for w in violent.warnings if w.startswith("theta2 leaves its working range")]
    assert f"at t = {violent.t[k]:.4g} s" in w
    assert f"{np.degrees(violent.q[:, 1].min()):.4g} deg" in w


def test_cavitation_is_reported_per_chamber(violent):
    r = violent
    reported = [w for w in r.warnings if w.startswith("cavitation")]
    expected = [(chamber, a) for key, chamber in (("p_cap", "cap"), ("p_rod", "rod"))
                for i, a in enumerate(r.actuators) if getattr(r, key)[:, i].min() < 1e5]
    assert expected and len(reported) == len(expected)
    for chamber, a in expected:
        assert any(f"the {chamber} chamber of '{a}'" in w for w in reported)


def test_warnings_come_in_time_order(violent):
    times = [float(w.split("t = ")[1].split(" s")[0]) for w in violent.warnings]
    assert len(times) >= 4 and times == sorted(times)


def fake_run(forging, Q):
    """A stand-in result along the coordinates Q (N, 2): quiet chambers, no end stop."""
    N = len(Q)
    quiet = np.full((N, 2), 5e6)
    return SimpleNamespace(t=np.linspace(0, 1, N), q=Q, actuators=tuple(forging.actuator_names),
                           p_cap=quiet, p_rod=quiet, end_stop=np.zeros((N, 2)),
                           d=np.ones((N, 2)), stats={})


def test_toggles_are_found_by_the_lever_arm(forging):
    """Towards the corner (-40, -130) deg of the working range J = dd/dq loses rank: its
    smallest singular value (checked against numpy's SVD of model.kinematics) falls
    below a tenth of the reference's; inside the range there is no warning."""
    system = HydraulicSystem(forging)
    ref = np.radians([-10.0, -80.0])
    corner = np.radians([-40.0, -130.0])
    Q = ref + np.linspace(0, 1, 41)[:, None] * (corner - ref)
    sigma = np.array([np.linalg.svd(forging.kinematics(q)[1], compute_uv=False)[-1] for q in Q])
    sigma_ref = np.linalg.svd(forging.kinematics(forging.mechanism.q_reference)[1],
                              compute_uv=False)[-1]
    weak = sigma < NEAR_TOGGLE * sigma_ref
    assert weak.any() and not weak[:10].any()
    k = int(np.argmax(weak))
    [w] = simulation_warnings(fake_run(forging, Q), system)
    assert w.startswith(f"near a toggle from t = {np.linspace(0, 1, 41)[k]:.4g} s")
    assert f"falls to {sigma.min():.3g} m/rad" in w
    assert simulation_warnings(fake_run(forging, Q[:10]), system) == ()


def test_a_dyad_near_its_toggle_is_warned(monkeypatch):
    """The excavator's bucket four-bar keeps its transmission angles above 41 deg in the
    working box (reference file); with the warning threshold raised above them, a run warns,
    naming the dyad and the smallest angle, which is the model's own."""
    import redyn.plant.events as events

    model = redyn.load_model("excavator")
    r = redyn.simulate(model, duration=0.5)
    assert not any("nears a toggle" in w for w in r.warnings)
    mu = model.transmission_series(r.q)
    assert mu.shape == (len(r.t), len(model.symbolic.transmission)) and mu.min() > 15
    name0 = next(iter(model.symbolic.transmission))
    np.testing.assert_allclose(mu[0, 0], model.transmission_angles(r.q[0])[name0], rtol=1e-12)
    monkeypatch.setattr(events, "NEAR_TOGGLE_ANGLE", 89.9)
    warned = [w for w in events.simulation_warnings(r, redyn.HydraulicSystem(model))
              if "nears a toggle" in w]
    assert warned and f"{mu.min():.3g} deg" in " ".join(warned)
