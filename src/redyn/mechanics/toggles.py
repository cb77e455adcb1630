"""Toggles inside the declared working range, found once per model (issue 23, point 4).

A toggle is where a cylinder's lever on the machine vanishes: J = ∂d/∂q (m, n) loses rank
(``singularity.py``), or a dyad's two links align (its transmission angle is 0). On either
side of it the same cylinder lengths are reached by two configurations, so d → q has two
branches and a cylinder force cannot move the machine through it.

Each coordinate's declared range [lower, upper] is scanned on the line through the
reference configuration (the other coordinates at their references), at ``SAMPLES`` points:

* a sign change of any entry ∂d_i/∂q_c, or of det J (square J), between two samples is
  refined by bisection and kept where J has lost rank there (lever ratio below
  ``SINGULAR``): a crossing of one entry of a J that stays regular is no toggle;
* an interior minimum of a dyad's transmission angle sampled below ``NEAR_TOGGLE_ANGLE``
  is refined by golden section and kept where it falls below ``TOGGLE_ANGLE``.

The result is a tuple of ``Toggle``s (frozen), each naming the coordinate and its value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.mechanics.singularity import NEAR_TOGGLE_ANGLE, SINGULAR, TOGGLE_ANGLE, lever_ratio

#: Samples per coordinate range.
SAMPLES = 241
#: Bisection / golden-section steps (the range over 2**60: to rounding).
STEPS = 60


@dataclass(frozen=True)
class Toggle:
    """A toggle at ``coordinate`` = ``value`` (rad, or m for a sliding coordinate), the
    others at the reference; ``kind`` "cylinder" or "dyad", ``name`` which one."""

    coordinate: str
    index: int
    value: float
    kind: str
    name: str
    lower: float
    upper: float
    unit: str = "deg"

    def shown(self, x: float) -> str:
        return f"{math.degrees(x):.4g} deg" if self.unit == "deg" else f"{x:.4g} m"

    def describe(self) -> str:
        """One sentence naming the coordinate value, in the file's units."""
        what = (f"cylinder {self.name} toggles (its lever dd/dq vanishes and changes sign)"
                if self.kind == "cylinder" else
                f"dyad {self.name} toggles (its transmission angle falls to 0)")
        return (f"{what} at {self.coordinate} = {self.shown(self.value)}, inside the declared "
                f"range [{self.shown(self.lower)}, {self.shown(self.upper)}]: the cylinder "
                "lengths on either side are reached by two configurations (from_actuator "
                "needs a reference there)")


def find_toggles(model) -> tuple[Toggle, ...]:
    """The toggles inside each coordinate's declared range (see the module docstring)."""
    s, mech = model.symbolic, model.mechanism
    n, m = model.n, model.n_act
    if m == 0 or n == 0:
        return ()
    J = s.J
    mu = ca.vertcat(*s.transmission.values()) if s.transmission else ca.SX(0, 1)
    det = ca.det(J) if m == n else ca.SX(0, 1)
    f = ca.Function("toggle_scan", [s.q], [ca.vec(J), det, mu])
    q0 = np.array(mech.q_reference, float)
    J_ref = np.array(model.kinematics(q0)[1])
    dyads = list(s.transmission)
    out: list[Toggle] = []
    for c, coord in enumerate(mech.coordinates):
        lo, hi = float(coord.lower), float(coord.upper)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            continue

        def at(x, c=c):
            q = q0.copy()
            q[c] = x
            Jv, dv, mv = (np.array(v, float).ravel() for v in f(q))
            return Jv.reshape(m, n, order="F"), dv, np.degrees(mv)

        xs = np.linspace(lo, hi, SAMPLES)
        Q = np.tile(q0[:, None], (1, SAMPLES))
        Q[c] = xs
        Jv, dv, mv = (np.array(v, float) for v in f.map(SAMPLES)(Q))
        Js = Jv.reshape(m, n, SAMPLES, order="F")
        lever = {}
        series = [(Js[i, c], ("J", i)) for i in range(m)]
        if m == n:
            series.append((dv[0], ("det", 0)))
        floor = 1e-12 * float(np.max(np.abs(J_ref))) if J_ref.size else 0.0
        for values, tag in series:
            if tag[0] == "J" and not np.max(np.abs(values)) > floor:
                continue                    # (rounding noise of an entry that is 0)
            for k in _sign_changes(values):
                x = _bisect(lambda x, tag=tag: _pick(at(x), tag, c), xs[k], xs[k + 1])
                Jx = at(x)[0]
                if lever_ratio(Jx, J_ref) < SINGULAR and not _near(lever, x, xs):
                    i = int(np.argmin(np.abs(Jx[:, c]))) if tag[0] == "det" else tag[1]
                    lever[x] = Toggle(coord.name, c, float(x), "cylinder", model.actuator_names[i],
                                      lo, hi, coord.display_unit)
        out += lever.values()
        for k, name in enumerate(dyads):
            angle = np.degrees(mv[k])
            for j in range(1, SAMPLES - 1):
                if (angle[j] < NEAR_TOGGLE_ANGLE and angle[j] <= angle[j - 1]
                        and angle[j] < angle[j + 1]):
                    x, value = _golden(lambda x, k=k: at(x)[2][k], xs[j - 1], xs[j + 1])
                    seen = any(t.index == c and abs(t.value - x) <= xs[1] - xs[0] for t in out)
                    if value < TOGGLE_ANGLE and not seen:   # (one toggle seen two ways: once)
                        out.append(Toggle(coord.name, c, float(x), "dyad", name, lo, hi,
                                          coord.display_unit))
    return tuple(out)


def _pick(values, tag, c) -> float:
    Jx, dv, _ = values
    return float(dv[0]) if tag[0] == "det" else float(Jx[tag[1], c])


def _sign_changes(values) -> list[int]:
    """Indices k with a sign change between samples k and k + 1 (exact zeros skipped over:
    the change is put before the next non-zero sample)."""
    v = np.asarray(values, float)
    scale = float(np.max(np.abs(v))) if v.size else 0.0
    if not scale > 0 or not np.all(np.isfinite(v)):
        return []
    nonzero = np.flatnonzero(np.abs(v) > 1e-14 * scale)
    return [int(nonzero[i + 1]) - 1 for i in range(len(nonzero) - 1)
            if np.sign(v[nonzero[i]]) != np.sign(v[nonzero[i + 1]])]


def _near(found: dict, x: float, xs) -> bool:
    return any(abs(x - y) <= xs[1] - xs[0] for y in found)


def _bisect(g, a: float, b: float) -> float:
    ga = g(a)
    for _ in range(STEPS):
        mid = 0.5 * (a + b)
        gm = g(mid)
        if gm == 0:
            return mid
        if (gm > 0) == (ga > 0):
            a, ga = mid, gm
        else:
            b = mid
    return 0.5 * (a + b)


def _golden(g, a: float, b: float) -> tuple[float, float]:
    """(x, g(x)) at the minimum of the unimodal g on [a, b]."""
    r = (math.sqrt(5) - 1) / 2
    x1, x2 = b - r * (b - a), a + r * (b - a)
    g1, g2 = g(x1), g(x2)
    for _ in range(STEPS):
        if g1 < g2:
            b, x2, g2 = x2, x1, g1
            x1 = b - r * (b - a)
            g1 = g(x1)
        else:
            a, x1, g1 = x1, x2, g2
            x2 = a + r * (b - a)
            g2 = g(x2)
    x = 0.5 * (a + b)
    return x, float(g(x))
