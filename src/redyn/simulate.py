"""Simulating the electro-hydraulic machine: integration, inputs and the result object.

The state-space model of ``system.HydraulicSystem`` is stiff (β_e/V is large), so it is
integrated by a variable-order BDF with the exact Jacobian: redyn's own, in C
(``integrator.py``, ``bdf.c``), compiled together with the right-hand side so that the
whole run stays in native code; or CVODES through CasADi (``method="cvodes"``, and the
fallback without a C compiler). The right-hand side has the valve inputs built in and the
state scaled to order one (m, 0.1 m/s, MPa); compiled libraries are cached on disk
(``compiled.py``), so a second run of the same model and inputs starts at once.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import casadi as ca
import numpy as np

from .compiled import COMPILE_SECONDS, compiled, compiler, lift_constants
from .errors import InputError, SimulationError, refuse_existing
from .events import simulation_warnings
from .inputs import Input, parse_input
from .integrator import NativeBDF
from .model import Model
from .system import HydraulicSystem, SystemOptions

CHUNK_SECONDS = 15.0   # simulated seconds per integrator call (progress granularity)

UNITS = {"t": "s", "d": "m", "ddot": "m/s", "dddot": "m/s^2", "p_cap": "Pa", "p_rod": "Pa",
         "q_a": "m^3/s", "q_b": "m^3/s", "force": "N", "pressure_force": "N", "friction": "N",
         "end_stop": "N", "u": "V", "x_v": "-", "q": "rad", "qdot": "rad/s", "qddot": "rad/s^2"}
ACTUATOR_SERIES = ("u", "d", "ddot", "dddot", "p_cap", "p_rod", "q_a", "q_b", "force",
                   "pressure_force", "friction", "end_stop", "x_v")
JOINT_SERIES = ("q", "qdot", "qddot")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time series of one run, one row per sample; units in ``UNITS``.

    The states (t, u, z) are stored; every other series is computed from them by the
    compiled output function the first time one is read.

    t (N,) s; per cylinder (N, m): u (V), d (m), ddot (m/s), dddot (m/s²), p_cap, p_rod (Pa),
    q_a, q_b (m³/s into cap and rod chamber), force (N, net on the mechanism),
    pressure_force, friction, end_stop (N), x_v (-); per coordinate (N, n): q, qdot, qddot.
    z (N, n_z) is the raw state. status is "ok" or "failed" (then t ends where it failed).
    stats: the integrator ("method"), "fallbacks": (t failed, why, t CVODES took over) for
    each stretch the native BDF could not integrate, and wall times in s (wall_seconds:
    integration, compile_seconds, prepare_seconds: building the Simulator).
    """

    t: np.ndarray
    u: np.ndarray
    z: np.ndarray
    actuators: tuple[str, ...]
    coordinates: tuple[str, ...]
    state_names: tuple[str, ...]
    status: str = "ok"
    message: str = ""
    stats: Mapping[str, object] = field(default_factory=dict)
    evaluate_series: Callable[[], dict] | None = field(default=None, repr=False, compare=False)
    evaluate_warnings: Callable[["SimulationResult"], tuple] | None = field(
        default=None, repr=False, compare=False)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def series(self) -> dict[str, np.ndarray]:
        """All derived series by name, computed from the states on first use."""
        if "series" not in self._cache:
            self._cache["series"] = self.evaluate_series()
        return self._cache["series"]

    @property
    def warnings(self) -> tuple[str, ...]:
        """What in this run deserves a warning (``events.py``): coordinates outside their
        working range, near toggles, cavitation, end stops, each with its first time."""
        if "warnings" not in self._cache:
            self._cache["warnings"] = (self.evaluate_warnings(self) if self.evaluate_warnings
                                       else ())
        return self._cache["warnings"]

    def columns(self) -> list[tuple[str, str, np.ndarray]]:
        """(column name, unit, values (N,)) of every series, e.g. ("d_lift", "m", ...)."""
        cols = [("t", "s", self.t)]
        for key in ACTUATOR_SERIES:
            arr = getattr(self, key)
            cols += [(f"{key}_{a}", UNITS[key], arr[:, i]) for i, a in enumerate(self.actuators)]
        for key in JOINT_SERIES:
            arr = getattr(self, key)
            cols += [(f"{key}_{c}", UNITS[key], arr[:, i]) for i, c in enumerate(self.coordinates)]
        return cols

    def to_csv(self, path, overwrite: bool = False) -> Path:
        """Write every series with units in the header ("d_lift [m]"); never overwrites
        an existing file unless asked."""
        path = Path(path)
        cols = self.columns()
        header = ", ".join(f"{name} [{unit}]" for name, unit, _ in cols)
        data = np.column_stack([c[2] for c in cols])
        refuse_existing([path], overwrite)
        with open(path, "w") as fh:
            fh.write(f"# redyn simulation, status: {self.status}\n")
            fh.write(header + "\n")
            np.savetxt(fh, data, delimiter=", ", fmt="%.10g")
        return path


