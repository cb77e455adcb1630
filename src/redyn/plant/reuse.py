"""Compiled code reused in-process: one Plant per model and system form, one Simulator per
input form and tolerances, so that a repeated ``simulate(model, ...)`` costs what a run
with a reused ``Simulator`` costs.

Building a ``HydraulicSystem`` (the symbolic eq. 33) and a ``Simulator`` (the
right-hand side with its inputs, the integrator's library loaded) takes about 0.1 s; a
run of the paper's experiment about 20 ms. ``plant(model, ...)`` keeps the Plant of each
(model, coordinates, options, compile), ``simulator(...)`` the Simulator of each (inputs,
rtol, atol, method) on it; the plants are held by their model (``Model.attached``), the
simulators by their plant (``Plant.attached``), so both go with the model — not in a
global dict keyed weakly by the model, whose values (a plant refers to its system, which
refers to the model) would keep every model alive. The simulators of one plant are
bounded (``MAX_SIMULATORS``, least recently used out).
Inputs that cannot be hashed (or tables, equal only to themselves) get a new Simulator
on the reused Plant, which still keeps their compiled forms. Thread-safe.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

from redyn.plant.compile import Plant
from redyn.plant.simulator import Simulator
from redyn.plant.system import HydraulicSystem

MAX_SIMULATORS = 16
_PLANTS = "reuse.plants"            # Model.attached[_PLANTS]: {key: Plant}
_SIMULATORS = "reuse.simulators"    # Plant.attached[_SIMULATORS]: OrderedDict {key: Simulator}
_LOCK = threading.RLock()


def plant(model, coordinates: str | None = None, options=None, compile: bool = True) -> Plant:
    """The Plant of ``HydraulicSystem(model, coordinates, options)``, built once."""
    key = (coordinates, options, bool(compile))
    with _LOCK:
        plants = model.attached.setdefault(_PLANTS, {})
        if key not in plants:
            plants[key] = Plant(HydraulicSystem(model, coordinates, options), compile)
        return plants[key]


def simulator(model, inputs: list, rtol: float, atol: float | None,
              coordinates: str | None = None, options=None, compile: bool = True,
              method: str | None = None) -> tuple[Simulator, bool]:
    """(``Simulator(plant(model, ...), inputs, rtol, atol, compile, method=method)``, whether
    it was built now): reused for equal inputs (``Input`` equality), tolerances, method."""
    p = plant(model, coordinates, options, compile)
    key = (tuple(inputs), rtol, atol, method)
    try:
        hash(key)
    except TypeError:
        return Simulator(p, inputs, rtol, atol, compile, method=method), True
    with _LOCK:
        cache = simulators(p)
        sim = cache.get(key)
        if sim is not None:
            cache.move_to_end(key)
            return sim, False
    sim = Simulator(p, inputs, rtol, atol, compile, method=method)   # (outside the lock)
    with _LOCK:
        cache[key] = sim
        while len(cache) > MAX_SIMULATORS:
            cache.popitem(last=False)
    return sim, True


def simulators(plant: Plant) -> OrderedDict:
    """The Simulators kept on ``plant`` ({(inputs, rtol, atol, method): Simulator}, least
    recently used first; at most ``MAX_SIMULATORS``)."""
    with _LOCK:
        return plant.attached.setdefault(_SIMULATORS, OrderedDict())
