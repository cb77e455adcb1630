"""The machine held at rest at q, one implementation for every rest state
(``HydraulicSystem.equilibrium``, ``experiment_state``, ``initial_state``'s static balance,
``trim``, the identification's ``rest_state``, the FMU's ``initial``):

* the actuator forces f (m,) of the static balance Jᵀ f = G (least squares): a cylinder's
  force (N), a swing drive's torque about the slew axis (N m);
* the drive's levers (a1, a2), its force or torque per chamber pressure, f = a1 P1 − a2 P2
  (``levers``, the one place for every drive kind, also used by the weighing and the
  feedforward): a cylinder's areas (A1, A2) [m²]; a rack-and-pinion swing's r (A1, A2)
  (x = r ψ + x_0, τ = r (A1 P1 − A2 P2): hydraulics/rack.py) and a swing motor's η a,
  a = i D / (2π) (τ = η a (p_A − p_B): hydraulics/swing_motor.py) [m³/rad]; a two-cylinder
  slew's port levers a_A(ψ), a_B(ψ) [m³/rad] (hydraulics/twin_cylinders.py);
* the strokes: every cylinder's length d inside [s_min, s_min + stroke], a rack's cylinder
  at x = r ψ + x_0 inside [0, rack_stroke], a two-cylinder slew's at d_k(ψ); a swing motor
  has no stroke (its d is the slew angle, which turns freely).

``values`` maps parameter names to numbers (or CasADi expressions: ``levers`` is symbolic
too) — the rack's ``NAME.pinion_radius``, ``NAME.rack_offset``, ``NAME.rack_stroke``, the
motor's ``NAME.displacement``, ``NAME.gear_ratio``, ``NAME.efficiency`` are run-time
parameters; None takes the model file's.
"""

from __future__ import annotations

import math

import numpy as np

from redyn.errors import InputError, SingularConfigurationError
from redyn.mechanics.mechanism import shown

RACK = "rack"
#: The run-time parameters (by field) a drive's levers read: a rack's, a swing motor's.
LEVER_FIELDS = ("pinion_radius", "efficiency", "gear_ratio", "displacement")


def static_forces_at(mech, q, d, J, G, strict: bool = True,
                     what: str = "the configuration") -> np.ndarray:
    """f (m,) with Jᵀ f = G (least squares) at q (n,) rad, from d (m,), J (m, n), G (n,)
    evaluated there. SingularConfigurationError where they are not finite; strict:
    InputError where the actuators cannot hold the unactuated coordinates (residual above
    1e-6 |G|). ``what`` names q in the messages."""
    d, J, G = (np.asarray(x, float) for x in (d, J, G))
    G = G.ravel()
    if not all(np.all(np.isfinite(x)) for x in (d, J, G)):
        raise SingularConfigurationError(f"{what} q = {shown(mech.coordinates, q)} is "
                                         "singular or unreachable: its kinematics is not "
                                         "finite", q)
    f, *_ = np.linalg.lstsq(J.T, G, rcond=None)
    residual = np.linalg.norm(J.T @ f - G)
    if strict and residual > 1e-6 * max(1.0, np.linalg.norm(G)):
        raise InputError(f"{what} q = {shown(mech.coordinates, q)} is not a static "
                         "equilibrium: the cylinders cannot hold the unactuated coordinates "
                         f"(residual {residual:.3g} N m); give a configuration where they "
                         "hang at rest")
    return f


def _number(name: str, act, key: str, values=None):
    """The drive ``name``'s parameter ``key`` from ``values`` where given, else the file's."""
    full = f"{name}.{key}"
    return values[full] if values is not None and full in values else act.hydraulics.extra[key]


def rack_numbers(name: str, act, values=None) -> tuple:
    """(r, x_0, stroke) of a rack swing drive ``name`` (m), from ``values`` where given."""
    return tuple(_number(name, act, k, values)
                 for k in ("pinion_radius", "rack_offset", "rack_stroke"))


def _kind(act) -> str | None:
    """The drive's kind (Hydraulics.cylinder: "single_rod", "double_rod", "motor", RACK,
    "twin"), None without [hydraulics]."""
    return getattr(act.hydraulics, "cylinder", None)


def is_rack(act) -> bool:
    """Whether an actuator is the cylinder-and-rack swing drive (hydraulics/rack.py)."""
    return _kind(act) == RACK