def _series_property(key: str) -> property:
    return property(lambda self: self.series()[key], doc=f"{key} [{UNITS[key]}]")


# d, ddot, p_cap, ..., q, qdot, qddot: read-only views of the lazily computed series.
for _key in ACTUATOR_SERIES[1:] + JOINT_SERIES:
    setattr(SimulationResult, _key, _series_property(_key))


def valve_inputs(model: Model, inputs: Mapping[str, object] | None) -> list[Input]:
    """One Input per cylinder, in the model's order: the given ones (cylinder name ->
    expression of t, number in V, or Input), else the model's experiment, else 0 V."""
    exp = model.mechanism.experiment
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
        if isinstance(v, (int, float)):
            v = repr(float(v))
        if isinstance(v, str):
            v = parse_input(v, where=f"input '{name}'")
        if not isinstance(v, Input):
            raise InputError(f"input '{name}' must be an expression, a number or an Input")
        out.append(v)
    return out


METHODS = ("bdf", "cvodes")
MIN_RTOL = 100 * np.finfo(float).eps   # below it the integrators cannot tell steps apart


class StepFailure(RuntimeError):
    """The integrator gave up after reaching t (s), for the reason why; x: the scaled
    states (k, n_z) at the output times it reached."""

    def __init__(self, x: np.ndarray, t: float, why: str):
        super().__init__(why)
        self.x, self.t, self.why = x, t, why


