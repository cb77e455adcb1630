"""What redyn caches per model or per plant goes with it: no cache keyed weakly by an object
holds, in its values, a path back to that object (which would keep it alive for good).

``plant.reuse`` keeps a model's plants for as long as the model lives (a repeated
``simulate(model)`` compiles nothing); a plant it does not hold, and a model nobody holds,
are freed once dropped — after a closed loop (built-in and Python controllers), a
feedforward, a trim and a linearization too.
"""

from __future__ import annotations

import gc
import weakref

import numpy as np

import redyn
from redyn.control import feedforward, linearize, simulate_closed_loop, trim
from redyn.control.linearize import WARM_CALLS
from redyn.plant import reuse
from redyn.plant.compile import Plant
from redyn.plant.system import HydraulicSystem

MODEL = "luffing_boom"           # one cylinder: the cheapest built-in machine


def _everything(model, plant=None):
    """Run what caches per model, system or plant: closed loops (compiled and Python
    controllers), an open-loop run, a feedforward, a trim, linearizations."""
    simulate_closed_loop(model, "pi", 1e-3, duration=0.02, plant=plant)
    simulate_closed_loop(model, lambda t, y: y.u_ff, 1e-3, duration=0.02, plant=plant,
                         with_feedforward=True)
    if plant is None:
        redyn.simulate(model, duration=0.02)
        d0 = model.to_actuator(model.mechanism.q_reference, np.zeros(model.n))[0]
        feedforward(model, {a: float(d) for a, d in zip(model.actuator_names, d0)},
                    duration=0.02)
        system = reuse.plant(model).system
        op = trim(system, d0)
        for _ in range(WARM_CALLS + 2):                 # (its compiled path too)
            linearize(system, op.z, op.u)


def _freed(ref: weakref.ref) -> bool:
    gc.collect()
    return ref() is None


def test_a_plant_that_ran_closed_loops_is_freed_when_dropped():
    model = redyn.load_model(MODEL)
    plant = Plant(HydraulicSystem(model))              # not reuse's: nobody else holds it
    _everything(model, plant)
    dead = weakref.ref(plant)
    del plant
    assert _freed(dead), gc.get_referrers(dead())
    assert model.n_act == 1                            # (the model itself still in use)


def test_a_model_and_the_plants_reuse_keeps_for_it_go_together():
    model = redyn.load_model(MODEL)
    _everything(model)
    plant = weakref.ref(reuse.plant(model))
    gc.collect()
    assert plant() is reuse.plant(model)               # kept while the model lives
    again = redyn.simulate(model, duration=0.02)
    assert again.stats["compile_seconds"] == 0.0       # (reused: nothing built again)
    del again
    model = weakref.ref(model)
    assert _freed(model) and _freed(plant)
