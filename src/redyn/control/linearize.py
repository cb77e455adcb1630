"""Linearization of the electro-hydraulic state-space model (paper eq. 33) at any state.

    δż = A δz + B δu,   δy = C δz + D δu,    A = ∂F/∂z, B = ∂F/∂u, C = ∂y/∂z, D = ∂y/∂u

exact, from the symbolic model (CasADi's algorithmic differentiation of the same
expressions the simulator integrates), with y = d (the cylinder lengths, eq. 33's output).
``discretize(period)`` is the zero-order-hold equivalent, Φ = e^{A T}, Γ = ∫₀ᵀ e^{A s} ds B
(one matrix exponential of the augmented matrix [[A, B], [0, 0]] T).

What the smoothing does to a linearization:

* Valve deadband: inside |k_v u| < x0 the flow gain is exactly zero, so B's columns are
  zero — the linear model sees no input. Just outside it the polynomial starts with
  c1 gmax/(1 − x0) per unit of x_v (c1 = 0.3 on the forging manipulator), a fraction of the
  slope at full opening. Linearize at a trimmed point (``trim``), never at u = 0.
* Coulomb friction: F_c sgn(ḋ) is smoothed as F_c tanh(ḋ/v_s); at ḋ = 0 it adds a viscous
  damping F_c/v_s (3e6 N s/m for the lift cylinder with v_s = 1 mm/s, a hundred times β),
  so a linearization at rest is heavily damped by an artefact of the smoothing; in motion
  (|ḋ| > 4 v_s) it adds nothing. The blocked-cylinder frequencies do not depend on it.
* Laminar core of the orifices (|Δp| < dp_laminar): a finite flow-pressure slope where the
  turbulent law has an infinite one; the pressure-flow coefficients there are the
  regularization's, not the valve's.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import expm

from redyn.errors import InputError
from redyn.plant.system import HydraulicSystem

_LOCAL = threading.local()


def _functions(system: HydraulicSystem) -> ca.Function:
    """lin(z, u, p) -> (F, A, B, C, D), built once per system (per thread)."""
    cache = _LOCAL.__dict__.setdefault("lin", weakref.WeakKeyDictionary())
    if system not in cache:
        s = system
        y = s.outputs["d"]
        jz, ju = ca.jacobian(s.zdot, s.z), ca.jacobian(s.zdot, s.u)
        cz, cu = ca.jacobian(y, s.z), ca.jacobian(y, s.u)
        zdot = ca.substitute(s.zdot, s.t, 0)
        cache[system] = ca.Function("linearization", [s.z, s.u, s.p],
                                    [ca.densify(x) for x in ca.cse([zdot, jz, ju, cz, cu])],
                                    ["z", "u", "p"], ["zdot", "A", "B", "C", "D"])
    return cache[system]


@dataclass(frozen=True)
class Mode:
    """One eigenvalue λ (1/s) of A: natural frequency |λ| (rad/s, and Hz), damping ratio
    −Re λ/|λ| (1 for a real stable pole, negative when unstable), and the state that
    dominates its eigenvector."""

    eigenvalue: complex
    natural_frequency: float   # rad/s
    damping: float             # -
    dominant_state: str

    @property
    def frequency_hz(self) -> float:
        return self.natural_frequency / (2 * np.pi)

    @property
    def oscillatory(self) -> bool:
        return abs(self.eigenvalue.imag) > 0


@dataclass(frozen=True, eq=False)
class Linearization:
    """A (n_z, n_z), B (n_z, m), C (m, n_z), D (m, m) at the state z (n_z,) and input u
    (m,) V, parameters p; zdot (n_z,) is F there (zero at a true operating point).
    Units: those of the state (m, m/s, Pa or rad, rad/s), u in V, y = d in m."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    z: np.ndarray
    u: np.ndarray
    zdot: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]

    def discretize(self, period: float) -> tuple[np.ndarray, np.ndarray]:
        """(Φ (n_z, n_z), Γ (n_z, m)): the zero-order-hold discretization at period T (s),
        x_{k+1} = Φ x_k + Γ u_k (C, D unchanged)."""
        if not (np.isfinite(period) and period > 0):
            raise InputError(f"the period must be a positive number of seconds, got {period!r}")
        n, m = self.B.shape
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = self.A, self.B
        E = expm(M * period)
        return E[:n, :n], E[:n, n:]

    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def modes(self) -> list[Mode]:
        """Every mode of A (one per complex pair), slowest first."""
        lam, vec = np.linalg.eig(self.A)
        out = []
        for k in np.argsort(np.abs(lam)):
            if lam[k].imag < 0:
                continue
            wn = float(abs(lam[k]))
            zeta = float(-lam[k].real / wn) if wn > 0 else 1.0
            # dominance measured in the states' natural scales (m, 0.1 m/s, MPa)
            weight = np.abs(vec[:, k]) / _scale(self.state_names)
            out.append(Mode(complex(lam[k]), wn, zeta,
                            self.state_names[int(np.argmax(weight))]))
        return out

    def to_statespace(self, period: float | None = None):
        """python-control's StateSpace (continuous, or discrete with ``period``); needs the
        optional package ``control`` (pip install control)."""
        try:
            import control
        except ImportError:
            raise InputError("to_statespace needs python-control: pip install control") from None
        if period is None:
            return control.ss(self.A, self.B, self.C, self.D, inputs=list(self.input_names),
                              outputs=list(self.output_names), states=list(self.state_names))
        Ad, Bd = self.discretize(period)
        return control.ss(Ad, Bd, self.C, self.D, period, inputs=list(self.input_names),
                          outputs=list(self.output_names), states=list(self.state_names))


