"""Simulating the electro-hydraulic machine: ``simulate``, the valve inputs of a run.

The state-space model of ``system.HydraulicSystem`` is stiff (β_e/V is large), so it is
integrated by a variable-order BDF with the exact Jacobian (``simulator.Simulator``):
redyn's own, in C, compiled together with the right-hand side so that the whole run stays
in native code; or CVODES through CasADi (``method="cvodes"``, and the fallback without a
C compiler). Compiled libraries are cached on disk (``native/cache.py``), so a second run
of the same model and inputs starts at once.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import replace
from typing import Callable, Mapping

import numpy as np

from redyn.errors import ExpressionError, InputError, SimulationError
from redyn.mechanics.model import Model
from redyn.plant import reuse
from redyn.plant.brake_events import BrakeRun, switched
from redyn.plant.events import column_major, simulation_warnings
from redyn.plant.initial_state import initial_state
from redyn.plant.inputs import Input, as_input, evaluate_until
from redyn.plant.result import DERIVED_SERIES, SimulationResult, supply_series
from redyn.plant.simulator import MIN_RTOL, WALL_LIMIT_REACHED, Simulator, StepFailure
from redyn.plant.system import SystemOptions

CHUNK_SECONDS = 15.0   # simulated seconds per integrator call (progress granularity)
MAX_SAMPLES = 2e6      # most output samples of a run (each ~0.4 kB for two cylinders: 0.8 GB)
MAX_DURATION = 1e5     # s of simulated time in one run (a day; ~1 min of wall time)

#: The relative tolerance of every simulation unless asked otherwise (``simulate``,
#: ``validate``, the command line); error control on the scaled state (m, 0.1 m/s, MPa).
DEFAULT_RTOL = 1e-6


def valve_inputs(model: Model, inputs: Mapping[str, object] | None) -> list[Input]:
    """One Input per cylinder, in the model's order: the given ones (cylinder name ->
    expression of t, number in V, or Input), else the model's experiment, else 0 V."""
    exp = model.mechanism.experiment
    if inputs is not None and not isinstance(inputs, Mapping):
        raise InputError(f"inputs must be a mapping {{cylinder: expression, number or "
                         f"Input}}, got {type(inputs).__name__}")
    given = dict(inputs or {})
    for name in given:
        if name not in model.actuator_names:
            raise InputError(f"unknown input '{name}': the cylinders of '{model.name}' are "
                             f"{', '.join(model.actuator_names)}")
    out = []
    for name in model.actuator_names:
        v = given.get(name)
        if v is None:
            v = exp.inputs.get(name, "0") if exp else "0"
        out.append(as_input(v, f"input '{name}'"))
    return out


