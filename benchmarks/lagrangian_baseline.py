"""The unsimplified whole-system Lagrangian of a closed-loop redyn machine (a baseline).

For machines without a hand-written oracle (the excavator with its bucket four-bar, the
wheel loader), the baseline of benchmarks/bench_dynamics.py and bench_peers.py is
tests/oracle.py's ``PlanarMachine`` — T = Σ ½ m_b |ṗ_b|² + ½ I_b φ̇_b², V = Σ m_b g z_b,
M = ∂²T/∂q̇², C q̇ = (∂²T/∂q̇∂q) q̇ − ∂T/∂q, G = ∂V/∂q, J = ∂d/∂q, all by CasADi AD, then
q̈ = M⁻¹ (Jᵀ f − C q̇ − G) — on every body's centre of mass p_b(q) (m) and angle φ_b(q) (rad)
with the loop closure solved in closed form: the positions are redyn's placed points
(``model.symbolic.points``: links explicit in q, dyads by the law of cosines with the kept
branch, DESIGN.md 3b), from which each body's pose is taken (two of its points), and each
cylinder's barrel and rod from its pivot L and eye E (u = (E − L)/|E − L|). Nothing of
redyn's dynamics (modules, closures' J_k, H_k, merge) enters: only position-level geometry.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import oracle  # noqa: E402  (tests/oracle.py: PlanarMachine, the whole-system Lagrangian)


def _pose(points, name: str, local: dict):
    """(origin (2,), angle) SX of the body ``name`` from two of its placed points."""
    (a, la), (b, lb) = list(local.items())[:2]
    P, R = points[f"{name}.{a}"], points[f"{name}.{b}"]
    v = np.asarray(lb, float) - np.asarray(la, float)
    phi = ca.atan2(R[1] - P[1], R[0] - P[0]) - math.atan2(v[1], v[0])
    return P - _rot(phi, la), phi


def _rot(phi, p):
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(c * p[0] - s * p[1], s * p[0] + c * p[1])


def closed_loop_lagrangian(model) -> oracle.PlanarMachine:
    """The whole-system Lagrangian of ``model`` (a redyn Model) as a PlanarMachine in q."""
    mech, s = model.mechanism, model.symbolic
    pts = s.points
    poses, bodies = {}, []
    frames = [(n, link.points, link.body) for n, link in mech.links.items()]
    frames += [(b.name, b.points, b.body) for dy in mech.dyads for b in dy.bodies]
    for name, local, body in frames:
        o, phi = _pose(pts, name, local)
        poses[name] = (o, phi)
        bodies.append(oracle._Body(name, body.mass, body.inertia,
                                   o + _rot(phi, body.com), phi))
    d = []
    for name, act in mech.actuators.items():
        if act.barrel_link is None:
            L = ca.SX(ca.DM(np.asarray(act.barrel_pivot, float)))
        else:
            o, phi = poses[act.barrel_link]
            L = o + _rot(phi, act.barrel_pivot)
        E = pts[f"{act.rod_eye[0]}.{act.rod_eye[1]}"]
        r = E - L
        length = ca.norm_2(r)
        u, theta = r / length, ca.atan2(r[1], r[0])
        bodies.append(oracle._Body(f"{name}_barrel", act.barrel.mass, act.barrel.inertia,
                                   L + act.barrel.com * u, theta))
        bodies.append(oracle._Body(f"{name}_rod", act.rod.mass, act.rod.inertia,
                                   E - act.rod.com * u, theta))
        d.append(length)
    return oracle.PlanarMachine(f"{mech.name} (Lagrangian)", s.q, bodies, ca.vertcat(*d),
                                mech.gravity)


class NoBaseline(Exception):
    """``model`` has no whole-system Lagrangian baseline here; the message says why."""


def baseline(model):
    """The unsimplified whole-system Lagrangian of ``model``: tests/oracle.py's own for the
    forging manipulator (one-point links), ``closed_loop_lagrangian`` otherwise. A slewing
    machine has none (``NoBaseline``): this Lagrangian is planar (bodies' [y, z] and one
    angle each), and its spatial oracle (tests/oracle_spatial.py, NumPy) generates no C."""
    if getattr(model.mechanism, "slew", None) is not None:
        raise NoBaseline(
            f"'{model.name}' slews (coordinate "
            f"'{model.coordinate_names[model.mechanism.slew.coordinate]}'): the "
            "whole-system Lagrangian baseline is planar (one plane, one angle per body), "
            "and the spatial oracle tests/oracle_spatial.py (NumPy, the accuracy check) "
            "generates no C to time")
    return oracle.forging() if model.name == "forging_manipulator" else \
        closed_loop_lagrangian(model)
