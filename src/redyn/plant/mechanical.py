"""Simulating a machine without ``[hydraulics]``: the mechanism alone, driven by cylinder
forces (and optionally joint torques) given as functions of time.

M(q) q̈ + C(q, q̇) q̇ + G(q) = Jᵀ(q) f(t) + τ(t): the closed-form forward dynamics of the
reduced model (``Model.native_forward_dynamics``, compiled C) integrated by SciPy's DOP853
(the mechanism alone is not stiff). Forces are positive when they extend a cylinder.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from redyn.errors import InputError, SimulationError
from redyn.io.files import atomic_write
from redyn.mechanics.mechanism import LENGTH
from redyn.mechanics.model import Model
from redyn.plant.inputs import as_input


@dataclass(frozen=True)
class MechanicalResult:
    """t (N,) s; q, qdot (N, n) rad, rad/s; d, ddot (N, m) m, m/s; force (N, m) N (the
    cylinder forces applied); torque (N, n) N m (the joint torques applied)."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    d: np.ndarray
    ddot: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    actuators: tuple[str, ...]
    coordinates: tuple[str, ...]
    warnings: tuple[str, ...] = ()

    def to_csv(self, path, overwrite: bool = False) -> Path:
        """Every series with its unit in the header; never overwrites unless asked."""
        cols = [("t", "s", self.t)]
        for i, a in enumerate(self.actuators):
            cols += [(f"d_{a}", "m", self.d[:, i]), (f"ddot_{a}", "m/s", self.ddot[:, i]),
                     (f"force_{a}", "N", self.force[:, i])]
        for j, c in enumerate(self.coordinates):
            cols += [(f"q_{c}", "rad", self.q[:, j]), (f"qdot_{c}", "rad/s", self.qdot[:, j]),
                     (f"torque_{c}", "N m", self.torque[:, j])]
        path = Path(path)
        with atomic_write(path, overwrite) as fh:
            fh.write("# redyn simulation of the mechanism alone (no [hydraulics]): cylinder "
                     "forces and joint torques as inputs\n")
            fh.write(", ".join(f"{n} [{u}]" for n, u, _ in cols) + "\n")
            np.savetxt(fh, np.column_stack([c for _, _, c in cols]), delimiter=", ",
                       fmt="%.10g")
        return path


def _signals(given: Mapping[str, object] | None, names, what: str, quantities):
    given = dict(given or {})
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise InputError(f"unknown {what} {', '.join(repr(u) for u in unknown)}: the "
                         f"{what}s are {', '.join(names)}")
    return [as_input(given.get(n, 0.0), f"{what} '{n}'", k) for n, k in zip(names, quantities)]


def _at(signals, t: float) -> np.ndarray:
    """The values of the Input ``signals`` at the time t (s)."""
    return np.array([float(np.asarray(s.evaluate(np.array([t])))[0]) for s in signals])


def simulate_forces(model: Model, forces: Mapping[str, object] | None = None,
                    duration: float | None = None, *,
                    torques: Mapping[str, object] | None = None, initial_q=None,
                    initial_qdot=None, output_period: float = 0.01,
                    rtol: float = 1e-9, atol: float = 1e-10) -> MechanicalResult:
    """The mechanism under cylinder forces ``forces`` {cylinder: expression of t | number
    | Input} (N, + extends; default 0) and joint torques ``torques`` {coordinate: ...}
    (N m; default 0) for ``duration`` s (default the model's experiment), from rest at
    initial_q (n,) rad (default the experiment's, else the reference configuration) or
    moving at initial_qdot (n,) rad/s. A singular configuration or a non-finite
    acceleration stops the run with a SimulationError naming the time."""
    from scipy.integrate import solve_ivp

    exp = model.mechanism.experiment
    if duration is None:
        if exp is None:
            raise InputError(f"model '{model.name}' has no [experiment]: give the duration")
        duration = exp.duration
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"the duration must be a positive number of seconds, got {duration!r}")
    if not (math.isfinite(output_period) and 0 < output_period <= duration):
        raise InputError(f"the output period must lie in (0, duration], got {output_period!r}")
    n, names = model.n, model.actuator_names
    F = _signals(forces, names, "cylinder",                          # N (a swing's N m)
                 ["force" if a in model.mechanism.cylinders else "torque" for a in names])
    T = (_signals(torques, model.coordinate_names, "coordinate",     # N m, a slider's N
                  ["force" if c.kind == LENGTH else "torque" for c in model.mechanism.coordinates])
         if torques else None)
    q0 = np.array(initial_q if initial_q is not None else
                  (exp.initial_q if exp else model.mechanism.q_reference), float).ravel()
    qd0 = np.zeros(n) if initial_qdot is None else np.asarray(initial_qdot, float).ravel()
    for label, v in (("initial_q", q0), ("initial_qdot", qd0)):
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise InputError(f"{label} needs {n} finite values "
                             f"({', '.join(model.coordinate_names)})")
    fd = model.native_forward_dynamics

    def force(t):
        return _at(F, t)

    def torque(t):
        return np.zeros(n) if T is None else _at(T, t)

    last = [0.0]

    def rhs(t, x):
        last[0] = t
        q, qd = x[:n], x[n:]
        qdd = np.asarray(fd(q, qd, force(t)), float)
        if T is not None:
            M = model.joint_space(q, qd)[0]
            qdd = qdd + np.linalg.solve(M, torque(t))
        return np.concatenate([qd, qdd])

    t_out = np.arange(int(math.floor(duration / output_period + 1e-9)) + 1) * output_period
    try:
        sol = solve_ivp(rhs, (0.0, float(t_out[-1])), np.concatenate([q0, qd0]),
                        method="DOP853", t_eval=t_out, rtol=rtol, atol=atol)
    except Exception as exc:          # a singular configuration, a non-finite q̈
        raise SimulationError(f"the mechanism simulation of '{model.name}' failed at "
                              f"t = {last[0]:.6g} s: {exc}") from None
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        raise SimulationError(f"the mechanism simulation of '{model.name}' failed at "
                              f"t = {sol.t[-1] if len(sol.t) else 0.0:.6g} s: {sol.message}")
    Q, QD = sol.y[:n].T, sol.y[n:].T
    D, DD = np.empty((len(sol.t), len(names))), np.empty((len(sol.t), len(names)))
    for k, (q, qd) in enumerate(zip(Q, QD)):
        D[k], DD[k] = model.to_actuator(q, qd)
    return MechanicalResult(sol.t, Q, QD, D, DD, np.array([force(t) for t in sol.t]),
                            np.array([torque(t) for t in sol.t]), tuple(names),
                            tuple(model.coordinate_names), _warnings(model, sol.t, Q, D))


def _warnings(model: Model, t, Q, D) -> tuple[str, ...]:
    out = []
    for i, (a, act) in enumerate(model.mechanism.actuators.items()):
        lo, hi = act.s_min, act.s_min + act.stroke
        bad = np.flatnonzero((D[:, i] < lo) | (D[:, i] > hi))
        if bad.size:
            out.append(f"cylinder '{a}' leaves its stroke [{lo:.4g}, {hi:.4g}] m from "
                       f"t = {t[bad[0]]:.4g} s (d = {D[bad[0], i]:.4g} m; no end stops "
                       "without [hydraulics])")
    for j, c in enumerate(model.mechanism.coordinates):
        bad = np.flatnonzero((Q[:, j] < c.lower) | (Q[:, j] > c.upper))
        if bad.size:
            out.append(f"coordinate '{c.name}' leaves its range from t = {t[bad[0]]:.4g} s")
    return tuple(out)
