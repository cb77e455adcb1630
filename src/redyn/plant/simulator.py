"""A compiled, reusable integrator of one hydraulic system with fixed inputs.

redyn's native BDF, compiled with the right-hand side, or CVODES through CasADi, which
also takes over where the BDF fails; both come from the system's ``Plant``
(``plant/compile.py``), the one place that compiles.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.native.cache import compile_seconds
from redyn.plant.compile import Plant
from redyn.plant.inputs import Input
from redyn.plant.system import HydraulicSystem

METHODS = ("bdf", "cvodes")
MAX_STEPS = 200000                     # most integrator steps between two output times
MIN_RTOL = 100 * np.finfo(float).eps   # below it the integrators cannot tell steps apart
WALL_LIMIT_REACHED = "the wall-time limit of the run was reached"
DEADLINE_PIECE = 10                    # CVODES outputs per call when a run has a deadline


class StepFailure(RuntimeError):
    """The integrator gave up after reaching t (s), for the reason why; x: the scaled
    states (k, n_z) at the output times it reached."""

    def __init__(self, x: np.ndarray, t: float, why: str):
        super().__init__(why)
        self.x, self.t, self.why = x, t, why


class Simulator:
    """A compiled, reusable integrator of one system with fixed inputs.

    system: the HydraulicSystem, or its Plant (to share compiled code between
    simulators); inputs: one Input (V) per cylinder; rtol, atol: default tolerances on the
    scaled state (``scale``: m, rad, 0.1 m/s, MPa; atol None: rtol), which ``step`` may
    override per call; compile: native code (cached on disk), else CasADi's virtual
    machine; max_steps: most steps between two output times; method: "bdf" (redyn's
    native BDF, the default when a C compiler works) or "cvodes". Where the BDF fails,
    CVODES takes over from the last output it reached (and ``step`` records that in
    ``notes``). ``ode(t, x, ode_parameters(p, t0))`` is the scaled right-hand side, the
    inputs' numbers among its parameters. ``step(x0s, p, t0, grid)`` integrates a scaled
    state (n_z,) from t0 over t0 + grid (s) and returns the scaled states (N, n_z), or
    raises StepFailure; ``outputs`` gives every output series. Thread-safe.
    ``simulate(..., simulator=sim)`` reuses one for many runs.
    """

    def __init__(self, system: HydraulicSystem | Plant, inputs: list[Input], rtol: float,
                 atol: float | None, compile: bool = True, max_steps: int = MAX_STEPS,
                 method: str | None = None):
        if method not in METHODS + (None,):
            raise InputError(f"method must be one of {', '.join(METHODS)}, not '{method}'")
        if method == "bdf" and not compile:
            raise InputError("method 'bdf' runs compiled code: it needs compile=True")
        plant = system if isinstance(system, Plant) else Plant(system, compile)
        self.plant, self.system, self.inputs = plant, plant.system, inputs
        self.compile = plant.compile
        self.rtol, self.atol = rtol, rtol if atol is None else atol
        self.scale = plant.scale
        self._ode = plant.ode(inputs)
        self.ode, self.input_values = self._ode.function, self._ode.input_values
        compiled_before, start = compile_seconds(), time.perf_counter()
        self.bdf = None
        if method != "cvodes" and plant.native:
            self.bdf = plant.bdf(self.ode)
            if self.bdf is None and method == "bdf":
                raise InputError("method 'bdf' needs a working C compiler; compiling the "
                                 "integrator failed (see the warning above)")
        elif method == "bdf":
            raise InputError("method 'bdf' needs a C compiler (none found; set CC)")
        if self.bdf is None:          # compiled now, counted in compile_seconds (the BDF's
            _ = self.ode_native       # fallback compiles it on first use)
        try:                          # the outputs, compiled now (once per plant)
            _ = plant.native_outputs if plant.native else plant.outputs
        except RuntimeError:          # the compiler failed (it warned): the virtual machine
            _ = plant.outputs
        self.prepare_seconds = time.perf_counter() - start
        self.compile_seconds = compile_seconds() - compiled_before
        self.max_steps = max_steps

    def outputs(self, t, Z, U, p) -> dict[str, np.ndarray]:
        """Every output series (N, ·) of the system at the samples t (N,), states Z (N, n_z)
        (``Plant.series``)."""
        return self.plant.series(t, Z, U, p)

    @property
    def method(self) -> str:
        """The integrator in use: "bdf" or "cvodes"."""
        return "bdf" if self.bdf is not None else "cvodes"

    def ode_parameters(self, p: np.ndarray, t0: float) -> np.ndarray:
        """The parameter vector of ``ode``: [p (n_p,), t0 (s), the inputs' numbers]."""
        return self._ode.parameters(p, t0)

    @property
    def ode_native(self) -> ca.Function:
        """The scaled right-hand side for CVODES: compiled on first use (cached on disk)."""
        return self.plant.compiled_ode(self.ode)

    def integrator(self, grid: np.ndarray, rtol: float | None = None,
                   atol: float | None = None) -> ca.Function:
        """CVODES over grid (s, from 0) at the given tolerances (default the simulator's)."""
        return self.plant.cvodes(self.ode, grid, self.rtol if rtol is None else rtol,
                                 self.atol if atol is None else atol, self.max_steps)

    def step(self, x0s: np.ndarray, p: np.ndarray, t0: float, grid: np.ndarray,
             notes: list | None = None, rtol: float | None = None,
             atol: float | None = None, deadline: float | None = None) -> np.ndarray:
        """Scaled states on t0 + grid (grid[0] = 0 excluded), from scaled x0s at t0, at
        tolerances rtol, atol (default the simulator's; atol None with rtol given: rtol).
        A failure of the BDF appends (t failed, why, t CVODES took over) to ``notes``.
        deadline (``time.perf_counter()`` s): CVODES then goes ``DEADLINE_PIECE`` outputs
        at a time and raises StepFailure once it has passed."""
        grid = grid[1:] if grid[0] == 0 and len(grid) > 1 else grid
        if rtol is None:
            rtol, atol = self.rtol, self.atol if atol is None else atol
        elif atol is None:
            atol = rtol
        if self.bdf is None:
            return self._cvodes(x0s, p, t0, grid, rtol, atol, deadline)
        sol = self.bdf.solve(x0s, self.ode_parameters(p, t0), grid, rtol=rtol,
                             atol=atol, max_steps=self.max_steps)
        if sol.success:
            return sol.x
        k = len(sol.x)
        t_from = grid[k - 1] if k else 0.0
        if notes is not None:
            notes.append((t0 + sol.stats["t"], sol.status, t0 + t_from))
        done = np.reshape(sol.x, (k, self.system.n_z))
        try:
            rest = self._cvodes(done[-1] if k else x0s, p, t0 + t_from, grid[k:] - t_from,
                                rtol, atol, deadline)
        except StepFailure as fail:
            raise StepFailure(np.vstack([done, np.reshape(fail.x, (-1, self.system.n_z))]),
                              fail.t, fail.why) from None
        return np.vstack([done, rest])

    def _cvodes(self, x0s, p, t0, grid, rtol, atol, deadline=None) -> np.ndarray:
        if deadline is not None and len(grid) > DEADLINE_PIECE:
            out, x, start = [], x0s, 0.0
            for k in range(0, len(grid), DEADLINE_PIECE):
                if time.perf_counter() > deadline:
                    raise StepFailure(np.reshape(out, (-1, self.system.n_z)), t0 + start,
                                      WALL_LIMIT_REACHED)
                piece = grid[k:k + DEADLINE_PIECE]
                try:
                    X = self._cvodes(x, p, t0 + start, piece - start, rtol, atol)
                except StepFailure as fail:
                    raise StepFailure(np.reshape(out + list(fail.x), (-1, self.system.n_z)),
                                      fail.t, fail.why) from None
                out += list(X)
                x, start = X[-1], piece[-1]
            return np.array(out)
        try:
            X = np.array(self.integrator(grid, rtol, atol)(x0=x0s, p=self.ode_parameters(p, t0))["xf"]).T
            if np.all(np.isfinite(X)):
                return X
        except RuntimeError:
            pass
        raise self._cvodes_failure(x0s, p, t0, grid, rtol, atol)

    def _cvodes_failure(self, xs, p, t0, grid, rtol, atol) -> StepFailure:
        """CVODES failed somewhere on the grid: go again sample by sample to keep
        everything up to the failure."""
        out = []
        for a, b in zip(np.append(0.0, grid[:-1]), grid):
            try:
                X = np.array(self.integrator(np.array([b - a]), rtol, atol)(
                    x0=xs, p=self.ode_parameters(p, t0 + a))["xf"]).T
                if not np.all(np.isfinite(X)):
                    return StepFailure(np.array(out), t0 + a, "non-finite state")
            except RuntimeError as exc:
                why = (str(exc).strip().splitlines() or ["no message"])[-1][:200]
                return StepFailure(np.array(out), t0 + a, why)
            out.append(X[-1])
            xs = X[-1]
        return StepFailure(np.array(out), t0 + grid[-1], "non-finite state")

