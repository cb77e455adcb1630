"""Desired cylinder trajectories d(t) with their derivatives ḋ, d̈, d⃛.

Per cylinder an expression of t (``parse_input`` syntax: "1.30 + 0.05*sin(pi*t/3)",
step/ramp functions, "table:file.csv[:column]"), a number, or an ``Input``. Expressions
are differentiated exactly (CasADi); tables are interpolated by a quintic spline (C⁴,
so d⃛ exists), optionally smoothed (``smoothing``: SciPy's smoothing-spline weight).
A trajectory is refused before any run if it leaves a cylinder's stroke or passes through
a singular configuration, naming the time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np
from scipy.interpolate import make_interp_spline, make_smoothing_spline

from redyn.control.vectorized import vectorized
from redyn.errors import InputError, SingularConfigurationError
from redyn.mechanics.model import Model
from redyn.plant.inputs import TableInput, as_input

ORDER = 3     # derivatives provided: ḋ, d̈, d⃛


@dataclass(frozen=True, eq=False)
class Trajectory:
    """d(t) (m) of every cylinder, in the model's order; ``evaluate(t)`` -> (d, ḋ, d̈, d⃛),
    each (N, m) for times t (N,) s."""

    names: tuple[str, ...]
    pieces: tuple          # per cylinder: a CasADi Function t -> (d, ḋ, d̈, d⃛) or a spline
    describe: tuple[str, ...]

    def evaluate(self, t) -> tuple[np.ndarray, ...]:
        t = np.atleast_1d(np.asarray(t, float))
        cols = [[], [], [], []]
        for piece in self.pieces:
            if isinstance(piece, ca.Function):
                fast = vectorized(piece)            # NumPy on all samples at once
                vals = fast(t) if fast is not None else [
                    np.array(o).ravel() for o in piece.map(len(t))(t[None, :])]
            else:
                vals = [piece(t, nu=k) for k in range(ORDER + 1)]
            for k in range(ORDER + 1):
                cols[k].append(vals[k])
        return tuple(np.column_stack(c) for c in cols)


def trajectory(model: Model, reference: Mapping[str, object] | Trajectory,
               smoothing: float | None = None) -> Trajectory:
    """A Trajectory from {cylinder: expression | number | Input} (every cylinder of the
    model; a cylinder not named keeps its reference-configuration length)."""
    if isinstance(reference, Trajectory):
        return reference
    if not isinstance(reference, Mapping):
        raise InputError("the reference must map cylinder names to expressions of t")
    for name in reference:
        if name not in model.actuator_names:
            coordinate = name in model.coordinate_names
            raise InputError(
                f"unknown cylinder '{name}' in the reference: the cylinders of "
                f"'{model.name}' are {', '.join(model.actuator_names)}"
                + (f" ('{name}' is a coordinate: a reference is a cylinder's length in m, "
                   "as an expression of t)" if coordinate else ""))
    d_ref = model.kinematics(model.mechanism.q_reference)[0]
    pieces, text = [], []
    t = ca.SX.sym("t")
    for i, name in enumerate(model.actuator_names):
        v = as_input(reference.get(name, float(d_ref[i])), f"reference '{name}'",
                     "length" if name in model.mechanism.cylinders else "angle")   # m / rad
        text.append(v.describe())
        if isinstance(v, TableInput):
            if len(v.t) < 6:
                raise InputError(f"reference '{name}': a table needs at least 6 points for a "
                                 "quintic spline")
            spline = (make_smoothing_spline(v.t, v.u, lam=smoothing) if smoothing
                      else make_interp_spline(v.t, v.u, k=5))
            pieces.append(spline)
            continue
        e = [v.to_casadi(t)]
        for _ in range(ORDER):
            e.append(ca.jacobian(e[-1], t))
        pieces.append(ca.Function(f"reference_{name}", [t], e))
    return Trajectory(tuple(model.actuator_names), tuple(pieces), tuple(text))


def check_trajectory(model: Model, t: np.ndarray, d: np.ndarray,
                     every: int = 1) -> None:
    """Raise InputError naming the first time at which d (N, m) leaves a stroke or the
    mechanism is singular or cannot reach it (checked at every ``every``-th sample)."""
    if not np.all(np.isfinite(d)):
        k = int(np.argmin(np.all(np.isfinite(d), axis=1)))
        names = [a for a, x in zip(model.actuator_names, d[k]) if not np.isfinite(x)]
        raise InputError(f"the reference of '{names[0]}' is not finite at t = {t[k]:.6g} s")
    for i, (name, act) in enumerate(model.mechanism.actuators.items()):
        lo, hi = act.s_min, act.s_min + act.stroke
        bad = (d[:, i] < lo) | (d[:, i] > hi)
        if bad.any():
            k = int(np.argmax(bad))
            # a swing drive's d is the slew angle (rad): its range is the coordinate's
            what, unit = (("stroke", "m") if name in model.mechanism.cylinders
                          else ("slew range", "rad"))
            raise InputError(f"the reference of '{name}' leaves its {what} [{lo:.6g}, "
                             f"{hi:.6g}] {unit} at t = {t[k]:.6g} s (d = {d[k, i]:.6g} {unit})")
    if not model.fully_actuated:      # (no actuator-space inverse: the strokes only)
        return
    idx = np.unique(np.r_[np.arange(0, len(t), max(1, every)), len(t) - 1])
    for k in idx:
        try:
            model.from_actuator(d[k], np.zeros(model.n_act))
        except SingularConfigurationError as exc:
            raise InputError(f"the reference passes through a singular or unreachable "
                             f"configuration at t = {t[k]:.6g} s (d = {np.round(d[k], 6)} m): "
                             f"{exc}") from None