class Simulator:
    """A compiled, reusable integrator of one system with fixed inputs.

    system: the HydraulicSystem; inputs: one Input (V) per cylinder; rtol, atol:
    tolerances on the scaled state (``scale``: m, rad, 0.1 m/s, MPa; atol None: rtol);
    compile: native code (cached on disk), else CasADi's virtual machine; max_steps: most
    steps between two output times; method: "bdf" (redyn's native BDF, the default when a C
    compiler works) or "cvodes". Where the BDF fails, CVODES takes over from the last output
    it reached (and ``step`` records that in ``notes``). ``ode(t, x, ode_parameters(p,
    t0))`` is the scaled right-hand side, the inputs' numbers among its parameters.
    ``step(x0s, p, t0, grid)``
    integrates a scaled state (n_z,) from t0 over t0 + grid (s) and returns the scaled
    states (N, n_z), or raises StepFailure; ``outputs`` gives every output series.
    ``simulate(..., simulator=sim)`` reuses one for many runs.
    """

    def __init__(self, system: HydraulicSystem, inputs: list[Input], rtol: float,
                 atol: float | None, compile: bool = True, max_steps: int = 200000,
                 method: str | None = None):
        if method not in METHODS + (None,):
            raise InputError(f"method must be one of {', '.join(METHODS)}, not '{method}'")
        if method == "bdf" and not compile:
            raise InputError("method 'bdf' runs compiled code: it needs compile=True")
        self.system, self.inputs = system, inputs
        self.rtol, self.atol = rtol, rtol if atol is None else atol
        s = system
        self.scale = simulation_scale(s)
        t0 = ca.SX.sym("t0")             # time offset of the current chunk
        x = ca.SX.sym("x", s.n_z)
        # The inputs' numbers are run-time parameters: inputs of one form (other amplitudes,
        # step times, ...) reuse the compiled code.
        u, c, self.input_values = lift_constants(
            ca.vertcat(*[inp.to_casadi(s.t + t0) for inp in inputs]), ca.vertcat(s.t, t0))
        ode = ca.substitute(ca.substitute(s.zdot, s.u, u), s.z, x * self.scale) / self.scale
        self.ode = ca.Function("ode", [s.t, x, ca.vertcat(s.p, t0, c)], [ode], ["t", "x", "p"],
                               ["ode"])
        compiled_before, start = COMPILE_SECONDS["total"], time.perf_counter()
        self.compile = compile
        self.bdf, self._ode_native = None, None
        if method != "cvodes" and compile and compiler():
            try:
                self.bdf = NativeBDF(self.ode)
            except RuntimeError:            # the compiler failed (it warned why)
                if method == "bdf":
                    raise InputError("method 'bdf' needs a working C compiler; compiling the "
                                     "integrator failed (see the warning above)") from None
        elif method == "bdf":
            raise InputError("method 'bdf' needs a C compiler (none found; set CC)")
        if self.bdf is None:          # compiled now, counted in compile_seconds (the BDF's
            _ = self.ode_native       # fallback compiles it on first use)
        self.outputs_native = (compiled(system.output_function, derivatives=False) if compile
                               else system.output_function)
        self.prepare_seconds = time.perf_counter() - start
        self.compile_seconds = COMPILE_SECONDS["total"] - compiled_before
        self.max_steps = max_steps
        self._integrators: dict = {}
        self._output_maps: dict = {}

    def outputs(self, t, Z, U, p) -> dict[str, np.ndarray]:
        """Every output series (N, ·) of the system at the samples t (N,), states Z (N, n_z)."""
        N = len(t)
        if N not in self._output_maps:
            self._output_maps[N] = self.outputs_native.map(N)
        outs = self._output_maps[N](t[None, :], Z.T, U.T, np.repeat(p[:, None], N, axis=1))
        series = {k: np.array(v).T for k, v in zip(self.system.outputs, outs)}
        for k, v in series.items():
            bad = ~np.all(np.isfinite(v), axis=1)
            if bad.any():
                i = int(np.argmax(bad))
                raise SimulationError(f"the series '{k}' is not finite from t = {t[i]:.6g} s on "
                                      "(a singular or unreachable configuration)", t=float(t[i]),
                                      state=Z[i])
        return series

    @property
    def method(self) -> str:
        """The integrator in use: "bdf" or "cvodes"."""
        return "bdf" if self.bdf is not None else "cvodes"

    def ode_parameters(self, p: np.ndarray, t0: float) -> np.ndarray:
        """The parameter vector of ``ode``: [p (n_p,), t0 (s), the inputs' numbers]."""
        return np.concatenate([p, [t0], self.input_values])

    @property
    def ode_native(self) -> ca.Function:
        """The scaled right-hand side for CVODES: compiled on first use (cached on disk)."""
        if self._ode_native is None:
            self._ode_native = compiled(self.ode) if self.compile else self.ode
        return self._ode_native

    def integrator(self, grid: np.ndarray) -> ca.Function:
        key = np.asarray(grid, float).tobytes()
        if key not in self._integrators:
            t = ca.MX.sym("t")
            x = ca.MX.sym("x", self.system.n_z)
            p = ca.MX.sym("p", self.ode.numel_in(2))
            dae = {"x": x, "p": p, "t": t, "ode": self.ode_native(t, x, p)}
            opts = {"reltol": self.rtol, "abstol": self.atol, "max_num_steps": self.max_steps}
            self._integrators[key] = ca.integrator("sim", "cvodes", dae, 0.0, grid, opts)
        return self._integrators[key]

    def step(self, x0s: np.ndarray, p: np.ndarray, t0: float, grid: np.ndarray,
             notes: list | None = None) -> np.ndarray:
        """Scaled states on t0 + grid (grid[0] = 0 excluded), from scaled x0s at t0. A
        failure of the BDF appends (t failed, why, t CVODES took over) to ``notes``."""
        grid = grid[1:] if grid[0] == 0 and len(grid) > 1 else grid
        if self.bdf is None:
            return self._cvodes(x0s, p, t0, grid)
        sol = self.bdf.solve(x0s, self.ode_parameters(p, t0), grid, rtol=self.rtol,
                             atol=self.atol, max_steps=self.max_steps)
        if sol.success:
            return sol.x
        k = len(sol.x)
        t_from = grid[k - 1] if k else 0.0
        if notes is not None:
            notes.append((t0 + sol.stats["t"], sol.status, t0 + t_from))
        done = np.reshape(sol.x, (k, self.system.n_z))
        try:
            rest = self._cvodes(done[-1] if k else x0s, p, t0 + t_from, grid[k:] - t_from)
        except StepFailure as fail:
            raise StepFailure(np.vstack([done, np.reshape(fail.x, (-1, self.system.n_z))]),
                              fail.t, fail.why) from None
        return np.vstack([done, rest])

    def _cvodes(self, x0s, p, t0, grid) -> np.ndarray:
        try:
            X = np.array(self.integrator(grid)(x0=x0s, p=self.ode_parameters(p, t0))["xf"]).T
            if np.all(np.isfinite(X)):
                return X
        except RuntimeError:
            pass
        raise self._cvodes_failure(x0s, p, t0, grid)

    def _cvodes_failure(self, xs, p, t0, grid) -> StepFailure:
        """CVODES failed somewhere on the grid: go again sample by sample to keep
        everything up to the failure."""
        out = []
        for a, b in zip(np.append(0.0, grid[:-1]), grid):
            try:
                X = np.array(self.integrator(np.array([b - a]))(
                    x0=xs, p=self.ode_parameters(p, t0 + a))["xf"]).T
                if not np.all(np.isfinite(X)):
                    return StepFailure(np.array(out), t0 + a, "non-finite state")
            except RuntimeError as exc:
                why = (str(exc).strip().splitlines() or ["no message"])[-1][:200]
                return StepFailure(np.array(out), t0 + a, why)
            out.append(X[-1])
            xs = X[-1]
        return StepFailure(np.array(out), t0 + grid[-1], "non-finite state")


