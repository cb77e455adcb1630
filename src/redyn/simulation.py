"""``redyn.simulate``: open loop (valve inputs as functions of time) or closed loop (a
controller sampled every control period), one entry point above both.

The open-loop run is ``plant.simulate.simulate``; with ``controller=`` the run is
``closed_loop.simulate_closed_loop`` (both on the model's plant reused in-process,
``plant.reuse``: a repeated call compiles nothing). This module sits above
``redyn.plant`` and ``redyn.control``, which import nothing from it; it imports the
closed loop when one is asked for, so that ``import redyn`` does not load redyn.control's
SciPy dependencies (interpolation, optimization).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from redyn.errors import InputError
from redyn.mechanics.model import Model
from redyn.plant.result import SimulationResult
from redyn.plant.simulate import DEFAULT_RTOL
from redyn.plant.simulate import simulate as open_loop
from redyn.plant.simulator import Simulator
from redyn.plant.system import SystemOptions

if TYPE_CHECKING:      # (redyn.control and its SciPy imports load with the first closed loop)
    from redyn.control.result import ClosedLoopResult

_CLOSED_LOOP_ONLY = ("control_period", "reference", "noise", "quantization")
DEFAULT_OUTPUT_PERIOD = 0.01


def simulate(model: Model, inputs: Mapping[str, object] | None = None,
             duration: float | None = None, rtol: float | None = None,
             atol: float | None = None,
             *, output_period: float = DEFAULT_OUTPUT_PERIOD, initial_q=None, initial_rod_pressure=None,
             z0=None, parameters: Mapping[str, float] | None = None,
             coordinates: str | None = None, options: SystemOptions | None = None,
             compile: bool = True, method: str | None = None,
             progress: Callable[[float], None] | None = None,
             simulator: Simulator | None = None, controller=None,
             control_period: float | None = None, reference: Mapping[str, object] | None = None,
             noise: Mapping[str, float] | None = None,
             quantization: Mapping[str, float] | None = None,
             seed: int = 0) -> SimulationResult | ClosedLoopResult:
    """Simulate the machine with its hydraulic drives; defaults are the model's experiment.

    Without a controller: the valve ``inputs`` as functions of time (see
    ``redyn.plant.simulate.simulate`` for every argument). With one: a closed loop.
    controller: "pi", "model-based", a built-in controller instance (compiled into the
    plant's library: the whole run in C) or a callable controller(t, y) -> u (m,) V with y
    a ``redyn.control.Measured`` (d, ḋ, p_cap, p_rod, d_ref, ḋ_ref, u_ff); it is called
    every control_period (s; required) and its u is held over the period. reference:
    {cylinder: expression of t | number | Input} (m; default: hold the initial lengths);
    noise, quantization: {"d" | "ddot" | "p_cap" | "p_rod": standard deviation, step} of
    the measured signals (SI units), seeded by seed. output_period (s): a multiple of
    control_period (the default: 10 ms or the control period, whichever is longer). z0:
    the initial state (default: the file's, or trimmed at the reference's start; see
    ``control.closed_loop.simulate_closed_loop``). Returns a ``ClosedLoopResult`` (the
    series plus d_ref and the tracking error);
    a controller that raises or returns a wrong shape or a non-finite value stops the run
    with a SimulationError naming the time, its ``result`` the run up to there.
    """
    if controller is None:
        given = [k for k, v in zip(_CLOSED_LOOP_ONLY, (control_period, reference, noise,
                                                       quantization)) if v is not None]
        if given:
            raise InputError(f"{', '.join(given)} need a controller (controller=\"pi\", "
                             "\"model-based\" or a callable)")
        return open_loop(model, inputs, duration, rtol, atol, output_period=output_period,
                         initial_q=initial_q, initial_rod_pressure=initial_rod_pressure,
                         z0=z0, parameters=parameters, coordinates=coordinates,
                         options=options, compile=compile, method=method, progress=progress,
                         simulator=simulator)
    refused = [name for name, bad in (
        ("inputs", inputs is not None), ("simulator", simulator is not None),
        ("initial_q", initial_q is not None),
        ("initial_rod_pressure", initial_rod_pressure is not None),
        ("progress", progress is not None), ("compile=False", not compile),
        ("method", method not in (None, "bdf")),
        ("coordinates", coordinates is not None
         and coordinates != ("actuator" if model.fully_actuated else "joint"))) if bad]
    if refused:
        raise InputError(f"a closed loop takes its inputs from the controller and runs "
                         f"redyn's compiled BDF in the machine's own coordinates (actuator "
                         f"space when fully actuated, else joint space): {', '.join(refused)} "
                         "cannot be given with a controller (give z0 for the initial state)")
    if control_period is None:
        raise InputError("a controller needs control_period (s), e.g. 1e-3")
    if output_period == DEFAULT_OUTPUT_PERIOD:      # the default: the nearest multiple
        output_period = None
    from redyn.control.closed_loop import simulate_closed_loop   # (SciPy's, when first used)
    return simulate_closed_loop(
        model, controller, control_period, reference, duration, z0=z0,
        parameters=parameters, options=options, noise=noise, quantization=quantization,
        seed=seed, rtol=DEFAULT_RTOL if rtol is None else rtol, atol=atol,
        output_period=output_period)
