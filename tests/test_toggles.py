"""Toggles inside the declared range (issue 23, point 4): found at load, never crossed
silently by ``from_actuator``, and one outcome at the toggle itself.

tests/data/crane_circuit.toml with the jib's former range [-100, -40] deg: its cylinder
passes a toggle at θ2 ≈ −44.42 deg. The independent path is the cylinder length itself: the
toggle is where d_jib(θ2) has its maximum (a golden-section search on d, no J)."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import SingularConfigurationError, UnreachableError
from redyn.mechanics.model import Model

FILE = Path(__file__).parent / "data" / "crane_circuit.toml"


@pytest.fixture(scope="module")
def crane(tmp_path_factory):
    """The crane with the jib range reaching past the toggle, as it was shipped."""
    text = FILE.read_text().replace("range = [-100.0, -45.0]", "range = [-100.0, -40.0]")
    path = tmp_path_factory.mktemp("toggle") / "crane.toml"
    path.write_text(text)
    with pytest.warns(UserWarning, match="toggles") as record:   # (redyn's ToggleWarning)
        model = redyn.load_model(path)
    return model, path, [str(w.message) for w in record]


def _d_maximum(model) -> float:
    """θ2 (rad) of the jib cylinder's longest length on [-50, -40] deg, θ1 at 30 deg."""
    def d(x):
        return -model.kinematics([math.radians(30), x])[0][1]
    a, b = math.radians(-50), math.radians(-40)
    r = (math.sqrt(5) - 1) / 2
    for _ in range(80):
        x1, x2 = b - r * (b - a), a + r * (b - a)
        if d(x1) < d(x2):
            b = x2
        else:
            a = x1
    return 0.5 * (a + b)


def test_the_toggle_inside_the_range_is_found_at_load_and_named(crane):
    model, path, messages = crane
    assert len(model.toggles) == 1
    t = model.toggles[0]
    assert (t.coordinate, t.kind, t.name) == ("theta2", "cylinder", "jib")
    assert t.value == pytest.approx(_d_maximum(model), abs=1e-7)
    assert math.degrees(t.value) == pytest.approx(-44.42, abs=0.005)
    assert len(messages) == 1
    assert str(path) in messages[0] and "coordinates.theta2.range" in messages[0]
    assert "theta2 = -44.42 deg" in messages[0]


def test_the_shipped_crane_and_a_regular_range_load_quietly():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = redyn.load_model(FILE)
    assert model.toggles == ()


def test_dyad_toggles_of_a_widened_wheel_loader_against_a_dense_scan():
    model = redyn.load_model("wheel_loader")
    assert model.toggles == ()
    mech = model.mechanism
    coords = tuple(replace(c, lower=c.lower - 1.2, upper=c.upper + 1.2)
                   for c in mech.coordinates)
    wide = Model(replace(mech, coordinates=coords))
    dyads = [t for t in wide.toggles if t.kind == "dyad"]
    assert dyads, wide.toggles
    for t in wide.toggles:
        q = np.array(mech.q_reference)
        q[t.index] = t.value
        if t.kind == "dyad":
            assert wide.transmission_angles(q)[t.name] < 0.01
        # a dense scan around it: the smallest transmission angle or |J| is there
        xs = t.value + np.linspace(-0.02, 0.02, 401)
        Q = np.tile(q, (len(xs), 1))
        Q[:, t.index] = xs
        if t.kind == "dyad":
            k = list(wide.symbolic.transmission).index(t.name)
            assert abs(xs[np.argmin(wide.transmission_series(Q)[:, k])] - t.value) < 2e-4
        else:
            i = wide.actuator_names.index(t.name)
            column = [wide.kinematics(x)[1][i, t.index] for x in Q]
            assert np.sign(column[0]) != np.sign(column[-1])


def test_from_actuator_continues_from_the_reference_or_refuses(crane):
    model, _, _ = crane
    q, qd = np.radians([30.0, -43.212]), np.array([0.1, 0.2])
    d, dd = model.to_actuator(q, qd)
    with pytest.raises(SingularConfigurationError, match="reference=") as info:
        model.from_actuator(d, dd)
    assert "-45.62 deg" in str(info.value) and "-43.21 deg" in str(info.value)
    q1, qd1 = model.from_actuator(d, dd, reference=np.radians([30.0, -43.0]))
    assert np.allclose(q1, q, atol=1e-10) and np.allclose(qd1, qd, atol=1e-9)
    q2, qd2 = model.from_actuator(d, dd, reference=np.radians([30.0, -46.0]))
    assert math.degrees(q2[1]) == pytest.approx(-45.62467, abs=1e-4)
    assert np.allclose(model.to_actuator(q2, qd2)[1], dd) and qd2[1] < 0 < qd[1]
    # far from the toggle, one configuration inside the range: no reference needed
    q3 = np.radians([30.0, -80.0])
    assert np.allclose(model.from_actuator(*model.to_actuator(q3, qd))[0], q3)


