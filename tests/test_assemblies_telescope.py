"""Every assembly of a telescopic machine with a toggle inside its range (assemblies.py).

tests/data/sliders/telescope2.toml (a luffing boom, two telescopic stages, no dyads) with
the second stage's range widened to [-0.3, 0.8] m: its cylinder's offset axis,
d2 = sqrt((s2 + 0.2)² + 0.1²), is shortest at s2 = -0.2 m, inside the range, so d2 is
reached at s2 = -0.2 ± sqrt(d2² - 0.1²): twice inside the range. The inverse of such a
machine is the joint graph's (``inverse_graph.by_graph``: a sliding link), and so must be
its other assemblies; the law of cosines per coordinate (``inverse.py``) knows no slider and
found none of them. The independent path: d(q) = d solved by least squares from many
starting points (scipy), its roots compared with ``candidates`` as a set."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares

import redyn
from redyn.errors import SingularConfigurationError
from redyn.mechanics.assemblies import candidates, inside

FILE = Path(__file__).parent / "data" / "sliders" / "telescope2.toml"
Q = np.array([0.5, 0.5, -0.25])          # theta1 (rad), s1, s2 (m): left of the toggle
TWIN = np.array([0.5, 0.5, -0.15])       # the same lengths right of it


@pytest.fixture(scope="module")
def telescope(tmp_path_factory):
    text = FILE.read_text()
    assert text.count("range = [0.0, 0.8]") == 1
    path = tmp_path_factory.mktemp("telescope") / "telescope2.toml"
    path.write_text(text.replace("range = [0.0, 0.8]", "range = [-0.3, 0.8]"))
    with pytest.warns(UserWarning, match="toggles"):
        return redyn.load_model(path)


def _roots(model, d, starts: int = 240) -> list[np.ndarray]:
    """The distinct solutions of d(q) = d (theta1 wrapped to (-pi, pi]) from ``starts``
    random starting points over a box wider than the declared ranges."""
    rng = np.random.default_rng(7)
    lo, hi = np.array([-math.pi, -6.0, -1.5]), np.array([math.pi, 3.0, 1.2])
    found: list[np.ndarray] = []
    for q0 in rng.uniform(lo, hi, size=(starts, 3)):
        sol = least_squares(lambda q: model.kinematics(q)[0] - d, q0,
                            jac=lambda q: model.kinematics(q)[1], xtol=1e-15, ftol=1e-15,
                            gtol=1e-15)
        if np.max(np.abs(model.kinematics(sol.x)[0] - d)) > 1e-10:
            continue
        q = _wrapped(sol.x)
        if all(np.max(np.abs(q - r)) > 1e-6 for r in found):
            found.append(q)
    return found


def _wrapped(q):
    q = np.array(q, float)
    q[0] = math.atan2(math.sin(q[0]), math.cos(q[0]))
    return q


def _same_sets(a, b) -> bool:
    return len(a) == len(b) and all(min(np.max(np.abs(x - y)) for y in b) < 1e-8 for x in a)


def test_the_toggle_is_the_offset_cylinders_shortest_length(telescope):
    (t,) = telescope.toggles
    assert (t.coordinate, t.kind, t.name) == ("s2", "cylinder", "ext2")
    assert t.value == pytest.approx(-0.2, abs=1e-9)
    d = telescope.kinematics(Q)[0]
    assert d[2] == pytest.approx(math.hypot(Q[2] + 0.2, 0.1), rel=1e-12)
    assert np.allclose(telescope.kinematics(TWIN)[0], d, rtol=0, atol=1e-12)


def test_candidates_are_every_root_of_the_lengths(telescope):
    d = telescope.kinematics(Q)[0]
    roots = _roots(telescope, d)
    # two boom angles (the lift cylinder's two triangles), two s1 (d1 = |s1 + 2.2| m: the
    # stage behind its cylinder's base, off its guide, is still a root) and two s2
    assert len(roots) == 8, roots
    found = [_wrapped(q) for q in candidates(telescope, d)]
    assert _same_sets(found, roots), (found, roots)
    within = [q for q in found if inside(telescope, q)]
    assert _same_sets(within, [Q, TWIN])


def test_from_actuator_refuses_without_a_reference_and_continues_from_one(telescope):
    d, dd = telescope.to_actuator(Q, [0.1, 0.05, 0.2])
    with pytest.raises(SingularConfigurationError, match="reference=") as info:
        telescope.from_actuator(d, dd)
    assert "s2 = -0.25 m" in str(info.value) and "s2 = -0.15 m" in str(info.value)
    q, qd = telescope.from_actuator(d, dd, reference=Q + [0.0, 0.0, 0.01])
    assert np.allclose(q, Q, atol=1e-12) and np.allclose(qd, [0.1, 0.05, 0.2], atol=1e-10)
    q, qd = telescope.from_actuator(d, dd, reference=TWIN - [0.0, 0.0, 0.01])
    assert np.allclose(q, TWIN, atol=1e-12) and qd[2] == pytest.approx(-0.2, abs=1e-10)
