"""Events of a simulation that deserve a warning, found in its series.

* a coordinate outside the working range of the model file (the range its loops and
  closures were checked on);
* near a toggle: the smallest singular value of J = ∂d/∂q (the cylinders' weakest lever
  arm, m/rad) below ``TOGGLE_FRACTION`` of its value at the model's reference
  configuration, where a cylinder force moves the machine less and less (and J⁻¹ in the
  actuator-space model grows without bound);
* cavitation: a chamber pressure within the cavitation band of the floor, where the
  model's outflow is faded out (``hydraulics/chamber.py``);
* a piston in its end stop;
* a stretch that redyn's BDF could not integrate, where CVODES took over.

Each warning names the first time it happens and the extreme value reached; they come in
the order of those times.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from redyn.hydraulics.chamber import Cylinder

TOGGLE_FRACTION = 0.1


def simulation_warnings(result, system) -> tuple[str, ...]:
    """The warnings of a SimulationResult of ``system`` (a HydraulicSystem), earliest
    first; () for an uneventful run."""
    model, t = system.model, result.t
    out = []                                  # (time it starts, message)

    def first(mask) -> float:
        return float(t[np.argmax(mask)])

    for i, c in enumerate(model.mechanism.coordinates):
        q = result.q[:, i]
        for bad, extreme in ((q < c.lower - 1e-9, q.min()), (q > c.upper + 1e-9, q.max())):
            if bad.any():
                out.append((first(bad), f"{c.name} leaves its working range "
                            f"[{math.degrees(c.lower):.4g}, {math.degrees(c.upper):.4g}] deg "
                            f"at t = {first(bad):.4g} s (reaching {math.degrees(extreme):.4g} "
                            "deg); the model file's loops and closures were checked on that "
                            "range only"))

    lever = _smallest_lever_arm(system, result.q)
    ref = _smallest_lever_arm(system, np.asarray(model.mechanism.q_reference)[None, :])[0]
    weak = lever < TOGGLE_FRACTION * ref
    if weak.any():
        k = int(np.argmax(weak))
        out.append((first(weak), f"near a toggle from t = {first(weak):.4g} s: the smallest "
                    f"singular value of J = dd/dq falls to {lever.min():.3g} m/rad, against "
                    f"{ref:.3g} m/rad at the reference configuration (q = "
                    f"{np.round(np.degrees(result.q[k]), 2)} deg)"))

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


def _smallest_lever_arm(system, Q: np.ndarray) -> np.ndarray:
    """σ_min of J (m, n) at each row of Q (N, n), in m/rad."""
    s = system.model.symbolic
    N, n = Q.shape
    J = np.array(ca.Function("J", [s.q], [s.J]).map(N)(Q.T))     # (m, N n): J(q_1), J(q_2)...
    J = J.reshape(system.n_act, N, n).transpose(1, 0, 2)
    return np.linalg.svd(J, compute_uv=False)[:, -1]