def simulate(model: Model, inputs: Mapping[str, object] | None = None,
             duration: float | None = None, rtol: float | None = None,
             atol: float | None = None,
             *, output_period: float = 0.01, initial_q=None, initial_rod_pressure=None,
             z0=None, parameters: Mapping[str, float] | None = None,
             coordinates: str | None = None, options: SystemOptions | None = None,
             compile: bool = True, method: str | None = None,
             progress: Callable[[float], None] | None = None,
             simulator: Simulator | None = None,
             wall_limit: float | None = None) -> SimulationResult:
    """Simulate the machine with its hydraulic drives; defaults are the model's experiment
    (for the forging manipulator: the paper's section V.C validation run).

    inputs: cylinder name -> expression of t (str), number (V) or ``Input``.
    duration (s), rtol, atol (on the scaled state: m, 0.1 m/s, MPa; rtol default
    ``DEFAULT_RTOL``, atol default rtol; with a ``simulator`` its own, and those given
    apply to this run), output_period (s). The initial state is ``plant.initial_state``'s
    rule: the full state z0, else the file's initial_pressures, else rest in static
    balance at initial_q (rad; default the experiment's), the non-holding chambers at
    initial_rod_pressure (Pa; default the file's, else 2 MPa). parameters:
    overrides by name (see ``HydraulicSystem.parameter_names``). method: "bdf" (redyn's
    native BDF, the default with a C compiler) or "cvodes". progress(fraction) is called
    for long runs. wall_limit (s): the run stops (failed, with what it computed) once
    it has integrated this long (checked between the native integrator's calls and
    every few CVODES outputs). Returns plain data (every series and the warnings computed); on an
    integrator failure raises SimulationError carrying the partial result.
    """
    exp = model.mechanism.experiment
    duration = duration if duration is not None else (exp.duration if exp else None)
    check_run(duration, output_period, rtol, atol)
    if wall_limit is not None:
        positive("the wall-time limit", wall_limit, "s")

    tolerances = {}            # this run's, when they differ from the Simulator's own
    built = True               # (a Simulator reused in-process compiled nothing for this run)
    if simulator is None:      # (reused in-process for the same model, form and inputs)
        simulator, built = reuse.simulator(model, valve_inputs(model, inputs),
                                           DEFAULT_RTOL if rtol is None else rtol, atol,
                                           coordinates, options, compile, method)
    elif (inputs is not None or coordinates is not None or options is not None
          or method is not None):
        raise InputError("inputs, coordinates, options and method belong to the Simulator "
                         "when one is given")
    elif rtol is not None or atol is not None:
        r = simulator.rtol if rtol is None else rtol
        a = atol if atol is not None else (r if rtol is not None else simulator.atol)
        if (r, a) != (simulator.rtol, simulator.atol):
            tolerances = {"rtol": r, "atol": a}
    system = simulator.system
    p = system.parameter_vector(parameters)
    # the one rule of plant/initial_state.py: z0, the file's pressures, or the balance
    z0 = initial_state(system, p, q=initial_q, z0=z0, back_pressure=initial_rod_pressure).z

    # Samples every output_period, and the end of the run exactly.
    n_out = int(math.floor(duration / output_period * (1 + 1e-12)))
    t = np.arange(n_out + 1) * output_period
    if t[-1] < duration * (1 - 1e-12):
        t = np.append(t, duration)
    t[-1] = duration
    per_chunk = max(1, int(CHUNK_SECONDS / output_period))
    xs = z0 / simulator.scale
    chunks = [xs[None, :]]       # scaled states, one (k, n_z) block per integrator call
    start = time.perf_counter()
    deadline = None if wall_limit is None else start + wall_limit
    status, message, notes = "ok", "", []
    brake = BrakeRun(simulator, p) if switched(system, parameters) else None

    def integrate(x0s, pv, t0, grid):
        return simulator.step(x0s, pv, t0, grid, notes, deadline=deadline, **tolerances)

    for k in range(0, len(t) - 1, per_chunk):
        seg = t[k:k + per_chunk + 1]
        try:
            if deadline is not None and time.perf_counter() > deadline:
                raise StepFailure(np.zeros((0, system.n_z)), seg[0],
                                  WALL_LIMIT_REACHED)
            X = (brake.step(xs, seg, integrate) if brake is not None
                 else integrate(xs, p, seg[0], seg - seg[0]))
        except KeyboardInterrupt:            # Ctrl-C: keep what was computed
            status, message = "interrupted", f"interrupted at t = {seg[0]:.6g} s"
            break
        except StepFailure as fail:
            chunks += [np.reshape(fail.x, (-1, system.n_z))]
            status = "failed"
            last = chunks[-1][-1] if len(fail.x) else xs
            t_last = seg[len(fail.x)]
            message = (f"stopped at t = {fail.t:.6g} s: the run's wall-time limit of "
                       f"{wall_limit:g} s was reached" if fail.why == WALL_LIMIT_REACHED else
                       f"the integrator failed after t = {fail.t:.6g} s ({fail.why})")
            message += ("; state at "
                       f"t = {t_last:.6g} s: " + ", ".join(f"{n} = {v:.6g}" for n, v in zip(
                           system.state_names(), last * simulator.scale)))
            break
        chunks.append(X)
        xs = X[-1]
        if progress is not None:
            progress(min(1.0, seg[-1] / t[-1]))
    Z = np.vstack(chunks) * simulator.scale
    result = _result(system, simulator, t[:len(Z)], Z, p, status, message, {
        "method": simulator.method,
        "rtol": float(tolerances.get("rtol", simulator.rtol)),
        "atol": float(tolerances.get("atol", simulator.atol)),
        "fallbacks": tuple(notes),
        "wall_seconds": time.perf_counter() - start,
        "compile_seconds": simulator.compile_seconds if built else 0.0,
        "prepare_seconds": simulator.prepare_seconds if built else 0.0}, brake)
    if result.status != "ok":
        raise SimulationError(result.message, t=float(result.t[-1]), state=result.z[-1],
                              result=result)
    return result


