"""The assembly branch σ of a dyad at the reference configuration (DESIGN.md 3b).

A dyad closes in two assemblies (E on either side of the line between its outer pins, or
either intersection of the rod's circle with the slider's line). The file chooses one by
the ``reference_angle`` of one of the dyad's bodies (its x axis at the reference, deg):
the assembly whose body angle is nearest is kept everywhere. A dyad that cannot close at
the reference, a missing hint, and a hint far from both assemblies are ModelFileErrors.
Numbers only: A0, B0, P0, t0 are the positions at the reference configuration.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from redyn.errors import ModelFileError
from redyn.mechanics.dyad import inner_pin_numeric, reach, slide_reach

# A reference_angle this far (deg) from both assemblies is taken for a mistake in the file.
BRANCH_TOLERANCE = 30.0


def _wrap_deg(x: float) -> float:
    return (x + 180.0) % 360.0 - 180.0


def _names(bodies) -> str:
    return f"{bodies[0].name} and {bodies[1].name}"


def check_rrr_reach(source, field, bodies, A0, B0, a, b) -> None:
    """Raise if the RRR dyad cannot close at the reference (|a − b| ≤ |B − A| ≤ a + b)."""
    c, lo, hi = reach(A0, B0, a, b)
    if not lo - 1e-12 <= c <= hi + 1e-12:
        raise ModelFileError(
            f"the loop of {_names(bodies)} cannot close at the reference configuration: its "
            f"outer pins are {c:.6g} m apart, but the two links reach only "
            f"[{lo:.6g}, {hi:.6g}] m", source, field)


def _by_hint(source, field, bodies, angles, note="") -> int:
    """σ whose body angle (``angles[σ][k]`` rad for body k) is nearest the first hint."""
    hints = [(k, bd) for k, bd in enumerate(bodies) if bd.reference_angle is not None]
    if not hints:
        raise ModelFileError(
            f"the dyad {_names(bodies)} closes in two assemblies: give the reference_angle of "
            f"{bodies[0].name} (deg, its x axis at the reference configuration) to choose "
            f"one{note}", source, f"links.{bodies[0].name}")
    k, body = hints[0]
    found = {s: abs(_wrap_deg(math.degrees(angles[s][k] - body.reference_angle)))
             for s in angles}
    sigma = min(found, key=found.get)
    if found[sigma] > BRANCH_TOLERANCE:
        raise ModelFileError(
            f"reference_angle {math.degrees(body.reference_angle):.4g} deg is "
            f"{found[sigma]:.3g} deg from the nearest assembly of {_names(bodies)}: check the "
            "link's frame and the reference configuration", source,
            f"links.{body.name}.reference_angle")
    return sigma


def _phase(v) -> float:
    return math.atan2(v[1], v[0])


def rrr_branch(source, field, bodies, A0, B0, a, b, r1, r2, note="") -> int:
    """σ of an RRR dyad: r1 = E − A on the first body, r2 = B − E on the second (frames)."""
    check_rrr_reach(source, field, bodies, A0, B0, a, b)
    angles = {}
    for sigma in (1, -1):
        E = inner_pin_numeric(A0, B0, a, b, sigma)
        angles[sigma] = (_phase(E - A0) - _phase(r1), _phase(np.asarray(B0) - E) - _phase(r2))
    return _by_hint(source, field, bodies, angles, note)


def rrp_branch(source, field, bodies, A0, P0, t0, a, r1, guide_angle) -> int:
    """σ of an RRP dyad (rod, slider): E = P0 + s t0 with |E − A0| = a; r1 = E − A on the
    rod (its frame); the slider turns with its guide (``guide_angle``, rad)."""
    h, _ = slide_reach(A0, P0, t0, a)
    if not h <= a + 1e-12:
        raise ModelFileError(
            f"the loop of {_names(bodies)} cannot close at the reference configuration: the "
            f"rod's pin is {h:.6g} m from the slider's line, but the rod is only {a:.6g} m "
            "long", source, field)
    w, t0 = np.asarray(A0, float) - np.asarray(P0, float), np.asarray(t0, float)
    angles = {}
    for sigma in (1, -1):
        s = t0 @ w + sigma * math.sqrt(max(a * a - h * h, 0.0))
        E = np.asarray(P0, float) + s * t0
        angles[sigma] = (_phase(E - A0) - _phase(r1), guide_angle)
    # the slider turns with its guide in both assemblies: only the rod's angle chooses
    return _by_hint(source, field, (bodies[0], replace(bodies[1], reference_angle=None)), angles)
