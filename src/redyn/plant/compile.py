"""The one compile boundary: a hydraulic system frozen into its numeric plant.

``Plant(system)`` takes the symbolic state-space model of eq. 33 (``system.HydraulicSystem``)
and is the only place where its CasADi graphs are transformed and handed to the compilers
of ``redyn.native``. Everything numeric that runs the machine comes from it:

* ``ode(inputs)``: the right-hand side scaled to order one (``scale``: m, rad, 0.1 m/s,
  MPa) with the valve inputs built in as functions of t, their numbers lifted into the
  parameter vector (runs whose inputs differ only in numbers share one library);
* ``held_ode``: the same with the inputs u held as parameters (zero-order hold over a
  control period: ``redyn codegen``'s ``step``, closed loops, co-simulation);
* ``bdf(ode)``: redyn's BDF in C compiled with that right-hand side and its Jacobian;
  ``cvodes(ode, grid, ...)``: CVODES on the compiled right-hand side (one per thread);
* ``outputs``: every output series of the system, compiled;
* ``rest_state``: the state at rest from cylinder lengths and rod pressures (static
  balance), with its Jacobian, for identification;
* ``sensitivities(ode, B, grid, rtol)``: the state and its forward sensitivities
  integrated together by CVODES from one compiled library;
* ``step_functions(prefix)``, ``step_integrator_source``: the held right-hand side, its
  Jacobian and the BDF entry that ``redyn codegen`` writes into the exported file — the
  functions and the integrator the simulator runs; ``carried_step_source``: the same
  integration carried from one call to the next (the FMU's doStep);
* ``native_function(f)``: any numeric function of the model compiled and called through
  ctypes (a few µs a call; ``redyn.control.FastModel``);
* ``sampled_loop(controller)``: ``held_ode``'s BDF, carried across the samples, in a C
  loop of control periods with a compiled controller between them
  (``native/loop.py``, ``redyn.control.simulate_closed_loop``), or the carried
  one-period step for a controller written in Python.

Every compiled function is cached in-process per form (and on disk by ``native.cache``).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.errors import SimulationError
from redyn.native.bdf import (
    NEWTON_TOL,
    NativeBDF,
    bdf_source,
    entry_source,
    held_jump,
    ode_pair,
)
from redyn.native.cache import c_source, compiled, compiler, external
from redyn.native.constants import lift_constants
from redyn.native.function import NativeFunction
from redyn.native.loop import SampledLoop
from redyn.plant.inputs import Input
from redyn.plant.rest import levers
from redyn.plant.system import HydraulicSystem

__all__ = ["NEWTON_TOL", "InputODE", "Plant", "SampledLoop", "state_scale"]


def state_scale(system: HydraulicSystem) -> np.ndarray:
    """Order-one scale (n_z,) of each state, the unit of the integrators' error control:
    m, rad, 0.1 m/s (0.1 rad/s), MPa."""
    def scale(name: str) -> float:
        if name.startswith(("p_cap", "p_rod", "p_supply")):
            return 1e6
        if name.startswith("ddot") or name.endswith("_dot"):
            return 0.1
        return 1.0
    return np.array([scale(name) for name in system.state_names()])


@dataclass(frozen=True, eq=False)
class InputODE:
    """The scaled right-hand side with the valve inputs built in: ``function(t, x, P)``
    with P = [p (n_p,), t0 (s, the time offset of the current call), the inputs' numbers
    ``input_values``]."""

    function: ca.Function
    input_values: np.ndarray

    def parameters(self, p: np.ndarray, t0: float) -> np.ndarray:
        return np.concatenate([p, [t0], self.input_values])


class Plant:
    """The frozen numeric plant of one ``HydraulicSystem``; ``compile``: native code
    (cached on disk), else CasADi's virtual machine (still exact)."""

    def __init__(self, system: HydraulicSystem, compile: bool = True):
        self.system, self.compile = system, compile
        self.scale = state_scale(system)
        self._forms: dict = {}
        #: what later layers compute once per plant (``reuse``'s simulators, a closed loop's
        #: pieces), held by the plant itself: gone with it (``Model.attached``)
        self.attached: dict = {}
        self._lock = threading.Lock()
        self._local = threading.local()

    def _once(self, key, build):
        """build() once per key for this plant (thread-safe)."""
        with self._lock:
            if key not in self._forms:
                self._forms[key] = build()
            return self._forms[key]

    @property
    def native(self) -> bool:
        """Whether a C compiler is used."""
        return self.compile and compiler() is not None

    # -- forms of the right-hand side ------------------------------------------------------
    def ode(self, inputs: list[Input]) -> InputODE:
        """The scaled right-hand side with ``inputs`` (one per cylinder, V) built in."""
        s = self.system
        t0, x = ca.SX.sym("t0"), ca.SX.sym("x", s.n_z)
        u, c, values = lift_constants(
            ca.vertcat(*[inp.to_casadi(s.t + t0) for inp in inputs]), ca.vertcat(s.t, t0))
        sc = ca.DM(self.scale)
        ode = ca.substitute(ca.substitute(s.zdot, s.u, u), s.z, x * sc) / sc
        f = ca.Function("ode", [s.t, x, ca.vertcat(s.p, t0, c)], [ode], ["t", "x", "p"], ["ode"])
        return InputODE(f, values)

    @property
    def held_ode(self) -> ca.Function:
        """ode(t, x, [p (n_p,), u (m,)]): the scaled right-hand side with u held."""
        def build():
            s = self.system
            x, sc = ca.SX.sym("x", s.n_z), ca.DM(self.scale)
            ode = ca.substitute(s.zdot, s.z, x * sc) / sc
            return ca.Function("held_ode", [s.t, x, ca.vertcat(s.p, s.u)], [ode],
                               ["t", "x", "p"], ["ode"])
        return self._once("held_ode", build)

    # -- compiled --------------------------------------------------------------------------
    def bdf(self, ode: ca.Function) -> NativeBDF | None:
        """redyn's BDF compiled with ``ode``; None without a working compiler (it warned)."""
        if not self.native:
            return None
        def build():
            try:
                return NativeBDF(ode)
            except RuntimeError:
                return None
        return self._once(("bdf", ode.serialize()), build)

    def compiled_ode(self, ode: ca.Function) -> ca.Function:
        """``ode`` compiled with its derivatives, for CVODES (the function itself without
        compiling)."""
        if not self.compile:
            return ode
        return self._once(("ode", ode.serialize()), lambda: compiled(ode))

    def cvodes(self, ode: ca.Function, grid: np.ndarray, rtol: float, atol: float,
               max_steps: int) -> ca.Function:
        """A CVODES integrator of ``ode`` over grid (s, from 0), for this thread only:
        CasADi's integrators keep their memory in the object, so each thread has its own."""
        cache = self._local.__dict__.setdefault("cvodes", {})
        key = (id(ode), np.asarray(grid, float).tobytes(), rtol, atol, max_steps)
        if key not in cache or cache[key][0] is not ode:   # (an id may be reused)
            t, x = ca.MX.sym("t"), ca.MX.sym("x", self.system.n_z)
            p = ca.MX.sym("p", ode.numel_in(2))
            dae = {"x": x, "p": p, "t": t, "ode": self.compiled_ode(ode)(t, x, p)}
            opts = {"reltol": rtol, "abstol": atol, "max_num_steps": max_steps,
                    "disable_internal_warnings": True,   # failures raise, located, above
                    "show_eval_warnings": False}         # (no "NaN detected" lines: quiet)
            cache[key] = (ode, ca.integrator("sim", "cvodes", dae, 0.0, grid, opts))
        return cache[key][1]

    @property
    def outputs(self) -> ca.Function:
        """Every output series: outputs(t, z, u, p) -> d, ḋ, ..., compiled."""
        f = self.system.output_function
        return self._once("outputs", lambda: compiled(f, derivatives=False) if self.compile
                          else f)

    @property
    def native_outputs(self):
        """``outputs`` as a NativeFunction (``.batch`` over samples in one C loop)."""
        f = self.system.output_function
        return self._once("native_outputs", lambda: NativeFunction(f))

    def series(self, t, Z, U, p) -> dict[str, np.ndarray]:
        """Every output series (N, ·) at the samples t (N,) s of the states Z (N, n_z),
        inputs U (N, m) V and parameters p (n_p,): one C loop over the samples (the CasADi
        map without a compiler). Raises SimulationError naming the first sample whose
        series are not finite (a singular or unreachable configuration)."""
        N = len(t)
        if self.native:
            try:
                outs = self.native_outputs.batch(t[:, None], Z, U, np.broadcast_to(p, (N, len(p))))
                return dict(zip(self.system.outputs, outs if isinstance(outs, tuple) else (outs,)))
            except (ValueError, RuntimeError):    # not finite (located below), or no compiler
                pass
        outs = self.output_map(N)(t[None, :], Z.T, U.T, np.repeat(p[:, None], N, axis=1))
        series = {k: np.array(v).T for k, v in zip(self.system.outputs, outs)}
        for k, v in series.items():
            bad = ~np.all(np.isfinite(v), axis=1)
            if bad.any():
                i = int(np.argmax(bad))
                raise SimulationError(f"the series '{k}' is not finite from t = {t[i]:.6g} s on "
                                      "(a singular or unreachable configuration)", t=float(t[i]),
                                      state=Z[i])
        return series

    def output_map(self, N: int) -> ca.Function:
        """``outputs`` over N samples at once, for this thread."""
        cache = self._local.__dict__.setdefault("maps", {})
        if N not in cache:
            cache[N] = self.outputs.map(N)
        return cache[N]

    @property
    def rest_state(self) -> ca.Function:
        """(z (n_z,), ∂z/∂d (n_z, m), ∂z/∂p_rod (n_z, m), ∂z/∂p (n_z, n_p)) =
        rest_state(d (m,) m, p_rod (m,) Pa, p (n_p,)): at rest at lengths d with rod
        pressures p_rod, cap pressures from the static balance a1 P1 − a2 P2 = G_d(d, p)
        through the drive's levers (``rest.levers``: a rack's r (A1, A2) of p, ...; the
        masses are parameters); spool states, if any, closed and at rest; a supply
        with a state at its nominal pressure with the valves closed. Fully actuated
        machines in actuator coordinates only."""
        def build():
            s, model = self.system, self.system.model
            m, sym = model.n_act, s.symbolic
            d, pr = ca.SX.sym("d", m), ca.SX.sym("p_rod", m)
            gd = ca.substitute(ca.substitute(sym.G_d, sym.d_sym, d), sym.ddot_sym, ca.DM.zeros(m))
            values = {k: s.p[i] for i, k in enumerate(s.parameter_names)}
            rows = []
            for i, (name, act) in enumerate(model.mechanism.actuators.items()):
                a1, a2 = levers(name, act, d[i], values)     # G_d = a1 P1 − a2 P2 at d
                rows += [d[i], 0, (gd[i] + a2 * pr[i]) / a1, pr[i]]
            tail = s._pack(np.zeros((2, m)), np.zeros(m), np.zeros(m))[4 * m:]
            z = ca.vertcat(*rows, ca.DM(tail))
            return ca.Function("rest_state", [d, pr, s.p],
                               [z, ca.jacobian(z, d), ca.jacobian(z, pr), ca.jacobian(z, s.p)])
        return self._once("rest_state", build)

    def sensitivities(self, ode: InputODE, B: np.ndarray, grid: np.ndarray, rtol: float,
                      max_steps: int) -> ca.Function:
        """CVODES integrating the scaled state x and its sensitivities S = ∂x/∂w together:
        S' = g_x S + g_P B with B = ∂P/∂w (n_P, n_w) for the ode's parameter vector P,
        over grid (s, from 0, excluded). Input x0 = [x (n_z,), vec(S) (n_z n_w,)], p = P.
        B may also be a function of P (SX (n_P,) -> SX (n_P, n_w)): unknowns w that P
        depends on nonlinearly (identification's base parameters), ∂P/∂w at the current P.
        Every entry is under CVODES's error control; the Newton matrix is the
        block-diagonal I − γ g_x (as CVODES's own simultaneous corrector), so this
        integrator must not itself be differentiated."""
        nz, f = self.system.n_z, ode.function
        n_P = f.numel_in(2)
        tt, xx, pp = ca.SX.sym("t"), ca.SX.sym("x", nz), ca.SX.sym("p", n_P)
        dP_dw = B(pp) if callable(B) else ca.DM(B)
        nw = dP_dw.shape[1]
        g = f(tt, xx, pp)
        S = ca.SX.sym("S", nz, nw)
        gx = ca.jacobian(g, xx)
        Sdot = ca.mtimes(gx, S) + ca.mtimes(ca.jacobian(g, pp), dP_dw)
        xa = ca.vertcat(xx, ca.vec(S))
        na = xa.shape[0]
        aug = ca.Function("sens_ode", [tt, xa, pp], [ca.vertcat(g, ca.vec(Sdot))],
                          ["t", "x", "p"], ["ode"])
        out = ca.SX.sym("out", na)
        jac = ca.Function("jac_sens_ode", [tt, xa, pp, out],
                          [ca.SX(na, 1), ca.diagcat(*([gx] * (1 + nw))), ca.SX(na, n_P)],
                          ["t", "x", "p", "out_ode"], ["jac_ode_t", "jac_ode_x", "jac_ode_p"])
        key = f"sens_ode\0{aug.serialize()}\0{jac.serialize()}"
        native = (external("sens_ode", "sens_ode", key, lambda: [aug, jac]) if self.compile
                  else None)
        opts = {"reltol": rtol, "abstol": rtol, "max_num_steps": max_steps,
                "disable_internal_warnings": True,       # failures raise, located, above
                "show_eval_warnings": False}             # (no "NaN detected" lines: the
        #                                                  caller counts its failures)
        if native is not None:
            T, X, P = ca.MX.sym("t"), ca.MX.sym("x", na), ca.MX.sym("p", n_P)
            dae = {"t": T, "x": X, "p": P, "ode": native(T, X, P)}
        else:   # no compiler: the same equations in CasADi's virtual machine
            dae = {"t": tt, "x": xa, "p": pp, "ode": aug(tt, xa, pp)}
        return ca.integrator("sensitivities", "cvodes", dae, 0.0, grid, opts)

    # -- C for export ------------------------------------------------------------------------
    def step_functions(self, prefix: str) -> tuple[ca.Function, ca.Function]:
        """(``<prefix>_held_ode``, ``<prefix>_held_jac``): ``held_ode`` and its Jacobian as
        the simulator's integrator evaluates them, for an exporter's C generator."""
        return ode_pair(self.held_ode, (f"{prefix}_held_ode", f"{prefix}_held_jac"))

    @staticmethod
    def step_integrator_source(prefix: str, rhs: ca.Function, jac: ca.Function) -> tuple[str, str]:
        """(C text, entry name): redyn's BDF (lu.c, bdf.c) and its entry ``<prefix>_bdf`` over
        the C of ``step_functions`` (which must precede it in the file)."""
        entry = f"{prefix}_bdf"
        return bdf_source(rhs.numel_in(1)) + entry_source(entry, rhs, jac), entry

    def carried_step_source(self, prefix: str) -> tuple[str, str]:
        """(C text, entry name): ``step_functions``, the jump of a new held input
        (``held_jump``), redyn's BDF and its carried entry ``<prefix>_bdf``
        (``_memory_size``, ``_begin``, ``_advance``): ``held_ode``'s integration carried
        from one call to the next, as ``sampled_loop``'s; self-contained (libm only)."""
        rhs, jac = self.step_functions(prefix)
        jump = held_jump(rhs, self.system.u.numel(), f"{prefix}_held_jump")
        entry = f"{prefix}_bdf"
        text = c_source([rhs, jac] + ([jump] if jump is not None else []), f"{prefix}_carried")
        return (text + bdf_source(rhs.numel_in(1))
                + entry_source(entry, rhs, jac, carry=True, jump=jump)), entry

    # -- for redyn.control ------------------------------------------------------------------
    def native_function(self, f: ca.Function) -> NativeFunction:
        """``f`` (dense vector inputs and outputs) compiled and called through ctypes: a few
        µs per call, ``.batch`` for row-stacked arrays; cached per function."""
        return self._once(("native", f.serialize()), lambda: NativeFunction(f))

    def sampled_loop(self, controller: ca.Function | None = None) -> SampledLoop:
        """``held_ode``'s BDF and ``controller`` (see ``SampledLoop``) in one library, cached;
        without a controller only the one-period step. Needs a C compiler (RuntimeError)."""
        key = ("loop", None if controller is None else controller.serialize())
        ode = self.held_ode          # outside _once: its lock is not re-entrant
        n_u = self.system.u.numel()
        return self._once(key, lambda: SampledLoop(ode, controller, n_u))
