"""What a repeated closed-loop run would compute again in Python, remembered (issue 27).

A closed loop's whole call was ~1.5x its C loop on the forging manipulator (12 s at
1 kHz). Per call, under cProfile: parsing and differentiating the reference (6 ms),
evaluating it on the samples and checking it against the strokes and singular
configurations (8 ms), the feedforward march (model-based, 40 ms), the valve numbers
(3 ms), the file's initial state (2 ms), the nominal parameters (1.6 ms). Each depends
only on the model, the reference, the samples and the parameter vector, so a run with
the same ones reuses them:

* ``reference_key``: a key of a reference made of numbers and expressions (a table reads
  a file, which may change between runs: never remembered);
* ``remembered(cache, key, owner, make)``: make() once per key, for as long as ``owner``
  (the model) is the same object; the arrays it returns are read-only.

The cache is the ``_Loop``'s (one per compiled plant, ``closed_loop.py``), bounded as its
starts and tunings are.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from redyn.control.trajectory import check_trajectory, trajectory

#: entries of a loop's cache before it is emptied (starts, tunings and preparations)
MAX_ENTRIES = 64


def reference_key(reference) -> tuple | None:
    """A hashable key of ``reference`` ({cylinder: number | expression}), or None when it
    holds anything else (a table, an Input, a Trajectory: then nothing is remembered)."""
    if not isinstance(reference, Mapping):
        return None
    items = []
    for k, v in reference.items():
        if not isinstance(k, str):
            return None
        if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
                v, (bool, np.bool_)):
            items.append((k, "number", float(v)))
        elif isinstance(v, str) and "table" not in v.lower():
            items.append((k, "expression", v))
        else:
            return None
    return tuple(sorted(items))


def frozen(x):
    """x with every NumPy array in it (a tuple's items) a read-only copy (an array that
    make() shares with its other users stays theirs, writeable)."""
    if isinstance(x, tuple):
        return tuple(frozen(v) for v in x)
    if isinstance(x, np.ndarray):
        x = x.copy()
        x.setflags(write=False)
    return x


def remembered(cache: dict, key: tuple | None, owner, make: Callable):
    """make() (its arrays read-only), once per ``key`` while ``owner`` is the same object;
    a key of None: make() each time. An exception of make() is not remembered."""
    if key is None:
        return make()
    hit = cache.get(key)
    if hit is not None and hit[0] is owner:
        return hit[1]
    value = frozen(make())
    if len(cache) > MAX_ENTRIES:
        cache.clear()
    cache[key] = (owner, value)
    return value


def sampled_reference(model, reference, t_k, T: float):
    """(Trajectory, d_ref, ḋ_ref (N + 1, m)) of ``reference`` on the samples t_k, checked
    against the strokes and singular configurations (every 10 ms)."""
    traj = trajectory(model, reference)
    d_ref, dd_ref, _, _ = traj.evaluate(t_k)
    check_trajectory(model, t_k, d_ref, every=max(1, round(0.01 / T)))
    return traj, d_ref, dd_ref
