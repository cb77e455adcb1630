"""Garbage that used to be accepted, and runs too large to start: each is refused with a
clear error naming where (the file and field, the input, the limit), before any long work;
an interrupted run keeps what it computed."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import InputError, ModelFileError, SimulationError
from redyn.io.load import model_path
from redyn.plant.simulator import Simulator

FORGING = Path(model_path("forging_manipulator")).read_text(encoding="utf-8")


def load_text(tmp_path, text):
    path = tmp_path / "machine.toml"
    path.write_text(text, encoding="utf-8")
    return redyn.load_model(str(path)), str(path)


def refused(tmp_path, text, field, *words):
    path = tmp_path / "machine.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ModelFileError) as info:
        redyn.load_model(str(path))
    message = str(info.value)
    assert str(path) in message and f"field '{field}'" in message, message
    for w in words:
        assert w in message, message
    return message


def test_a_truncated_file_is_not_an_empty_machine(tmp_path):
    refused(tmp_path, FORGING[:FORGING.index("[links.rocker_GF]")], "links", "at least one link")


def test_an_empty_name(tmp_path):
    refused(tmp_path, FORGING.replace('name = "forging_manipulator"', 'name = ""'),
            "model.name", "must not be empty")


def test_a_parameter_named_like_a_coordinate(tmp_path):
    text = FORGING.replace("l1 = 1.2 ", "theta2 = 1.2\nl1 = 1.2 ")
    refused(tmp_path, text, "coordinates.theta2", "name of a parameter")


def test_a_number_that_is_an_infinite_expression(tmp_path):
    text = FORGING.replace("l4 = 0.7 ", 'l4 = "1/0" ')
    refused(tmp_path, text, "parameters.l4", "1/0", "not finite")


def test_nan_angle_and_a_point_at_1e300(tmp_path):
    refused(tmp_path, FORGING.replace("points = { H = [0.0, 0.0], I = [-0.424264, 0.424264] }",
                                      "points = { H = [0.0, 0.0], I = [nan, 0.424264] }"),
            "links.link_HI.points.I[0]")
    refused(tmp_path, FORGING.replace("Q = [0.30, -1.65]", "Q = [1e300, -1.65]"),
            "points.Q[0]", "beyond")


@pytest.fixture(scope="module")
def forging():
    return redyn.load_model("forging_manipulator")


def test_a_boolean_is_not_a_voltage(forging):
    with pytest.raises(InputError, match="input 'lift'.*True"):
        redyn.simulate(forging, inputs={"lift": True}, duration=0.1)


@pytest.mark.parametrize("kwargs, words", [
    ({"duration": 2e5, "output_period": 10.0}, "longer than"), ({"duration": 1e300}, "samples"),
    ({"duration": 1e5}, "samples"),
    ({"duration": 12.0, "output_period": 1e-9}, "samples")])
def test_runs_beyond_the_limits_are_refused_before_they_allocate(forging, kwargs, words):
    start = time.perf_counter()
    with pytest.raises(InputError, match=words):
        redyn.simulate(forging, **kwargs)
    assert time.perf_counter() - start < 5.0     # refused before the run, not after


def test_ctrl_c_keeps_the_partial_result(forging, monkeypatch):
    sim = Simulator(redyn.HydraulicSystem(forging),
                    redyn.plant.simulate.valve_inputs(forging, None), 1e-6, None)
    real, calls = sim.step, []

    def step(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)
    monkeypatch.setattr(sim, "step", step)
    with pytest.raises(SimulationError, match="interrupted at t = 15") as info:
        redyn.simulate(forging, duration=40.0, simulator=sim)
    r = info.value.result
    assert r.status == "interrupted" and r.t[-1] == pytest.approx(15.0)
    assert np.all(np.isfinite(r.d))