def _scale(names) -> np.ndarray:
    return np.array([1e6 if n.startswith(("p_cap", "p_rod")) else
                     0.1 if n.startswith("ddot") or n.endswith("_dot") else 1.0 for n in names])


def linearize(system: HydraulicSystem, z, u, p=None) -> Linearization:
    """The exact linearization of ``system`` (a HydraulicSystem) at state z (n_z,) and
    input u (m,) V with parameters p (n_p,; default nominal). After ``WARM_CALLS`` calls
    on one system it runs from compiled code (``_Compiled``: a few µs a call), with the
    same checks and results."""
    entry = _COMPILED.get(id(system))        # (the compiled call, looked up inline)
    fast = entry[2] if entry is not None and entry[0]() is system else None
    if fast is None:
        fast = _compiled(system)
    if fast is not None:
        return fast(z, u) if p is None else fast(z, u, p)
    z = np.asarray(z, float).ravel()
    u = np.asarray(u, float).ravel()
    p = system.parameter_vector() if p is None else np.asarray(p, float)
    if z.shape != (system.n_z,) or u.shape != (system.n_act,):
        raise InputError(f"linearize needs z ({system.n_z},) and u ({system.n_act},), got "
                         f"{z.shape} and {u.shape}")
    _finite(z, u, p)
    out = [np.array(x) for x in _functions(system)(z, u, p)]
    if not all(np.all(np.isfinite(x)) for x in out):
        raise InputError(NOT_FINITE)
    zdot, A, B, C, D = out
    return Linearization(A, B, C, D, z, u, zdot.ravel(), *_names(system))


NOT_FINITE = ("the model is not finite at this state (a singular or unreachable "
              "configuration, or a pressure outside its range)")
#: Calls of ``linearize`` on one system in CasADi's virtual machine before it is compiled.
WARM_CALLS = 100
#: id(system) -> [a weak reference to it, its calls so far (-1: no compiler), the compiled
#: call once built]; the entry goes with its system. (A plain dict by id: a
#: WeakKeyDictionary lookup would cost a µs of the few a compiled call takes.)
_COMPILED: dict = {}
_LOCK = threading.Lock()


def _names(system: HydraulicSystem) -> tuple:
    return (tuple(system.state_names()), tuple(f"u_{a}" for a in system.actuator_names),
            tuple(f"d_{a}" for a in system.actuator_names))


