"""Random configurations of a machine, shared by the peer cross-checks and their benchmark
(tests/test_mjcf.py, tests/test_pinocchio.py, benchmarks/bench_peers.py)."""

from __future__ import annotations

from typing import Iterator

import numpy as np


def in_stroke(model, rng: np.random.Generator) -> Iterator[np.ndarray]:
    """Endless q (n,) rad, uniform in the coordinate ranges, keeping only those with every
    cylinder length inside its stroke (rejection sampling).

    Lazy: the caller may draw velocities and forces from the same ``rng`` between two
    configurations, so a seed gives the same states as a loop written out in place.
    """
    mech = model.mechanism
    lo = np.array([c.lower for c in mech.coordinates])
    hi = np.array([c.upper for c in mech.coordinates])
    cyl = [k for k, a in enumerate(mech.actuators) if a in mech.cylinders]   # (a swing: any)
    smin = np.array([a.s_min for a in mech.cylinders.values()])
    smax = smin + np.array([a.stroke for a in mech.cylinders.values()])
    while True:
        q = rng.uniform(lo, hi)
        d = model.kinematics(q)[0][cyl]
        if np.all((d >= smin) & (d <= smax)):
            yield q
