"""One failure, one outcome (issue 23, point 5): an input that becomes non-finite mid-run
ends the run as "failed" with its partial result and the reason, whatever the integrator
met first — never a bare ExpressionError that drops what was computed."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.errors import ExpressionError, SimulationError
from redyn.plant.inputs import parse_input


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("forging_manipulator")


@pytest.mark.parametrize("text, bad", [("-4 + 1/(1.5 - t)", 1.5), ("-4 + sqrt(1.505 - t)", 1.51),
                                       ("-4 + log(1.5 - t)", 1.5)])
def test_an_input_that_becomes_non_finite_keeps_the_run_up_to_there(model, text, bad):
    with pytest.raises(SimulationError) as info:
        redyn.simulate(model, inputs={"lift": text}, duration=2.0)
    r = info.value.result
    assert r is not None and r.status == "failed"
    assert r.t[-1] < bad and r.t[-1] == pytest.approx(bad - 0.01)
    assert info.value.t == r.t[-1]
    assert "input 'lift'" in r.message and f"t = {bad:g}" in r.message
    assert str(info.value) == r.message
    for series in (r.t, r.u, r.d, r.ddot, r.p_cap, r.p_rod, r.q):
        assert len(series) == len(r.t) and np.all(np.isfinite(series))
    # the same run to just before the bad time succeeds with the same samples
    ok = redyn.simulate(model, inputs={"lift": text}, duration=float(r.t[-1]))
    assert ok.status == "ok" and np.allclose(ok.d, r.d, rtol=1e-6, atol=1e-9)


def test_an_input_not_finite_at_the_start_is_an_expression_error(model):
    with pytest.raises(ExpressionError, match="t = 0"):
        redyn.simulate(model, inputs={"lift": "1/t"}, duration=0.5)


def test_evaluate_until_against_sample_by_sample():
    from redyn.plant.inputs import evaluate_until

    t = np.linspace(0, 3, 301)
    inputs = [parse_input("sin(t)", "a"), parse_input("1/(2 - t) + sqrt(2.5 - t)", "b"),
              parse_input("log(2.9 - t)", "c")]
    U, reason = evaluate_until(inputs, t)
    finite = [all(np.isfinite(_safe(i, x)) for i in inputs) for x in t]
    k = finite.index(False)
    assert U.shape == (k, 3) and t[k] == pytest.approx(2.0)
    assert reason.startswith("b: ") and "at t = 2" in reason
    assert np.allclose(U[:, 0], np.sin(t[:k]))
    U, reason = evaluate_until(inputs[:1], t)
    assert U.shape == (301, 1) and reason == ""


def _safe(inp, x):
    try:
        return float(inp.evaluate(np.array([x]))[0])
    except redyn.errors.RedynError:
        return np.nan


def test_in_a_sweep_the_same_failure_is_failed_with_its_series(model):
    r = redyn.sweep(model, parameters={"c": [0.5, 5.0]}, inputs={"lift": "-4 + 1/(c - t)"},
                    duration=1.0, workers=0, series=True, reference=False)
    assert list(r.status) == ["failed", "ok"]
    assert "t = 0.5" in r["message"][0] and "input 'lift'" in r["message"][0]
    kept = ~np.isnan(r.d[0, :, 0])
    assert r.t[kept][-1] == pytest.approx(0.49) and np.all(np.isfinite(r.d[1]))
    alone = redyn.simulate(model, inputs={"lift": "-4 + 1/(0.5 - t)"}, duration=0.49)
    assert np.allclose(r.d[0][kept], alone.d, rtol=1e-6, atol=1e-9)
