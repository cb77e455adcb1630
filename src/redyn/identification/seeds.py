"""The seed of a random draw (the rig's perturbation and noise, multi-start points, a
design's parameter sets): a whole number in [0, 2^63 - 1], as NumPy's generators take."""

from __future__ import annotations

import numpy as np

from redyn.errors import InputError

MAX_SEED = 2**63 - 1


def check_seed(seed, label: str = "the seed (--seed)") -> int:
    """``seed`` as an int; InputError naming ``label`` for anything else (a negative
    number, a float, a bool), before NumPy's ValueError deep inside a run."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) \
            or not 0 <= seed <= MAX_SEED:
        raise InputError(f"{label} must be a whole number in [0, {MAX_SEED}], got {seed!r}")
    return int(seed)
