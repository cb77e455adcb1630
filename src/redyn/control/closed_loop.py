"""Closed-loop simulation at controller rates: a sampled-data loop with zero-order hold.

At each sample t_k = k T the controller gets the time and the measured signals — the
cylinder lengths d, velocities ḋ and chamber pressures p_cap, p_rod (m,) each, with
optional Gaussian noise and quantization — and returns the valve inputs u_k (m,) V, held
over [t_k, t_k + T]; the plant is integrated between samples by ``held_ode``'s BDF in
compiled code, carried from one period to the next (order, step size, history and
Jacobian; the history re-based on each new u: ``native/bdf.c``, ``HeldStepper``). A
controller is

* a Python callable ``controller(t, y) -> u`` with y a ``Measured`` (fields d, ddot,
  p_cap, p_rod, d_ref, ddot_ref, u_ff), or
* one of redyn's built-in controllers (``controllers.py``: "pi", "model-based", or an
  instance): compiled into the plant's library, the whole run is one C call.

A controller that raises, returns the wrong shape or a non-finite value stops the run
with a SimulationError naming the time; its ``result`` holds the run up to there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import is_dataclass, replace
from typing import NamedTuple

import casadi as ca
import numpy as np

from redyn.control.brake_loop import held_switch, run_braked
from redyn.control.circuit import valve_numbers
from redyn.control.controllers import CONTROLLERS, MEASURED, REFERENCE
from redyn.control.feedforward import feedforward
from redyn.control.prepared import reference_key, remembered, sampled_reference
from redyn.control.result import ClosedLoopResult
from redyn.control.trim import trim
from redyn.control.tuning import BANDWIDTH_FRACTION, FEEDFORWARD_FRACTION, tune
from redyn.errors import InputError, SimulationError
from redyn.mechanics.model import Model
from redyn.native.bdf import STATUS
from redyn.plant import reuse
from redyn.plant.brake_events import BrakeRun, switched
from redyn.plant.compile import Plant
from redyn.plant.events import column_major, simulation_warnings
from redyn.plant.initial_state import InitialState, initial_state
from redyn.plant.result import DERIVED_SERIES, supply_series
from redyn.plant.simulate import check_tolerances, positive
from redyn.plant.system import SystemOptions

MAX_STEPS = 100000
#: the most control periods of one closed-loop run (each holds the state: 1e6 x 12 x 8 B)
MAX_PERIODS = 1_000_000
#: s, the shortest control period (a µs: faster than any valve)
MIN_CONTROL_PERIOD = 1e-6
#: Plant.attached[_LOOP]: the plant's ``_Loop``, held by the plant itself (a _Loop refers
#: to its plant: as the value of a global dict keyed weakly by the plant it kept it alive)
_LOOP = "closed_loop"


class Measured(NamedTuple):
    """What a Python controller sees at one sample: measured d (m), ḋ (m/s), p_cap, p_rod
    (Pa), and the reference d_ref (m), ḋ_ref (m/s), u_ff (V; zeros without feedforward);
    each (m,); and the coordinates q (n,) rad, q̇ (n,) rad/s (exact, e.g. a hanging
    load's sway angle). (A named tuple: made every control period, it must cost little.)"""

    d: np.ndarray
    ddot: np.ndarray
    p_cap: np.ndarray
    p_rod: np.ndarray
    d_ref: np.ndarray
    ddot_ref: np.ndarray
    u_ff: np.ndarray
    q: np.ndarray | None = None
    qdot: np.ndarray | None = None


class _Loop:
    """The compiled pieces of one system's closed loops (cached on its Plant: ``_LOOP``)."""

    def __init__(self, plant: Plant):
        s = plant.system
        self.plant, self.system, self.m = plant, s, s.n_act
        x = ca.SX.sym("x", s.n_z)
        z = x * ca.DM(plant.scale)
        y = ca.vertcat(*[ca.substitute(s.outputs[k], s.z, z) for k in MEASURED])
        self.y_sym, self.x_sym = y, x
        yq = ca.vertcat(y, *[ca.substitute(s.outputs[k], s.z, z) for k in ("q", "qdot")])
        self.measure = plant.native_function(ca.Function("redyn_measure", [x], [yq]))
        self.tunings: dict = {}        # starts and tunings by their arguments, for repeated runs

    def start(self, file_state, d0, dd0, p):
        """``_start``, remembered for a repeated run from the same start (the trim is a
        few tens of ms)."""
        key = ("start", np.asarray(d0, float).tobytes(), np.asarray(dd0, float).tobytes(),
               np.asarray(p, float).tobytes(),
               file_state.z.tobytes() if isinstance(file_state, InitialState) else str(file_state))
        z0, u0, how = remembered(self.tunings, key, self.system,
                                 lambda: _start(self.system, file_state, d0, dd0, p))
        return z0.copy(), None if u0 is None else u0.copy(), how

    def tuning(self, z0, u0, p, T: float, fraction: float, velocity_range):
        """``tune`` at the start for the reference's velocity range (2, m; None: not
        checked), remembered for a repeated run from the same start and range."""
        if velocity_range is not None:
            velocity_range = np.asarray(velocity_range, float)
        key = (np.asarray(z0, float).tobytes(), np.asarray(u0, float).tobytes(),
               np.asarray(p, float).tobytes(), T, fraction,
               None if velocity_range is None else velocity_range.tobytes())
        return remembered(self.tunings, key, self.system,
                          lambda: tune(self.system, z0, u0, p, T, fraction, velocity_range))

    def compiled_loop(self, ctrl, n_law: int):
        """The plant's SampledLoop with ``ctrl``'s law compiled in, remembered per
        controller (its gains are parameters: a tuned or repeated run builds nothing)."""
        if not is_dataclass(ctrl):          # (another kind of law: built each time)
            return self.plant.sampled_loop(self.controller_function(ctrl, n_law))
        key = ("loop", type(ctrl).__module__, type(ctrl).__qualname__, repr(replace(ctrl, **{
            k: None for k in ("kp", "ki", "kd", "kp_extending", "kp_retracting")
            if hasattr(ctrl, k)})), n_law)
        return remembered(self.tunings, key, self.system,
                          lambda: self.plant.sampled_loop(self.controller_function(ctrl, n_law)))

    def controller_function(self, ctrl, n_law: int) -> ca.Function:
        """ctrl(t, x, r, xc, cp) with cp = [quantization (4m), the law's parameters]."""
        m = self.m
        t, r = ca.SX.sym("t"), ca.SX.sym("r", 7 * m)
        xc, cp = ca.SX.sym("xc", ctrl.n_state(m)), ca.SX.sym("cp", 4 * m + n_law)
        y = self.y_sym + r[3 * m:]
        q = cp[:4 * m]
        y = ca.if_else(q > 0, q * ca.floor(y / ca.fmax(q, 1e-300) + 0.5), y)
        yd = {k: y[i * m:(i + 1) * m] for i, k in enumerate(MEASURED)}
        rd = {k: r[i * m:(i + 1) * m] for i, k in enumerate(REFERENCE)}
        u, xc_next = ctrl.law(t, yd, rd, xc, cp[4 * m:])
        return ca.Function("redyn_controller", [t, self.x_sym, r, xc, cp], [u, xc_next],
                           ["t", "x", "r", "xc", "cp"], ["u", "xc_next"])


def simulate_closed_loop(model: Model, controller, control_period: float,
                         reference: Mapping[str, object] | None = None,
                         duration: float | None = None, *, z0=None,
                         parameters: Mapping[str, float] | None = None,
                         options: SystemOptions | None = None,
                         noise: Mapping[str, float] | None = None,
                         quantization: Mapping[str, float] | None = None, seed: int = 0,
                         rtol: float = 1e-6, atol: float | None = None,
                         output_period: float | None = None, with_feedforward: bool = False,
                         plant: Plant | None = None) -> ClosedLoopResult:
    """Simulate ``model`` under ``controller`` sampled every ``control_period`` (s).

    reference: {cylinder: expression of t | number | Input} (m; default: hold the initial
    lengths), checked against the strokes and singular configurations before the run;
    duration (s; default the model's experiment); z0: initial state (default: the model
    file's initial state when the reference starts there at rest and the file gives the
    chamber pressures, else the operating point trimmed at the reference's start — see
    ``_start``; ``stats["initial_state"]`` says which); a built-in controller's gains left
    at None are tuned at the start (``tuning.py``; ``stats["tuning"]``); noise,
    quantization: {"d" | "ddot" | "p_cap" | "p_rod": standard deviation, step} in SI
    units; output_period (s, a multiple of the control period; default the larger of the
    two and 10 ms); with_feedforward:
    compute the feedforward for a Python controller too (``Measured.u_ff``); plant: the
    Plant to run on (default: the model's, reused in-process, ``plant.reuse``); rtol,
    atol: the integrator's, on the scaled state. Returns a ``ClosedLoopResult`` (a
    SimulationResult with d_ref and the tracking error).
    """
    T = positive("the control period", control_period, "s",     # simulate's checks
                 argument="control_period")
    exp = model.mechanism.experiment
    duration = positive("the duration", duration if duration is not None else
                        (exp.duration if exp else None), "s", argument="duration")
    check_periods(T, duration)
    N = round(duration / T)
    if abs(N * T - duration) > 1e-9 * duration:
        raise InputError(f"the duration {duration:g} s must be a whole number of control "
                         f"periods of {T:g} s")
    every = max(1, round((output_period or max(T, 0.01)) / T))
    if output_period is not None and abs(every * T - output_period) > 1e-9 * output_period:
        raise InputError(f"the output period {output_period:g} s must be a multiple of the "
                         f"control period {T:g} s")
    check_tolerances(rtol, atol)
    if plant is None:            # (reused in-process: a repeated run compiles nothing)
        plant = reuse.plant(model, None, options)
    system, m = plant.system, model.n_act
    loop = plant.attached.get(_LOOP) or plant.attached.setdefault(_LOOP, _Loop(plant))
    p = (remembered(loop.tunings, ("nominal",), model, system.parameter_vector).copy()
         if parameters is None else system.parameter_vector(parameters))
    pars = dict(zip(system.parameter_names, p))
    ctrl = CONTROLLERS[controller]() if isinstance(controller, str) and controller in CONTROLLERS \
        else controller
    if isinstance(controller, str) and controller not in CONTROLLERS:
        raise InputError(f"unknown controller '{controller}' (built in: {', '.join(CONTROLLERS)})")
    builtin = hasattr(ctrl, "law")
    if not builtin and not callable(ctrl):
        raise InputError("the controller must be a callable controller(t, y) -> u or one of "
                         f"{', '.join(CONTROLLERS)}")

    # The reference on the samples, the feedforward at the middle of each period.
    t_k = np.arange(N + 1) * T
    given = None if z0 is None else initial_state(system, p, z0=z0)
    if given is None and reference is None and exp is None:
        raise InputError("give a reference or z0 (the model has no experiment)")
    file_state = given
    if file_state is None and exp is not None:
        try:
            file_state = remembered(loop.tunings, ("file state", p.tobytes()), model,
                                    lambda: initial_state(system, p))
        except InputError as exc:
            if reference is None:
                raise
            file_state = exc                # (stated if the start needs it)
    if reference is None:
        reference = {a: float(v) for a, v in zip(model.actuator_names,
                                                 _lengths(system, file_state.z, p))}
    ref_key = reference_key(reference)       # (a repeated run prepares nothing: prepared.py)
    traj, d_ref, dd_ref = remembered(loop.tunings, ref_key and ("reference", ref_key, N, T),
                                     model, lambda: sampled_reference(model, reference, t_k, T))
    u_ff = np.zeros((N + 1, m))
    if (ctrl.uses_feedforward if builtin else with_feedforward):
        u_ff[:-1] = remembered(
            loop.tunings, ref_key and ("feedforward", ref_key, N, T, p.tobytes()), model,
            lambda: feedforward(model, traj, t_k[:-1] + T / 2, parameters=parameters,
                                system=system).u)
        u_ff[-1] = u_ff[-2]
    if given is not None:
        z0, u0, how = given.z, None, given.how
    else:
        z0, u0, how = loop.start(file_state, d_ref[0], dd_ref[0], p)
    if builtin and u0 is None:          # (the integrators start at the trimmed input)
        u0 = remembered(loop.tunings, ("trim", z0.tobytes(), p.tobytes()), model,
                        lambda: trim_or_closed(system, z0, p)).copy()
    tuning = None
    if builtin and ctrl.needs_tuning:
        # (the PI's gains checked in the reference's motions; the feedforward's feedback,
        # a third of the PI's crossover, is not: it does not ring there, issue 27)
        tuning = loop.tuning(z0, u0, p, T, FEEDFORWARD_FRACTION if ctrl.uses_feedforward
                             else BANDWIDTH_FRACTION, None if ctrl.uses_feedforward
                             else (dd_ref.min(axis=0), dd_ref.max(axis=0)))
        tuned = [("kp", tuning.kp), ("ki", tuning.ki)]
        if ctrl.kp is None and tuning.kp_extending is not None:
            tuned += [("kp_extending", tuning.kp_extending),
                      ("kp_retracting", tuning.kp_retracting)]
        ctrl = replace(ctrl, **{k: v for k, v in tuned
                               if hasattr(ctrl, k) and getattr(ctrl, k) is None})

    rng = np.random.default_rng(seed)
    noise_std = _per_signal(noise, m, "noise")
    quant = _per_signal(quantization, m, "quantization")
    R = np.column_stack([d_ref, dd_ref, u_ff, rng.standard_normal((N + 1, 4 * m)) * noise_std
                         if np.any(noise_std) else np.zeros((N + 1, 4 * m))])
    x0 = z0 / plant.scale
    atol = rtol if atol is None else atol
    start = time.perf_counter()
    if builtin:       # the valve gain and deadband of every valve kind, by the same names
        numbers = remembered(loop.tunings, ("valve numbers", p.tobytes()), model,
                             lambda: valve_numbers(system, p))
        cp_law = ctrl.parameters(m, {**pars, **numbers},
                                 system.actuator_names, T)
        sampled = loop.compiled_loop(ctrl, len(cp_law))
        prepared, prepared_cpu = time.perf_counter(), time.process_time()
        xc0 = bumpless(cp_law, m, u0)
        args = (x0, p, R[:-1], np.concatenate([quant, cp_law]), xc0, 0.0, T, rtol, atol,
                MAX_STEPS)
        brake = BrakeRun(plant, p) if switched(system, parameters) else None
        status, X, U, _, stats = sampled.run(*args) if brake is None else run_braked(
            sampled, brake, *args[:5], T, rtol, atol, MAX_STEPS, u0)
        message = "" if status == "ok" else (
            f"{status} at t = {len(X) * T:.6g} s (period {len(X)} from 0)")
    else:
        prepared, prepared_cpu = time.perf_counter(), time.process_time()
        brake = BrakeRun(plant, p) if switched(system, parameters) else None
        status, X, U, stats, message = _python_loop(loop, plant.sampled_loop(), ctrl, x0, p, R,
                                                    noise_std, quant, T, N, rtol, atol, brake)
    wall, cpu = time.perf_counter() - prepared, time.process_time() - prepared_cpu
    k_done = len(X)
    Z = np.vstack([z0, X * plant.scale])
    U = _held(U, k_done, m)
    idx = np.arange(0, k_done + 1, every)        # (and the last period done)
    idx = idx if idx[-1] == k_done else np.r_[idx, k_done]
    stats = {"method": "bdf", "rtol": rtol, "atol": atol, "fallbacks": (),
             "wall_seconds": wall, "cpu_seconds": cpu, "prepare_seconds": prepared - start,
             "control_period": T, "controller": getattr(ctrl, "name", "python"),
             "compiled_controller": builtin, "initial_state": how,
             "tuning": tuning.describe() if tuning is not None else "", **stats}
    result = _result(plant, t_k[idx], Z[idx], U[idx], p, d_ref[idx], status, message, stats,
                     brake, idx)
    if status != "ok":
        raise SimulationError(f"the closed loop stopped: {message}", t=float(t_k[k_done]),
                              state=Z[-1], result=result)
    return result


def check_periods(T: float, duration: float) -> None:
    """InputError, before anything is allocated, when a run of ``duration`` s at the
    control period T s is beyond ``MIN_CONTROL_PERIOD`` or ``MAX_PERIODS``."""
    if T < MIN_CONTROL_PERIOD or duration / T > MAX_PERIODS:
        raise InputError(f"control_period (--control-period) {T:g} s over {duration:g} s is "
                         f"{duration / T:.3g} periods: the limits are a period of at least "
                         f"{MIN_CONTROL_PERIOD:g} s and at most {MAX_PERIODS:.0e} periods a run; "
                         f"give a control period of at least "
                         f"{max(MIN_CONTROL_PERIOD, duration / MAX_PERIODS):.3g} s or a "
                         "shorter duration")


def _python_loop(loop: _Loop, sampled, ctrl: Callable, x0, p, R, noise_std, quant, T, N,
                 rtol, atol, brake=None):
    """The sampled loop with a Python controller: per period one lean compiled call for
    the measured signals and one of the carried compiled BDF (and the swing brake's rule,
    ``brake_loop.held_switch``)."""
    m, n_p = loop.m, len(p)
    stepper = sampled.stepper(rtol, atol, MAX_STEPS)
    stepper.p[:n_p] = p
    measure = loop.measure.lean_on(stepper.x)       # y from the stepper's state, in place
    y_now, call = measure.y[0], measure.call
    n_q = loop.system.model.n
    X, U = np.zeros((N, len(x0))), np.zeros((N, m))
    noisy, qmask = bool(np.any(noise_std)), quant > 0
    quantized, q_step = bool(qmask.any()), np.where(qmask, quant, 1.0)
    D_ref, DD_ref, U_ff, Noise = R[:, :m], R[:, m:2 * m], R[:, 2 * m:3 * m], R[:, 3 * m:]
    shape, f64, isfinite, u_held = (m,), np.float64, math.isfinite, stepper.p[n_p:]
    stepper.x[:] = x0
    code = stepper.begin(0.0, x0)
    if brake is not None and not code:
        held_switch(brake, stepper, 0.0, np.zeros(m))
    if code:
        return _failed(X, U, 0, stepper, f"the integrator could not start "
                       f"({STATUS.get(code, code)})")
    for k in range(N):
        t = k * T
        if call():
            return _failed(X, U, k, stepper, f"the measured signals are not finite at "
                           f"t = {t:.6g} s")
        y = y_now[:4 * m] + Noise[k] if noisy else y_now[:4 * m].copy()
        if quantized:
            y = np.where(qmask, np.round(y / q_step) * quant, y)
        joints = y_now[4 * m:].copy()
        sig = Measured(y[:m], y[m:2 * m], y[2 * m:3 * m], y[3 * m:4 * m], D_ref[k],
                       DD_ref[k], U_ff[k], joints[:n_q], joints[n_q:])
        try:
            u = ctrl(t, sig)
        except Exception as exc:     # noqa: BLE001  (the user's code: report and keep the run)
            return _failed(X, U, k, stepper, f"the controller raised "
                           f"{type(exc).__name__}: {exc} {_where(t, k)}")
        if type(u) is not np.ndarray or u.shape != shape or u.dtype != f64:
            try:
                u = np.asarray(u, dtype=float)
            except (TypeError, ValueError) as exc:
                return _failed(X, U, k, stepper, f"the controller returned "
                               f"{type(u).__name__}, not {m} numbers ({exc}) {_where(t, k)}")
            if u.shape != shape:
                if u.size != m or u.ndim > 2:
                    return _failed(X, U, k, stepper, f"the controller returned shape "
                                   f"{u.shape}, expected ({m},) (one input per cylinder, V) "
                                   f"{_where(t, k)}")
                u = u.reshape(m)
        if not all(map(isfinite, u.tolist())):
            return _failed(X, U, k, stepper, f"the controller returned a non-finite input "
                           f"{u} {_where(t, k)}")
        u_held[:] = u
        U[k] = u
        code = stepper.advance((k + 1) * T)
        if code:
            return _failed(X, U, k, stepper, f"the integrator failed ({STATUS.get(code, code)}) "
                           f"in the period from t = {t:.6g} s", held=1)
        if brake is not None:
            held_switch(brake, stepper, (k + 1) * T, u)
        X[k] = stepper.x
    return "ok", X, U, stepper.info(), ""


def _failed(X, U, k, stepper, message, held: int = 0):
    """The loop's return when period k failed: the periods done (and its input if held)."""
    return "failed", X[:k], U[:k + held], stepper.info(), message


def _where(t: float, k: int) -> str:
    return f"at t = {t:.6g} s (period {k} from 0)"


def _result(plant: Plant, t, Z, U, p, d_ref, status, message, stats, brake=None,
            idx=None) -> ClosedLoopResult:
    system, locks = plant.system, None if brake is None else np.asarray(brake.locks)[idx]
    series = plant.series(t, Z, U, p) if brake is None else brake.series(
        plant.series, t, Z, U, locks)
    result = ClosedLoopResult(t=t, u=U, z=Z, **{k: series[k] for k in DERIVED_SERIES},
                              actuators=tuple(system.actuator_names),
                              coordinates=tuple(system.model.coordinate_names),
                              state_names=tuple(system.state_names()), status=status,
                              message=message, stats=stats, d_ref=d_ref,
                              error=d_ref - series["d"], supply=supply_series(series),
                              coordinate_units=tuple(c.unit for c in
                                                     system.model.mechanism.coordinates),
                              rotary=tuple(a for a in system.actuator_names
                                           if a not in system.model.mechanism.cylinders),
                              brake={} if brake is None else brake.result(series, t, locks))
    J = column_major(series["J"], system.n_act, system.model.n)
    return replace(result, warnings=simulation_warnings(result, system, J))


def _lengths(system, z, p) -> np.ndarray:
    """d (m,) m at the state z."""
    return np.asarray(system.output_function(0, z, np.zeros(system.n_act), p)[0]).ravel()


def _start(system, file_state, d0, dd0, p):
    """(z0, u0, how): the model file's initial state (``plant.initial_state``) when the
    reference starts there at rest and the file gives the chamber pressures; else the
    operating point trimmed at the reference's start (``trim``); InputError with trim's
    reason (and the file's, if it had one) when neither exists."""
    at_file = (isinstance(file_state, InitialState) and not np.any(dd0)
               and np.allclose(_lengths(system, file_state.z, p), d0, rtol=0, atol=1e-9))
    if at_file and file_state.rule == "file":
        return file_state.z, None, file_state.how
    q_guess = None
    if system.coordinates == "joint" and isinstance(file_state, InitialState):
        q_guess = file_state.z[:system.model.n]
    try:
        op = trim(system, d0, dd0 if system.coordinates == "actuator" else None, p,
                  q_guess=q_guess)
    except InputError as exc:
        if at_file:
            return file_state.z, None, f"{file_state.how} (trim refused: {exc})"
        extra = (f"; the model file's initial state: {file_state}"
                 if isinstance(file_state, InputError) else "")
        raise InputError(f"the closed loop cannot start at the reference's start: {exc}"
                         f"{extra} — start the reference at the file's initial lengths or "
                         "give z0") from None
    return op.z, op.u, (f"trimmed at the reference's start (d = {np.round(d0, 6).tolist()} m, "
                        f"ḋ = {np.round(dd0, 6).tolist()} m/s; {op.how})")


def trim_or_closed(system, z0, p) -> np.ndarray:
    """Inputs to tune about at a given state z0: trimmed at its lengths if possible, else
    zero."""
    try:
        return trim(system, _lengths(system, z0, p), None, p).u
    except InputError:
        return np.zeros(system.n_act)


def bumpless(cp, m: int, u0) -> np.ndarray:
    """The controllers' integrator state at the start (m,) such that their first output
    is the trimmed input u0 (V) with zero error: ki xc = v with through_deadband(v) = u0
    (zeros without u0, where ki = 0, and with a feedforward, which holds the load
    itself)."""
    ki, u_db, use_ff = cp[m:2 * m], cp[3 * m:4 * m], cp[5 * m + 2]
    if u0 is None or use_ff:
        return np.zeros(m)
    u0, width = np.asarray(u0, float), cp[5 * m]
    # v with through_deadband(v) = u0: v + u_db clip(v / width, ±1) = u0
    outside = np.abs(u0) >= u_db + width
    need = np.where(outside, u0 - np.sign(u0) * u_db, u0 / (1 + u_db / width))
    return np.where(ki > 0, need / np.where(ki > 0, ki, 1.0), 0.0)


def _held(U: np.ndarray, k_done: int, m: int) -> np.ndarray:
    """(k_done + 1, m): the input held from each sample on; the last sample keeps the one
    before it when its own was not computed (or not finite)."""
    out = np.zeros((k_done + 1, m))
    n = min(len(U), k_done + 1)
    out[:n] = U[:n]
    if n < k_done + 1 or not np.all(np.isfinite(out[-1])):
        out[-1] = out[-2] if k_done else 0.0
    return np.where(np.isfinite(out), out, 0.0)


def _per_signal(values: Mapping[str, float] | None, m: int, what: str) -> np.ndarray:
    out = np.zeros(4 * m)
    for k, v in (values or {}).items():
        if k not in MEASURED:
            raise InputError(f"{what}: unknown signal '{k}' (known: {', '.join(MEASURED)})")
        v = np.broadcast_to(np.asarray(v, float), (m,))
        if not (np.all(np.isfinite(v)) and np.all(v >= 0)):
            raise InputError(f"{what} of '{k}' must be finite and >= 0, got {v}")
        i = MEASURED.index(k)
        out[i * m:(i + 1) * m] = v
    return out

