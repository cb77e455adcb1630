"""Self-tests of the natural-coordinate oracle (tests/oracle_planar.py) on the shared
reference excavator (tests/data/reference_excavator.toml, a copy of
reference/excavator.toml):

* every value of the file's [check] table to half a unit of its last printed digit;
* the two paths to θ̈ (Lagrange multipliers, and the projected M, C θ̇, G) agree;
* M symmetric positive definite; the stated assembly branches hold over the working box.
"""

import math
import tomllib

import numpy as np
import oracle_planar as op
import pytest

DEG = math.pi / 180
CFG = tomllib.loads(op.REFERENCE_EXCAVATOR.read_text())
HOST = {"C": "arm", "D": "arm", "tip": "bucket", "K": "arm", "M": "rocker", "N": "coupler",
        "G": "arm", "E": "boom", "F": "arm", "B": "boom"}


def oracle_values(o):
    """Every [check] quantity computed by the oracle ``o`` (an excavator)."""
    c = CFG["check"]
    th = np.array(c["theta_ref"]) * DEG
    ts, td = np.array(c["theta_state"]) * DEG, np.array(c["thetadot_state"])
    D_d, _, G_d, _ = o.actuator_space(th, np.zeros(3))
    _, Cd, _, dd = o.actuator_space(ts, td)
    qdd = o.qddot(ts, td, c["f_state"])
    out = {"theta_ref": c["theta_ref"], "theta_state": c["theta_state"],
           "thetadot_state": td, "f_state": c["f_state"],
           "d": o.d(th), "J": o.J(th), "M": o.M(th), "G": o.G(th), "D_d": D_d, "G_d": G_d,
           "thetaddot_state": qdd, "C_thetadot_state": o.Cqdot(ts, td), "d_state": o.d(ts),
           "ddot_state": dd, "dddot_state": o.J(ts) @ qdd + o.dd_bias(ts, td),
           "Cd_ddot_state": Cd}
    for p, body in HOST.items():
        out[f"pos_{p}"] = o.pin_position(th, body, p)
    return out


CHECK = op.check_table()


@pytest.mark.parametrize("key", sorted(CHECK))
def test_reference_check_values(key):
    got = np.asarray(oracle_values(op.reference_excavator())[key], float).ravel()
    items = CHECK[key]
    assert got.size == len(items)
    for g, (ref, half) in zip(got, items):
        assert abs(g - ref) <= half * (1 + 1e-6) + 1e-12 * abs(ref), (key, g, ref)


def _states(k=10, seed=3):
    rng = np.random.default_rng(seed)
    lo = np.array([CFG["coordinates"][f"theta{i}_range"][0] for i in (1, 2, 3)]) * DEG
    hi = np.array([CFG["coordinates"][f"theta{i}_range"][1] for i in (1, 2, 3)]) * DEG
    for _ in range(k):
        yield rng.uniform(lo, hi), rng.uniform(-1, 1, 3), rng.uniform(-2e5, 2e5, 3)


def test_two_paths_to_qddot_and_M_spd():
    o = op.reference_excavator()
    for th, td, f in _states():
        M = o.M(th)
        assert np.allclose(M, M.T, atol=1e-9 * abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0
        rhs = o.J(th).T @ f - o.Cqdot(th, td) - o.G(th)
        assert np.allclose(o.qddot(th, td, f), np.linalg.solve(M, rhs), rtol=1e-9, atol=1e-9)


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def test_branches_of_the_file_hold():
    o = op.reference_excavator()
    for th, _, _ in _states(20, seed=5):
        P = {p: o.pin_position(th, b, p) for p, b in HOST.items()}
        P["M"] = o.pin_position(th, "rocker", "M")
        assert _cross(P["K"] - P["G"], P["M"] - P["G"]) > 0
        assert _cross(P["N"] - P["K"], P["M"] - P["K"]) > 0
        assert _cross(P["D"] - P["M"], P["N"] - P["M"]) > 0


def test_slider_constraints_of_the_oracle():
    """The prismatic constraint of a slider on a fixed and on a moving guide (tests/data/
    slider_machine.toml): Φ_x against central differences of Φ, γ against the second
    derivative of Φ along a motion, and the two paths to θ̈ agree."""
    o = op.redyn_model("slider_machine")
    rng = np.random.default_rng(2)
    for _ in range(5):
        th = np.radians([rng.uniform(40, 130), rng.uniform(-10, 30)])
        x = o.positions(th)
        Phi, Phi_x = o.constraints(x)
        assert np.abs(Phi).max() < 1e-11
        h = 1e-6
        num = np.column_stack([(o.constraints(x + h * e)[0] - o.constraints(x - h * e)[0])
                               / (2 * h) for e in np.eye(x.size)])
        assert np.abs(num - Phi_x).max() < 1e-7
        xd = rng.normal(size=x.size)
        _, _, gam = o.constraints(x, xd)
        # Φ(x + s ẋ) = Φ + s Φ_x ẋ + s²/2 ẋᵀ Φ_xx ẋ: γ = −ẋᵀ Φ_xx ẋ
        s = 1e-4
        second = (o.constraints(x + s * xd)[0] - 2 * Phi + o.constraints(x - s * xd)[0]) / s**2
        assert np.abs(gam + second).max() < 1e-5 * max(1.0, np.abs(second).max())
        td, f = rng.uniform(-1, 1, 2), rng.uniform(-2e4, 2e4, 2)
        rhs = o.J(th).T @ f - o.Cqdot(th, td) - o.G(th)
        assert np.allclose(o.qddot(th, td, f), np.linalg.solve(o.M(th), rhs), rtol=1e-9,
                           atol=1e-9)
