"""Zero dead volumes: a chamber without dead volume must never empty over the working range
of the coordinates (its volume A x would reach 0 and its pressure rate 1/V diverge).

The cylinders' reach (shortest and longest length over the range, ``reach``) is computed
once per model; ``check_strokes`` checks the file's dead volumes against it at load (a
ModelFileError naming the file and the field), ``check_dead_volumes`` those of a parameter
vector (an InputError naming the parameter).
"""

from __future__ import annotations

import weakref

import casadi as ca
import numpy as np

from redyn.errors import InputError, ModelFileError

#: The least stroke [m] a chamber with zero dead volume keeps over the working range.
EMPTY_MARGIN = 1.0e-3
_REACH: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def reach(model) -> tuple[np.ndarray, np.ndarray] | None:
    """(d_min, d_max) (m,) m of every cylinder over the coordinates' working range, sampled
    on a grid (17 points per coordinate for n <= 3, then fewer; corners included), or
    None where no configuration of the grid could be evaluated. Cached per model."""
    if model in _REACH:
        return _REACH[model]
    mech, s, n = model.mechanism, model.symbolic, model.mechanism.n
    per = 17 if n <= 3 else (9 if n == 4 else 5)
    axes = [np.linspace(c.lower, c.upper, per) for c in mech.coordinates]
    Q = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, n)
    D = np.array(ca.Function("d", [s.q], [s.d]).map(len(Q))(Q.T)).T
    D = D[np.all(np.isfinite(D), axis=1)]
    out = (D.min(axis=0), D.max(axis=0)) if len(D) else None
    _REACH[model] = out
    return out


def _left(model, i: int, side: str, act) -> float | None:
    """The stroke [m] the cylinder keeps from the end where its ``side`` chamber empties
    (negative: the range takes it past that end), or None without a reach."""
    r = reach(model)
    if r is None:
        return None
    return r[0][i] - act.s_min if side == "cap" else act.s_min + act.stroke - r[1][i]


def _why(side: str, left: float) -> str:
    end = "retracted" if side == "cap" else "extended"
    where = (f"leaves its stroke by {-left * 1e3:.4g} mm past its {end} end" if left < 0 else
             f"comes within {left * 1e3:.4g} mm of its {end} end")
    return (f"the {side} chamber empties: over the coordinates' working range the cylinder "
            f"{where} (a zero dead volume needs at least {EMPTY_MARGIN * 1e3:g} mm there)")


def _zero(mech, values=None):
    """(index, name, side) of every dead volume that is 0 (of the file, or of values)."""
    for i, (name, act) in enumerate(mech.actuators.items()):
        if act.hydraulics is None:
            continue
        for side in ("cap", "rod"):
            v = (getattr(act.hydraulics, f"dead_volume_{side}") if values is None
                 else values.get(f"{name}.dead_volume_{side}"))
            if v == 0:
                yield i, name, side


def check_strokes(model) -> None:
    """Raise ModelFileError naming the file and the field for a zero dead volume of the
    model file on a chamber that empties over the working range."""
    mech = model.mechanism
    for i, name, side in _zero(mech):
        field = f"actuators.{name}.dead_volume_{side}"
        left = _left(model, i, side, mech.actuators[name])
        if left is None:
            raise ModelFileError("a zero dead volume needs the cylinder's reach over the "
                                 "working range, which could not be evaluated", mech.source,
                                 field)
        if left < EMPTY_MARGIN:
            raise ModelFileError(f"is zero, but {_why(side, left)}; give the dead volume or "
                                 "narrow the range", mech.source, field)


def check_dead_volumes(model, values) -> None:
    """Raise InputError naming the parameter for a dead volume of ``values`` (name ->
    float, e.g. set through --param or a sweep) that is 0 on a chamber that empties."""
    mech = model.mechanism
    for i, name, side in _zero(mech, values):
        if name not in mech.cylinders:       # a swing drive: a motor's lines, no stroke
            raise InputError(f"parameter '{name}.dead_volume_{side}' is zero, but it is the "
                             f"volume of the lines between valve and motor of swing drive "
                             f"'{name}' (its port's pressure rate divides by it); give it a "
                             "positive volume")
        left = _left(model, i, side, mech.actuators[name])
        if left is None or left < EMPTY_MARGIN:
            why = ("the cylinder's reach over the working range could not be evaluated"
                   if left is None else _why(side, left))
            raise InputError(f"parameter '{name}.dead_volume_{side}' is zero, but {why}; "
                             "give it a positive dead volume")
