"""Events of a simulation that deserve a warning, found in its series.

* a coordinate outside the working range of the model file (the range its loops and
  closures were checked on);
* near a toggle: the smallest singular value of J = ∂d/∂q (the cylinders' weakest lever
  arm, m/rad) below ``NEAR_TOGGLE`` of its value at the model's reference configuration,
  where a cylinder force moves the machine less and less (and J⁻¹ in the actuator-space
  model grows without bound): the criterion of ``mechanics/singularity.py``, the same
  measure by which ``Model`` raises at a toggle;
* a dyad near a toggle: its transmission angle below ``NEAR_TOGGLE_ANGLE`` (15 deg);
* cavitation: a chamber pressure within the cavitation band of the floor, where the
  model's outflow is faded out (``hydraulics/chamber.py``);
* a piston in its end stop;
* a stretch that redyn's BDF could not integrate, where CVODES took over.

Each warning names the first time it happens and the extreme value reached; they come in
the order of those times.
"""

from __future__ import annotations

import threading
import weakref

import casadi as ca
import numpy as np

from redyn.hydraulics.chamber import Cylinder
from redyn.mechanics.mechanism import display, display_units
from redyn.mechanics.singularity import NEAR_TOGGLE, NEAR_TOGGLE_ANGLE, lever_arm, lever_ratio

_LOCAL = threading.local()      # per thread: model -> J(q) Function (weakly keyed)


def simulation_warnings(result, system, J: np.ndarray | None = None) -> tuple[str, ...]:
    """The warnings of a run of ``system`` (a HydraulicSystem), earliest first; () for an
    uneventful run. ``result``: anything with a SimulationResult's t (N,), q (N, n),
    d, p_cap, p_rod, end_stop (N, m), actuators and stats (its "fallbacks"); J: J = ∂d/∂q
    (N, m, n) at its samples, m/rad (default: evaluated at result.q)."""
    model, t = system.model, result.t
    out = []                                  # (time it starts, message)

    def first(mask) -> float:
        return float(t[np.argmax(mask)])

    for i, c in enumerate(model.mechanism.coordinates):
        q = result.q[:, i]
        for bad, extreme in ((q < c.lower - 1e-9, q.min()), (q > c.upper + 1e-9, q.max())):
            if bad.any():
                u = c.display_unit
                out.append((first(bad), f"{c.name} leaves its working range "
                            f"[{c.display(c.lower):.4g}, {c.display(c.upper):.4g}] {u} "
                            f"at t = {first(bad):.4g} s (reaching {c.display(extreme):.4g} "
                            f"{u}); the model file's loops and closures were checked on that "
                            "range only"))

    J = _jacobians(model, result.q) if J is None else J
    J_ref = model.kinematics(model.mechanism.q_reference)[1]
    weak = lever_ratio(J, J_ref) < NEAR_TOGGLE * lever_ratio(J_ref, J_ref)
    if weak.any():
        lever, ref = lever_arm(J), lever_arm(J_ref)
        k = int(np.argmax(weak))
        out.append((first(weak), f"near a toggle from t = {first(weak):.4g} s: the smallest "
                    f"singular value of J = dd/dq falls to {lever.min():.3g} m/rad, against "
                    f"{ref:.3g} m/rad at the reference configuration (q = "
                    f"{np.round(display(model.mechanism.coordinates, result.q[k]), 2)} "
                    f"{display_units(model.mechanism.coordinates)})"))

    mu = model.transmission_series(result.q)
    for j, name in enumerate(model.symbolic.transmission):
        near = mu[:, j] < NEAR_TOGGLE_ANGLE
        if near.any():
            out.append((first(near), f"the dyad {name} nears a toggle from t = "
                        f"{first(near):.4g} s: its transmission angle falls to "
                        f"{mu[:, j].min():.3g} deg (warning below {NEAR_TOGGLE_ANGLE:g} deg)"))

    floor = system.options.cavitation_pressure + Cylinder.cavitation_band
    for key, chamber in (("p_cap", "cap"), ("p_rod", "rod")):
        p = getattr(result, key)
        for i, a in enumerate(result.actuators):
            low = p[:, i] < floor
            if low.any():
                out.append((first(low), f"cavitation in the {chamber} chamber of '{a}' from "
                            f"t = {first(low):.4g} s (down to {p[:, i].min() / 1e6:.3g} MPa): "
                            "the model only keeps the pressure from falling below "
                            f"{system.options.cavitation_pressure / 1e6:.3g} MPa"))

    for i, a in enumerate(result.actuators):
        hit = result.end_stop[:, i] != 0
        if hit.any():
            d = result.d[:, i]
            out.append((first(hit), f"'{a}' runs into an end stop at t = {first(hit):.4g} s "
                        f"(length {d.min():.4g}..{d.max():.4g} m)"))

    for t_failed, why, t_from in result.stats.get("fallbacks", ()):
        out.append((t_from, f"redyn's BDF integrator failed after t = {t_failed:.6g} s "
                    f"({why}); CVODES continued from t = {t_from:.6g} s"))
    return tuple(msg for _, msg in sorted(out, key=lambda x: x[0]))


def column_major(J: np.ndarray, m: int, n: int) -> np.ndarray:
    """(N, m, n) from J flattened column-major per sample, (N, m n)."""
    return J.reshape(len(J), n, m).transpose(0, 2, 1)


def _jacobians(model, Q: np.ndarray) -> np.ndarray:
    """J = ∂d/∂q (N, m, n) in m/rad at each row of Q (N, n)."""
    cache = _LOCAL.__dict__.setdefault("jacobians", weakref.WeakKeyDictionary())
    if model not in cache:
        cache[model] = ca.Function("J", [model.symbolic.q], [ca.vec(model.symbolic.J)])
    J = np.array(cache[model](np.asarray(Q, float).T)).T    # (N, m n), column-major J
    return column_major(J, model.n_act, model.n)
