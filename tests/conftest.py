"""Fixtures shared by several test modules.

pytest puts this folder on sys.path, so the helper modules beside it (oracle.py,
sampling.py) import directly.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

import redyn

# One compile cache for the workflow tests (synth, identify, validate) and their subprocesses.
SHARED_CACHE = Path(tempfile.gettempdir()) / f"redyn-test-cache-{os.getuid()}"


@pytest.fixture(scope="module")
def shared_cache() -> Path:
    """$REDYN_CACHE set to SHARED_CACHE for the module's tests, restored afterwards."""
    old = os.environ.get("REDYN_CACHE")
    os.environ["REDYN_CACHE"] = str(SHARED_CACHE)
    yield SHARED_CACHE
    if old is None:
        os.environ.pop("REDYN_CACHE", None)
    else:
        os.environ["REDYN_CACHE"] = old


@pytest.fixture(scope="module")
def forging():
    return redyn.load_model("forging_manipulator")


@pytest.fixture(scope="module")
def boom():
    return redyn.load_model("luffing_boom")