def _compiled(system: HydraulicSystem):
    """The compiled linearize of ``system``, call(z, u[, p]), once warm (None before, or
    without a C compiler)."""
    key = id(system)
    entry = _COMPILED.get(key)
    if entry is None or entry[0]() is not system:
        with _LOCK:
            entry = _COMPILED.get(key)
            if entry is None or entry[0]() is not system:
                entry = _COMPILED[key] = [
                    weakref.ref(system, lambda _, key=key: _COMPILED.pop(key, None)), 0, None]
    if entry[2] is not None or entry[1] < 0:
        return entry[2]
    entry[1] += 1
    if entry[1] > WARM_CALLS:
        with _LOCK:
            if entry[2] is None and entry[1] >= 0:
                try:
                    entry[2] = _Compiled(system).call
                except RuntimeError:            # no compiler, or it failed (it warned)
                    entry[1] = -1
        return entry[2]
    return None


class _Compiled:
    """``linearize`` from compiled code: one C call (``native.function.direct``) that reads
    z, u, p, evaluates, checks every output finite and returns a new Linearization (new
    arrays; its z and u are the caller's arrays, as on the virtual machine's path); any
    other case (other types or shapes, NaN or inf in or out) goes to ``_checked``, the
    NativeFunction lean path with the checks and errors of the virtual machine's."""

    def __init__(self, system: HydraulicSystem):
        from redyn.native.cache import compiler
        from redyn.native.function import NativeFunction

        if compiler() is None:
            raise RuntimeError("no C compiler")
        f = _functions(system)
        s = system
        flat = ca.vertcat(*[ca.vec(x.T) for x in f(s.z, s.u, s.p)])
        self.n, self.m = s.n_z, s.n_act
        self._p = np.asarray(s.parameter_vector(), float)
        self._names = _names(s)
        n, m = self.n, self.m
        b = np.cumsum([0, n, n * n, n * m, m * n, m * m]).tolist()
        self._parts = [(b[0], b[1], None), (b[1], b[2], (n, n)), (b[2], b[3], (n, m)),
                       (b[3], b[4], (m, n)), (b[4], b[5], (m, m))]
        self._fn = NativeFunction(
            ca.Function("linearization_flat", [s.z, s.u, s.p], [flat]),
            direct={"parts": [(0, i, j, sh) for i, j, sh in self._parts], "echo": 2})
        #: call(z, u[, p]) -> Linearization: the one C call (p left out: nominal)
        self.call = self._fn.make_direct(
            self._checked, into=(Linearization, ("zdot", "A", "B", "C", "D", "z", "u"),
                                 dict(zip(("state_names", "input_names", "output_names"),
                                          self._names))),
            default=self._p) or self._checked

    def __call__(self, z, u, p=None) -> Linearization:
        return self.call(z, u) if p is None else self.call(z, u, p)

    def _checked(self, z, u, p=None) -> Linearization:
        c = self._fn.lean()
        n, m = self.n, self.m
        z, u = _vector(z, n), _vector(u, m)
        if z.shape != (n,) or u.shape != (m,):
            raise InputError(f"linearize needs z ({n},) and u ({m},), got {z.shape} and "
                             f"{u.shape}")
        if p is None:
            p = self._p
        elif p is not self._p:
            p = np.asarray(p, float)
            if p.shape != self._p.shape:
                raise InputError(f"linearize needs p {self._p.shape}, got {p.shape}")
        _finite(z, u, p)
        c.x[0][:] = z
        c.x[1][:] = u
        c.x[2][:] = p
        views = c.views
        if views is None:
            y = c.y[0]
            views = c.views = [y[i:j] if sh is None else y[i:j].reshape(sh)
                               for i, j, sh in self._parts]
        if c.call():
            raise InputError(NOT_FINITE)
        zdot, A, B, C, D = [v.copy() for v in views]
        return Linearization(A, B, C, D, z, u, zdot, *self._names)


def _finite(z, u, p) -> None:
    """InputError naming every argument that is not finite (a saturated valve would hide
    an infinite u in finite outputs)."""
    bad = [f"{k} {np.asarray(v)[~np.isfinite(v)][:3]}" for k, v in (("z", z), ("u", u), ("p", p))
           if not np.all(np.isfinite(v))]
    if bad:
        raise InputError(f"linearize needs finite z, u and p; not finite: {', '.join(bad)}")


def _vector(a, n: int) -> np.ndarray:
    if type(a) is np.ndarray and a.shape == (n,):
        return a
    return np.asarray(a, float).ravel()
