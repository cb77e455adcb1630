"""The closed loop's run checks are ``simulate``'s (plant/simulate.py ``positive``,
``check_tolerances``): the same words for the same mistakes, refused before anything is
built (no plant compiled here)."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.control.closed_loop import simulate_closed_loop
from redyn.errors import InputError
from redyn.plant.simulate import check_run


@pytest.fixture(scope="module")
def forging():
    return redyn.load_model("forging_manipulator")


@pytest.mark.parametrize("kwargs, simulate_args", [
    ({"duration": -0.5}, (-0.5, 0.01)),
    ({"duration": float("nan")}, (float("nan"), 0.01)),
    ({"duration": True}, (True, 0.01)),
    ({"duration": 0.1, "rtol": 0.0}, (0.1, 0.01, 0.0)),
    ({"duration": 0.1, "rtol": 1.0}, (0.1, 0.01, 1.0)),
    ({"duration": 0.1, "rtol": "1e-6"}, (0.1, 0.01, "1e-6")),
    ({"duration": 0.1, "atol": -1e-8}, (0.1, 0.01, None, -1e-8)),
    ({"duration": 0.1, "atol": np.inf}, (0.1, 0.01, None, np.inf)),
])
def test_the_closed_loop_refuses_as_simulate_does(forging, kwargs, simulate_args):
    with pytest.raises(InputError) as expected:
        check_run(*simulate_args)
    with pytest.raises(InputError) as got:
        simulate_closed_loop(forging, "pi", 1e-3, **kwargs)
    assert str(got.value) == str(expected.value)


def test_the_control_period_in_simulates_words(forging):
    with pytest.raises(InputError, match=r"^the control period must be a positive number of "
                                         r"seconds, got -0.001$"):
        simulate_closed_loop(forging, "pi", -1e-3, duration=0.1)
