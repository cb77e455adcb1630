"""Compiled code reused in-process (plant/reuse.py): a repeated ``redyn.simulate(model)``
builds nothing and gives the same run as a fresh Simulator."""

from __future__ import annotations

import numpy as np

import redyn
from redyn.plant import reuse
from redyn.plant.simulate import valve_inputs
from redyn.plant.system import SystemOptions


def test_repeated_simulate_reuses_plant_and_simulator(forging):
    first = redyn.simulate(forging, duration=1.0)
    second = redyn.simulate(forging, duration=1.0)
    np.testing.assert_array_equal(first.z, second.z)
    assert second.stats["compile_seconds"] == 0.0 and second.stats["prepare_seconds"] == 0.0
    _, built = reuse.simulator(forging, valve_inputs(forging, None), 1e-6, None)
    assert not built
    fresh = redyn.Simulator(redyn.HydraulicSystem(forging), valve_inputs(forging, None),
                            1e-6, None)
    alone = redyn.simulate(forging, duration=1.0, simulator=fresh)
    np.testing.assert_allclose(alone.z, first.z, rtol=0, atol=1e-9 * np.abs(first.z).max())


def test_what_keys_the_reuse(forging):
    base = reuse.plant(forging)
    assert reuse.plant(forging) is base
    assert reuse.plant(forging, options=SystemOptions(coulomb_smoothing=2e-3)) is not base
    a, _ = reuse.simulator(forging, valve_inputs(forging, {"lift": "-3"}), 1e-6, None)
    b, built = reuse.simulator(forging, valve_inputs(forging, {"lift": "-3"}), 1e-6, None)
    c, _ = reuse.simulator(forging, valve_inputs(forging, {"lift": "-3.5"}), 1e-6, None)
    d, _ = reuse.simulator(forging, valve_inputs(forging, {"lift": "-3"}), 1e-7, None)
    assert a is b and not built and c is not a and d is not a
    assert a.plant is c.plant is d.plant is base       # one plant: its compiled forms shared
    r = redyn.simulate(forging, {"lift": "-3.5"}, duration=0.5)
    assert r.u[0, 0] == -3.5


def test_the_simulators_of_a_plant_are_bounded(forging):
    for k in range(reuse.MAX_SIMULATORS + 4):
        reuse.simulator(forging, valve_inputs(forging, {"lift": f"-3 - {k}/100"}), 1e-6, None)
    assert len(reuse.simulators(reuse.plant(forging))) == reuse.MAX_SIMULATORS
