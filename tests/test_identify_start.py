"""Identification starts where the file says (issue 22, point 5): a machine whose
[experiment] gives both chamber pressures (crane_circuit starts out of balance, so it
moves at once) is fitted from the record's first cap and rod pressures, not from a static
balance it never was in."""

from __future__ import annotations

from pathlib import Path

import pytest

import redyn

CRANE = Path(__file__).parent / "data" / "crane_circuit.toml"


def test_a_record_that_starts_out_of_balance_is_fitted_to_the_noise():
    crane = redyn.load_model(CRANE)
    truth = {"lift.coulomb_friction": 390.0, "lift.viscous_friction": 1600.0}
    m, _ = redyn.synthesize(crane, seed=1, spool=None, duration=1.5, sample_period=0.01,
                            parameters=truth)
    fit = redyn.identify(crane, m, fit=list(truth), starts=1, max_evaluations=20)
    assert fit.chi2_per_dof < 2.0                      # was 38: a start in balance assumed
    for k, se in zip(fit.names, fit.std_errors):
        assert abs(fit.parameters[k] - truth[k]) < 3 * se + 0.02 * truth[k], k
    for a, (pc, pr) in zip(crane.actuator_names, ((8e6, 2e6), (3e6, 4e6))):
        assert fit.nuisance[f"{a}.initial_cap_pressure"] == pytest.approx(pc, rel=0.02)
        assert fit.nuisance[f"{a}.initial_rod_pressure"] == pytest.approx(pr, rel=0.02)