def test_the_shipped_crane_gives_the_configuration_inside_its_range():
    model = redyn.load_model(FILE)
    d, dd = model.to_actuator(np.radians([30.0, -43.212]), [0.1, 0.2])
    q, _ = model.from_actuator(d, dd)
    assert math.degrees(q[1]) == pytest.approx(-45.62467, abs=1e-4)


@pytest.mark.parametrize("calls", [1, 150], ids=["virtual machine", "compiled"])
def test_one_outcome_at_the_toggle_itself(crane, calls):
    model, _, _ = crane
    q = np.array([math.radians(30.0), model.toggles[0].value])
    d = model.kinematics(q)[0]
    assert abs(model.kinematics(q)[1][1, 1]) < 1e-12
    for name, call in (("forward_dynamics", lambda: model.forward_dynamics(q, [0, 0], [1e3, 1e3])),
                       ("from_actuator", lambda: model.from_actuator(d, [0.0, 0.0]))):
        for _ in range(calls):
            with pytest.raises(SingularConfigurationError, match="singular configuration") as e:
                call()
            assert not isinstance(e.value, UnreachableError), name
    # just beyond the longest length: unreachable; just off the toggle: regular
    with pytest.raises(UnreachableError):
        model.from_actuator(d + [0, 1e-6], [0.0, 0.0], reference=q)
    off = q + [0, 1e-3]
    assert np.all(np.isfinite(model.forward_dynamics(off, [0, 0], [1e3, 1e3])))


@pytest.mark.filterwarnings("always::UserWarning")
def test_the_command_line_says_it_once_in_its_words(crane, capsys):
    from redyn.cli import main

    _, path, _ = crane
    assert main(["model", "show", str(path)]) == 0
    err = capsys.readouterr().err
    assert err.count("redyn: warning:") == 1 and "theta2 = -44.42 deg" in err
    assert "Traceback" not in err and "ToggleWarning" not in err


def test_lever_ratio_of_three_cylinders_against_the_svd():
    import casadi as ca

    from redyn.mechanics.singularity import lever_ratio, lever_ratio_sx

    rng = np.random.default_rng(3)
    for n in (3, 4):
        J = ca.SX.sym("J", 3, n)
        f = ca.Function("ratio", [J], [lever_ratio_sx(J, np.eye(3, n))])
        for k in range(300):
            A = rng.normal(size=(3, n)) * rng.uniform(0.01, 10)
            if k % 2:                    # near a toggle: one row nearly a blend of the others
                A[2] = 0.7 * A[0] + 0.2 * A[1] + rng.normal(size=n) * 10.0 ** rng.uniform(-12, -2)
            assert float(f(A)) == pytest.approx(float(lever_ratio(A, np.eye(3, n))),
                                                abs=1e-12 * np.linalg.norm(A, 2))


def test_three_cylinders_at_a_toggle_raise_in_the_compiled_call_too():
    model = redyn.load_model("excavator")
    mech = model.mechanism
    coords = tuple(replace(c, lower=c.lower - 1.2, upper=c.upper + 1.2) for c in mech.coordinates)
    wide = Model(replace(mech, coordinates=coords))
    t = next(t for t in wide.toggles if t.kind == "cylinder")
    q = np.array(mech.q_reference)
    q[t.index] = t.value
    qd, f = np.zeros(wide.n), np.full(wide.n_act, 1e4)
    for _ in range(120):                 # the virtual machine, then the compiled entry
        with pytest.raises(SingularConfigurationError, match="singular configuration"):
            wide.forward_dynamics(q, qd, f)
        assert np.all(np.isfinite(wide.forward_dynamics(q + 0.01, qd, f)))
    assert wide._fast.get("forward_dynamics") is not None


def test_actuator_space_only_on_the_reference_assembly(crane):
    model, _, _ = crane
    q = np.radians([30.0, -80.0])              # one configuration inside the range: as before
    d, dd = model.to_actuator(q, [0.1, 0.2])
    D_d, _, _ = model.actuator_space(d, dd)
    M = model.joint_space(q, [0.1, 0.2])[0]
    Jinv = np.linalg.inv(model.kinematics(q)[1])
    assert np.allclose(D_d, Jinv.T @ M @ Jinv, rtol=1e-9)
    d, dd = model.to_actuator(np.radians([30.0, -43.212]), [0.1, 0.2])
    with pytest.raises(SingularConfigurationError, match="reference="):
        model.actuator_space(d, dd)                 # reached twice inside the range