def check_run(duration, output_period, rtol=None, atol=None) -> None:
    """InputError, before anything is built, unless the duration and output period (s) are
    positive numbers, the run at most ``MAX_DURATION`` and ``MAX_SAMPLES`` samples, and
    rtol (None: the default) in [``MIN_RTOL``, 1), atol (None: rtol) positive: the checks
    of ``simulate`` (and of ``sweep``, for every run at once; the closed loop's are
    ``positive`` and ``check_tolerances``)."""
    positive("the duration", duration, "s", argument="duration")
    positive("the output period", output_period, "s", argument="output_period")
    if duration / output_period > MAX_SAMPLES:
        raise InputError(f"a duration of {duration:g} s sampled every {output_period:g} s is "
                         f"{duration / output_period:.3g} samples, more than {MAX_SAMPLES:.0e}:"
                         " give a longer output period or a shorter duration")
    if duration > MAX_DURATION:
        raise InputError(f"the duration {duration:.6g} s is longer than the {MAX_DURATION:g} s "
                         "one run may have; split it into runs from each other's last state",
                         argument="duration")
    check_tolerances(rtol, atol)


def check_tolerances(rtol=None, atol=None) -> None:
    """InputError unless rtol (None: the default) lies in [``MIN_RTOL``, 1) and atol (None:
    rtol) is positive (the integrator's, on the scaled state)."""
    if rtol is not None and not (isinstance(rtol, numbers.Real) and MIN_RTOL <= rtol < 1):
        raise InputError(f"rtol must lie in [{MIN_RTOL:.3g}, 1), got {rtol!r}", argument="rtol")
    if atol is not None:
        positive("atol", atol, argument="atol")


def positive(what: str, x, unit: str = "", argument: str | None = None) -> float:
    """float(x), or InputError naming ``what`` unless x is a finite positive number (unit
    "s": "of seconds" in the message; ``argument``: the Python argument, which the CLI
    names by its option)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not (math.isfinite(x) and x > 0):
        unit = " of seconds" if unit == "s" else ""
        raise InputError(f"{what} must be a positive number{unit}, got {x!r}",
                         argument=argument)
    return float(x)


def _result(system, sim: Simulator, t, Z, p, status, message, stats,
            brake: BrakeRun | None = None) -> SimulationResult:
    """The run as plain data: its series (``Simulator.outputs``) and warnings computed
    now. Samples from the first one whose inputs or series are not finite on (an input
    expression out of its domain, a state beyond the mechanism's reach) are cut off, and
    the run counts as failed from there: one failure, one outcome (SimulationError with
    the partial result and the reason), whichever the integrator met first. With a swing
    brake (``brake``), each stretch of samples with its state."""
    U, reason = evaluate_until(sim.inputs, t)
    if reason:
        if len(U) == 0:                      # not finite at the start: nothing was run
            raise ExpressionError(reason)
        k = len(U)
        t, Z = t[:k], Z[:k]
        status = "failed"
        message = f"the run stops at t = {t[-1]:.6g} s: {reason}" + (
            f" (then {message})" if message else "")
    outputs = sim.outputs if brake is None else (
        lambda *args: brake.series(sim.outputs, *args[:3]))
    try:
        series = outputs(t, Z, U, p)
    except SimulationError as exc:
        k = int(np.searchsorted(t, exc.t))
        if k == 0:
            raise
        t, Z, U = t[:k], Z[:k], U[:k]
        status, message = "failed", "; ".join(x for x in (message, str(exc)) if x)
        series = outputs(t, Z, U, p)
    brake_series = {} if brake is None else brake.result(series, t)
    result = SimulationResult(t=t, u=U, z=Z, **{k: series[k] for k in DERIVED_SERIES},
                              actuators=tuple(system.actuator_names),
                              coordinates=tuple(system.model.coordinate_names),
                              state_names=tuple(system.state_names()), status=status,
                              message=message, stats=stats, supply=supply_series(series),
                              coordinate_units=tuple(c.unit for c in
                                                     system.model.mechanism.coordinates),
                              rotary=tuple(a for a in system.actuator_names
                                           if a not in system.model.mechanism.cylinders),
                              brake=brake_series)
    J = column_major(series["J"], system.n_act, system.model.n)
    return replace(result, warnings=simulation_warnings(result, system, J))