def levers(name: str, act, d, values=None) -> tuple:
    """(a1, a2): drive ``name``'s force f = a1 P1 − a2 P2 (N, a swing drive's N m) at its
    coordinate d (m, a swing drive's ψ in rad; a number, (N,) or SX: the same shape), the
    module docstring's: areas (m²) of a cylinder, r (A1, A2) of a rack, η i D / (2π) of a
    motor, a_A(ψ), a_B(ψ) of a two-cylinder slew (m³/rad); r, η, i, D from ``values``."""
    h, kind = act.hydraulics, _kind(act)
    if kind == "twin":
        return h.cranks.swallows(d, h.area_cap, h.area_rod)
    if kind == RACK:
        r = _number(name, act, "pinion_radius", values)
        return r * h.area_cap, r * h.area_rod
    if kind == "motor":
        a = (_number(name, act, "efficiency", values) * _number(name, act, "gear_ratio", values)
             * _number(name, act, "displacement", values) / (2 * math.pi))
        return a, a
    return h.area_cap, h.area_rod


def strokes(mech, d, values=None) -> list[tuple]:
    """[(name, k, x, lo, hi)]: the length x (m) of every cylinder and its stroke [lo, hi]
    (m) at the actuator coordinates d (m,) (a swing drive's ψ, rad; numbers or SX): a
    cylinder's d (k = 0); a rack's cylinder at its travel x = r ψ + x_0 in [0, rack_stroke]
    (k = 0, r, x_0 and the stroke from ``values``); a two-cylinder slew's cylinders k = 1, 2
    at d_k(ψ); a swing motor none (its slew turns freely)."""
    out = []
    for i, (name, act) in enumerate(mech.actuators.items()):
        di = d[i]
        if name in mech.cylinders:
            out.append((name, 0, di, act.s_min, act.s_min + act.stroke))
        elif is_rack(act):
            r, x0, stroke = rack_numbers(name, act, values)
            out.append((name, 0, r * di + x0, 0.0, stroke))
        elif _kind(act) == "twin":
            pair = act.hydraulics.cranks
            for k, crank in enumerate(pair.cranks, 1):
                out.append((name, k, crank.kinematics(di)[0], pair.s_min,
                            pair.s_min + pair.stroke))
    return out


def stroke_label(mech, name: str, k: int) -> str:
    """The words naming ``strokes``' cylinder (name, k) before its length: "cylinder 'boom'
    length", "the rack cylinder of swing drive 'swing' at its travel x = r psi + x_0 =",
    "cylinder 1 of swing drive 'swing' length"."""
    if name in mech.cylinders:
        return f"cylinder '{name}' length"
    if k == 0:
        return f"the rack cylinder of swing drive '{name}' at its travel x = r psi + x_0 ="
    return f"cylinder {k} of swing drive '{name}' length"


def check_lengths(mech, d, values=None, what: str = "inconsistent initial state") -> None:
    """InputError naming the first cylinder outside its stroke at lengths d (m,) (a swing
    drive's entry the slew angle ψ, rad: a rack's cylinder checked at x = r ψ + x_0, a
    two-cylinder slew's at d_k(ψ), a motor not at all: ``strokes``)."""
    d = [float(x) for x in np.asarray(d, float).ravel()]
    angle = dict(zip(mech.actuators, d))
    for name, k, x, lo, hi in strokes(mech, d, values):
        x, lo, hi = float(x), float(lo), float(hi)
        if lo <= x <= hi:
            continue
        psi = math.degrees(angle[name])
        if name in mech.cylinders:
            raise InputError(f"{what}: cylinder '{name}' length {x:.6g} m lies outside "
                             f"its stroke [{lo:.6g}, {hi:.6g}] m")
        if k == 0:
            raise InputError(f"{what}: the rack cylinder of swing drive '{name}' lies "
                             f"outside its stroke [0, {hi:.6g}] m: its travel x = "
                             f"r psi + x_0 = {x:.6g} m at psi = {psi:.4g} deg")
        raise InputError(f"{what}: cylinder {k} of swing drive '{name}' is {x:.6g} m long "
                         f"at psi = {psi:.4g} deg, outside its stroke [{lo:.6g}, {hi:.6g}] m")
