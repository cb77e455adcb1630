"""A compiled, reusable integrator of one hydraulic system with fixed inputs.

redyn's native BDF (``native/bdf.py``), compiled with the right-hand side, or CVODES
through CasADi, which also takes over where the BDF fails.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from redyn.errors import InputError, SimulationError
from redyn.native.bdf import NativeBDF
from redyn.native.cache import COMPILE_SECONDS, compiled, compiler, lift_constants
from redyn.plant.inputs import Input
from redyn.plant.system import HydraulicSystem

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


