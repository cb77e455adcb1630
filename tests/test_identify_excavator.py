"""Identification and validation on the excavator (three cylinders, one through the bucket
four-bar): ``synthesize`` → ``identify`` → ``validate`` end to end on a short record.

The rig here has the model's own structure (no spool dynamics: ``spool=None``), its
parameters perturbed by up to ±30 % (seed 1), positions and pressures with the rig's
noise, 4 s of the excavator's digging cycle. Every parameter that ``identify`` certifies
(identifiable: determined to ±5 % at 2σ) must be within twice that tolerance of the rig's
truth; the validation runs on the identified values and gives finite metrics.
"""

from __future__ import annotations

import numpy as np
import pytest

import redyn

FIT = [f"{a}.{p}" for a in ("boom", "arm", "bucket")
       for p in ("coulomb_friction", "viscous_friction")]


@pytest.fixture(scope="module")
def record():
    m, true = redyn.synthesize("excavator", seed=1, duration=4.0, spool=None)
    return m, true


def test_identify_and_validate_the_excavator(record):
    m, true = record
    fit = redyn.identify("excavator", m, fit=FIT, starts=1)
    certified = [n for n, ok in zip(fit.names, fit.identifiable) if ok]
    for n, v, ok in zip(fit.names, fit.values, fit.identifiable):
        print(f"{n:28s} {v:.5g} (true {true[n]:.5g}) identifiable {bool(ok)}")
    for n in certified:
        assert abs(fit.parameters[n] - true[n]) <= 2 * 0.05 * abs(true[n]), n
    v = redyn.validate("excavator", m, parameters=fit.parameters)
    assert np.isfinite(v.max_position_error_percent)
    assert v.d_model.shape == v.d_measured.shape
