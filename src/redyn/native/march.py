"""The pressure-compensated valve's feedforward march in C (``march.c``), compiled once
(it does not depend on the model: every number is an argument) and cached like every
library; ``control/valve_inverse.py`` calls it, its Python loop the fallback without a
compiler and the independent path of the tests."""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import numpy as np

from redyn.native.cache import shared_library

MARCH_SOURCE = Path(__file__).with_name("march.c")


@functools.lru_cache(maxsize=1)
def _entry():
    text = MARCH_SOURCE.read_text()
    lib = shared_library("redyn_march", text, lambda: text)
    if lib is None:
        return None
    fn = ctypes.CDLL(str(lib)).redyn_march_compensated
    fn.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * 10
    fn.restype = None
    return fn


def available() -> bool:
    """Whether the compiled march can be used (a working C compiler)."""
    return _entry() is not None


def march(t, F, dd, V1, V2, numbers):
    """(P1, P2, S, sign) (N,) each from ``march.c``; numbers = [A1, A2, ct, beta, ps, pt,
    G1, G2, dl, band, dP, P1[0], P2[0]] (SI units); S[0], sign[0] are left at 0. None
    without a compiler."""
    fn = _entry()
    if fn is None:
        return None
    arrays = [np.ascontiguousarray(a, float) for a in (t, F, dd, V1, V2)]
    N = len(arrays[0])
    c = np.ascontiguousarray(numbers, float)
    if c.shape != (13,) or any(a.shape != (N,) for a in arrays):
        raise ValueError("march: inputs of the wrong shape")
    out = [np.zeros(N) for _ in range(4)]
    fn(N, *(a.ctypes.data for a in arrays), c.ctypes.data, *(o.ctypes.data for o in out))
    return tuple(out)