def simulation_scale(system: HydraulicSystem) -> np.ndarray:
    """Order-one scale (n_z,) of each state, the unit of the integrators' error control:
    m, rad, 0.1 m/s (0.1 rad/s), MPa."""
    def scale(name: str) -> float:
        if name.startswith(("p_cap", "p_rod")):
            return 1e6
        if name.startswith("ddot") or name.endswith("_dot"):
            return 0.1
        return 1.0
    return np.array([scale(name) for name in system.state_names()])


def simulate(model: Model, inputs: Mapping[str, object] | None = None,
             duration: float | None = None, rtol: float = 1e-6, atol: float | None = None,
             *, output_period: float = 0.01, initial_q=None, initial_rod_pressure=None,
             z0=None, parameters: Mapping[str, float] | None = None,
             coordinates: str | None = None, options: SystemOptions | None = None,
             compile: bool = True, method: str | None = None,
             progress: Callable[[float], None] | None = None,
             simulator: Simulator | None = None) -> SimulationResult:
    """Simulate the machine with its hydraulic drives; defaults are the model's experiment
    (for the forging manipulator: the paper's section V.C validation run).

    inputs: cylinder name -> expression of t (str), number (V) or ``Input``.
    duration (s), rtol, atol (on the scaled state: m, 0.1 m/s, MPa; default rtol),
    output_period (s). The initial state is rest at initial_q (rad; default the
    experiment's) with rod pressures initial_rod_pressure (Pa) and cap pressures from the
    static force balance, or the full state z0. parameters: overrides by name (see
    ``HydraulicSystem.parameter_names``). method: "bdf" (redyn's native BDF, the default
    with a C compiler) or "cvodes". progress(fraction) is called for long runs.
    On an integrator failure raises SimulationError carrying the partial result.
    """
    exp = model.mechanism.experiment
    duration = duration if duration is not None else (exp.duration if exp else None)
    _positive("the duration", duration, "s")
    _positive("the output period", output_period, "s")
    if not MIN_RTOL <= rtol < 1:
        raise InputError(f"rtol must lie in [{MIN_RTOL:.3g}, 1), got {rtol!r}")
    if atol is not None:
        _positive("atol", atol)

    if simulator is None:
        system = HydraulicSystem(model, coordinates, options)
        simulator = Simulator(system, valve_inputs(model, inputs), rtol, atol, compile,
                              method=method)
    elif (inputs is not None or coordinates is not None or options is not None
          or method is not None):
        raise InputError("inputs, coordinates, options and method belong to the Simulator "
                         "when one is given (and so do its tolerances)")
    system = simulator.system
    p = system.parameter_vector(parameters)
    if z0 is None:
        q0 = exp.initial_q if initial_q is None and exp else initial_q
        pr = exp.initial_rod_pressure if initial_rod_pressure is None and exp else initial_rod_pressure
        if q0 is None or pr is None:
            raise InputError("give initial_q and initial_rod_pressure (the model has no experiment)")
        q0 = np.asarray(q0, float)
        if q0.shape != (model.n,) or not np.all(np.isfinite(q0)):
            raise InputError(f"initial_q must be {model.n} finite angles in rad "
                             f"({', '.join(model.coordinate_names)}), got {q0}")
        z0 = system.equilibrium(q0, pr, p)
    z0 = np.asarray(z0, float)
    if z0.shape != (system.n_z,) or not np.all(np.isfinite(z0)):
        raise InputError(f"z0 must be {system.n_z} finite numbers ({', '.join(system.state_names())})")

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
    status, message, notes = "ok", "", []
    for k in range(0, len(t) - 1, per_chunk):
        seg = t[k:k + per_chunk + 1]
        try:
            X = simulator.step(xs, p, seg[0], seg - seg[0], notes)
        except StepFailure as fail:
            chunks += [np.reshape(fail.x, (-1, system.n_z))]
            status = "failed"
            last = chunks[-1][-1] if len(fail.x) else xs
            t_last = seg[len(fail.x)]
            message = (f"the integrator failed after t = {fail.t:.6g} s ({fail.why}); state at "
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
        "fallbacks": tuple(notes),
        "wall_seconds": time.perf_counter() - start,
        "compile_seconds": simulator.compile_seconds,
        "prepare_seconds": simulator.prepare_seconds})
    if status != "ok":
        raise SimulationError(message, t=float(result.t[-1]), state=Z[-1], result=result)
    return result


def _positive(what: str, x, unit: str = "") -> None:
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not (math.isfinite(x) and x > 0):
        unit = " of seconds" if unit == "s" else ""
        raise InputError(f"{what} must be a positive number{unit}, got {x!r}")


def _result(system, sim: Simulator, t, Z, p, status, message, stats) -> SimulationResult:
    U = np.column_stack([inp.evaluate(t) for inp in sim.inputs])
    return SimulationResult(t=t, u=U, z=Z, actuators=tuple(system.actuator_names),
                            coordinates=tuple(system.model.coordinate_names),
                            state_names=tuple(system.state_names()), status=status,
                            message=message, stats=stats,
                            evaluate_series=lambda: sim.outputs(t, Z, U, p),
                            evaluate_warnings=lambda r: simulation_warnings(r, system))
