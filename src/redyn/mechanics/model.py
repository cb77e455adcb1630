"""A loaded machine: its mechanism and the compiled closed-form functions (numeric side).

``Model`` is immutable: it holds what the machine is (``mechanism``), its explicit
expressions (``symbolic``) and CasADi functions built from them. States go in as arrays,
results come out as arrays; no state is stored. All arrays are SI: q in rad, d in m, f in N
(positive extending), times in s.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from redyn.errors import (
    InputError,
    ModelFileError,
    SingularConfigurationError,
    UnreachableError,
)
from redyn.mechanics.fast_path import FastPath
from redyn.mechanics.mechanism import Mechanism, shown
from redyn.mechanics.singularity import SINGULAR, TOGGLE_ANGLE, lever_ratio, lever_ratio_sx
from redyn.mechanics.symbolic import SymbolicModel, build


@dataclass(frozen=True)
class ModulePieces:
    """One module at one state: D_i (n_i, n_i), H_Ci (n_i, n_i, n_i), g_i (n_i,),
    J_i (n_i, n) and H_i (n_i, n, n), with q̇_i = J_i q̇ and q̈_i = J_i q̈ + q̇ᵀ H_i q̇."""

    name: str
    kind: str
    D: np.ndarray
    H_C: np.ndarray
    g: np.ndarray
    J: np.ndarray
    H: np.ndarray


def _as_vector(x, size: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (size,):
        raise InputError(f"{what} must have shape ({size},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what} contains NaN or inf: {a}")
    return a


def _finite(values, what: str, q=None):
    for v in values:
        if not np.all(np.isfinite(v)):
            raise SingularConfigurationError(f"{what} is not finite at this state "
                                             f"(q = {None if q is None else np.round(q, 6)})", q)
    return values


class Model:
    """A machine with its explicit reduced dynamic model.

    n coordinates q (rad), m cylinders with lengths d (m). Built from a ``Mechanism``.
    """

    def __init__(self, mechanism: Mechanism):
        self.mechanism = mechanism
        self.symbolic: SymbolicModel = build(mechanism)
        s = self.symbolic
        self.n, self.n_act = mechanism.n, mechanism.n_act
        self._kin = ca.Function("kinematics", [s.q], [s.d, s.J, ca.vertcat(*[ca.vec(h) for h in s.H])
                                                        if s.H else ca.SX(0, 1)])
        self._joint = ca.Function("joint_space", [s.q, s.qdot], [s.M, s.Cqd, s.G])
        self._fd = ca.Function("forward_dynamics", [s.q, s.qdot, s.f], [s.qddot])
        self._points = ca.Function("points", [s.q], list(s.points.values()))
        self._mu = ca.Function("transmission", [s.q], [ca.vertcat(*s.transmission.values())]
                               if s.transmission else [ca.SX(0, 1)])
        if s.q_of_d is not None:
            self._inv = ca.Function("inverse_position", [s.d_sym], [s.q_of_d])
            self._act = ca.Function("actuator_space", [s.d_sym, s.ddot_sym],
                                    [s.D_d, s.Cd_dd, s.G_d])
        self._positions = None
        #: what later layers compute once per model (``plant.reuse``'s plants), held by the
        #: model itself so that it goes with the model (a global dict keyed weakly by the
        #: model would keep it alive: its values refer back to the model)
        self.attached: dict = {}
        _validate(self)
        self._J_reference = self.kinematics(mechanism.q_reference)[1]   # (m, n) m/rad

    # -- names ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.mechanism.name

    @property
    def coordinate_names(self) -> list[str]:
        return [c.name for c in self.mechanism.coordinates]

    @property
    def actuator_names(self) -> list[str]:
        return list(self.mechanism.actuators)

    @property
    def fully_actuated(self) -> bool:
        return self.symbolic.q_of_d is not None

    # -- kinematics ----------------------------------------------------------------------
    def kinematics(self, q):
        """(d, J, H) at q (n,) rad: cylinder lengths d (m,) in m, J = ∂d/∂q (m, n) in m/rad
        and H (m, n, n) in m/rad², so that d̈ = J q̈ + q̇ᵀ H q̇."""
        fast = self._fast.get("kinematics")
        if fast is not None:
            return fast(q)
        q = _as_vector(q, self.n, "q")
        d, J, Hf = (np.array(x) for x in self._kin(q))
        H = Hf.reshape(self.n_act, self.n, self.n, order="C")
        # ca.vec stacks column-major; every H[k] is symmetric, so the order is immaterial.
        return _finite((d.ravel(), J.reshape(self.n_act, self.n), H), "kinematics", q)

    def points(self, q) -> dict[str, np.ndarray]:
        """Base-frame positions [Y, Z] (2,) in m of every named point (fixed points and
        "link.point") at q (n,) rad."""
        q = _as_vector(q, self.n, "q")
        if not self.symbolic.points:
            return {}
        return {k: np.array(v).ravel() for k, v in zip(self.symbolic.points, self._points(q))}

    def positions(self, q) -> dict[str, np.ndarray]:
        """3-D base-frame positions (3,) in m of every named point at q (n,) rad: on a
        slewing machine the plane's points carried by the slew (X, Y, Z up) and the
        carriage's ("carriage.P"); on a planar machine (0, Y, Z)."""
        q = _as_vector(q, self.n, "q")
        if self._positions is None:
            s = self.symbolic
            self._positions = ca.Function("positions", [s.q], list(s.positions.values()))
        values = self._positions(q)
        values = [values] if not isinstance(values, (list, tuple)) else values
        return {k: np.array(v).ravel() for k, v in zip(self.symbolic.positions, values)}

    def to_actuator(self, q, qdot):
        """(d (m,) in m, ḋ (m,) in m/s) of the cylinders at q (n,) rad, q̇ (n,) rad/s."""
        fast = self._fast.get("to_actuator")
        if fast is not None:
            return fast(q, qdot)
        d, J, _ = self.kinematics(q)
        return d, J @ _as_vector(qdot, self.n, "qdot")

    def from_actuator(self, d, ddot, reference=None):
        """(q (n,) rad, q̇ (n,) rad/s) for cylinder lengths d (m,) in m and velocities
        ḋ (m,) in m/s; fully actuated machines only, on the branch of the reference
        configuration — or, where a toggle lies inside the declared range (``toggles``),
        the one on the side of the toggles of ``reference`` (n,) rad (continuing from it),
        and without one the only one inside the range (``assemblies.py``). Raises UnreachableError or SingularConfigurationError (also
        where d is reached twice inside the range and no reference is given)."""
        self._require_actuator_space()
        if reference is None and not self.toggles:
            fast = self._fast.get("from_actuator")
            if fast is not None:
                return fast(d, ddot)
        d = _as_vector(d, self.n_act, "d")
        if reference is not None or self.toggles:
            from redyn.mechanics.assemblies import choose

            ref = None if reference is None else _as_vector(reference, self.n, "reference")
            q = choose(self, d, ref)
        else:
            q = np.array(self._inv(d)).ravel()
        if not np.all(np.isfinite(q)):
            raise UnreachableError(
                f"cylinder lengths d = {d} m cannot be reached by the mechanism", None)
        _, J, _ = self.kinematics(q)
        self._check_regular(J, q)
        self.check_toggle(q)
        return q, np.linalg.solve(J, _as_vector(ddot, self.n_act, "ddot"))

    def transmission_angles(self, q) -> dict[str, float]:
        """{dyad: transmission angle (deg)} at q (n,) rad: the acute angle between the two
        bodies at each dyad's inner pin, for the dyads that close the mechanism from q
        ("rocker/coupler") and those that give q from d ("bucket cylinder/rocker"); 0 is a
        toggle, 90 is best. Empty for a machine without dyads."""
        q = _as_vector(q, self.n, "q")
        mu = np.degrees(np.array(self._mu(q)).ravel())
        return dict(zip(self.symbolic.transmission, mu))

    def transmission_series(self, Q) -> np.ndarray:
        """Transmission angles (N, k) deg of the k dyads (``symbolic.transmission``) at the
        N configurations Q (N, n) rad, in one evaluation."""
        Q = np.asarray(Q, float)
        k = len(self.symbolic.transmission)
        if not k or not len(Q):
            return np.zeros((len(Q), k))
        return np.degrees(np.array(self._mu.map(len(Q))(Q.T))).T.reshape(len(Q), k)

    def check_toggle(self, q) -> None:
        """Raise SingularConfigurationError if a dyad is within TOGGLE_ANGLE of a toggle."""
        for name, mu in self.transmission_angles(q).items():
            if not mu >= TOGGLE_ANGLE:
                raise SingularConfigurationError(
                    f"dyad {name} at a toggle: transmission angle {mu:.3g} deg (< "
                    f"{TOGGLE_ANGLE:g} deg) at q = {np.round(q, 6)} rad", q)

    # -- dynamics ------------------------------------------------------------------------
    def joint_space(self, q, qdot):
        """(M (n, n) kg m², C q̇ (n,) N m, G (n,) N m) of M q̈ + C q̇ + G = Jᵀ f (eq. 12)
        at q (n,) rad, q̇ (n,) rad/s."""
        fast = self._fast.get("joint_space")
        if fast is not None:
            return fast(q, qdot)
        q = _as_vector(q, self.n, "q")
        out = [np.array(x) for x in self._joint(q, _as_vector(qdot, self.n, "qdot"))]
        return _finite((out[0], out[1].ravel(), out[2].ravel()), "joint-space dynamics", q)

    def forward_dynamics(self, q, qdot, f):
        """q̈ (n,) in rad/s² at q (n,) rad, q̇ (n,) rad/s for cylinder forces f (m,) in N,
        positive extending. Raises SingularConfigurationError at a toggle (the lever ratio
        of J below SINGULAR, as ``from_actuator``): the forces cannot move the machine."""
        fast = self._fast.get("forward_dynamics")
        if fast is not None:
            return fast(q, qdot, f)
        q = _as_vector(q, self.n, "q")
        qdd, lever = (np.array(x).ravel() for x in self._fd_lever(
            q, _as_vector(qdot, self.n, "qdot"), _as_vector(f, self.n_act, "f")))
        if lever.size != 1:
            lever = lever_ratio(lever.reshape(self.n_act, self.n), self._J_reference)
        if not np.ravel(lever)[0] >= SINGULAR:
            self._check_regular(self.kinematics(q)[1], q)
        return _finite((qdd,), "forward dynamics", q)[0]

    @cached_property
    def _fd_lever(self) -> ca.Function:
        """(q̈, lever ratio of J) at (q, q̇, f); J itself (row-major) for more than three
        cylinders, whose ratio is NumPy's (``singularity.lever_ratio``)."""
        s = self.symbolic
        lever = lever_ratio_sx(s.J, self._J_reference)
        return ca.Function("forward_dynamics_lever", [s.q, s.qdot, s.f],
                           [s.qddot, ca.vec(s.J.T) if lever is None else lever])

    @cached_property
    def toggles(self):
        """The toggles inside the declared ranges (tuple of ``toggles.Toggle``): found
        once, on the lines through the reference configuration (``toggles.py``)."""
        from redyn.mechanics.toggles import find_toggles

        return find_toggles(self)

    @cached_property
    def _other_assemblies(self) -> list:
        from redyn.mechanics.assemblies import other_assemblies

        return other_assemblies(self)

    @cached_property
    def native_forward_dynamics(self):
        """q̈ = fd(q, q̇, f) compiled to C and called through ctypes: a few µs per call,
        ``.batch(Q, QD, F)`` for (N, ·) arrays. No input checks: the fast path."""
        from redyn.native.function import NativeFunction
        return NativeFunction(self._fd)

    @cached_property
    def _fast(self) -> FastPath:
        """The methods compiled after their first calls (``fast_path.py``)."""
        return FastPath(self)

    def actuator_space(self, d, ddot):
        """(D_d (m, m) kg, C_d ḋ (m,) N, G_d (m,) N) of D_d d̈ + C_d ḋ + G_d = f (eq. 15)
        at d (m,) in m, ḋ (m,) in m/s (fully actuated machines), on the assembly of the
        reference configuration; where a toggle lies inside the declared range, d must
        be reached there alone (else SingularConfigurationError: use ``joint_space``)."""
        self._require_actuator_space()
        if not self.toggles:
            fast = self._fast.get("actuator_space")
            if fast is not None:
                return fast(d, ddot)
        q, _ = self.from_actuator(d, ddot)
        if self.toggles and not np.allclose(q, np.array(self._inv(np.asarray(d, float))).ravel(),
                                            rtol=0, atol=1e-9):
            raise SingularConfigurationError(
                f"d = {np.asarray(d, float)} m is reached inside the declared range on the "
                "other side of a toggle, where the actuator-space form (eq. 15) of the "
                "reference's assembly does not hold: use joint_space at "
                f"q = {np.round(q, 6)} rad", q)
        out = [np.array(x) for x in self._act(_as_vector(d, self.n_act, "d"),
                                              _as_vector(ddot, self.n_act, "ddot"))]
        return _finite((out[0], out[1].ravel(), out[2].ravel()), "actuator-space dynamics", q)

    # -- the regressor (mechanics/regressor.py) -----------------------------------------
    def regressor(self, q, qdot, qddot) -> np.ndarray:
        """Y (n, n_π) with M q̈ + C q̇ + G = Y π at q (n,) rad, q̇ (n,) rad/s, q̈ (n,)
        rad/s²; π in the order of ``inertial_names`` (per body m, m c_x, m c_y, I_O:
        ``mechanics.inertial``), its values ``inertial_vector()``."""
        args = [_as_vector(x, self.n, k) for x, k in ((q, "q"), (qdot, "qdot"), (qddot, "qddot"))]
        return _finite((self._regressor(*args),), "regressor", args[0])[0]

    def actuator_regressor(self, d, ddot, dddot) -> np.ndarray:
        """Y_d (m, n_π) with D_d d̈ + C_d ḋ + G_d = f = Y_d π at d (m,) m, ḋ (m,) m/s,
        d̈ (m,) m/s² (fully actuated machines)."""
        from redyn.mechanics.regressor import actuator_regressor
        self._require_actuator_space()
        args = [_as_vector(x, self.n_act, k) for x, k in ((d, "d"), (ddot, "ddot"),
                                                           (dddot, "dddot"))]
        return _finite((actuator_regressor(self, self._regressor, *args),), "regressor")[0]

    @property
    def inertial_names(self) -> list[str]:
        """Names of π: "links.boom.m", "links.boom.mc_x", ..., "payload.I_O"."""
        return list(self._regressor.names)

    def inertial_vector(self, parameters=None) -> np.ndarray:
        """π (n_π,) of the file's mass properties, ``parameters`` (inertial parameters by
        name: "links.boom.mass", "payload.mass", ...) overriding them."""
        from redyn.mechanics.inertial import inertial_parameters, standard_parameters
        known = inertial_parameters(self.mechanism)
        unknown = sorted(set(parameters or {}) - set(known))
        if unknown:
            raise InputError(f"unknown inertial parameters {unknown} (known: {', '.join(known)})")
        return standard_parameters(self.mechanism, parameters)

    def base_parameters(self, count: int = 60, seed: int = 0):
        """The identifiable combinations of π (``regressor.BaseParameters``), by a QR on
        ``count`` random states."""
        from redyn.mechanics.regressor import base_parameters
        return base_parameters(self._regressor, count, seed)

    @cached_property
    def _regressor(self):
        from redyn.mechanics.regressor import Regressor
        return Regressor(self.mechanism)

    def modules(self, q) -> list[ModulePieces]:
        """The module pieces D_i, H_Ci, g_i, J_i, H_i at q, for inspection."""
        q = _as_vector(q, self.n, "q")
        return [_evaluate_module(self, m, q) for m in self._module_functions]

    @cached_property
    def _module_functions(self):
        s, out = self.symbolic, []
        for term, mod in zip(s.modules, self.mechanism.modules):
            dyn, ni = term.dynamics, term.dynamics.D.shape[0]
            H = term.H if term.H is not None else [ca.SX.zeros(self.n, self.n)] * ni
            f = ca.Function(f"module_{term.name}", [s.q],
                            [dyn.D, ca.vertcat(*[ca.vec(h) for h in dyn.H_C]), dyn.g, term.J,
                             ca.vertcat(*[ca.vec(h) for h in H])])
            out.append((term.name, mod.kind, ni, f))
        return out

    # -- checks --------------------------------------------------------------------------
    def _require_actuator_space(self):
        if not self.fully_actuated:
            raise InputError(f"model '{self.name}' has no actuator-space form: "
                             f"{self.symbolic.inverse_reason}")

    def _check_regular(self, J, q):
        """Raise at a toggle: the lever ratio of J (``singularity.py``) below SINGULAR."""
        if not lever_ratio(J, self._J_reference) >= SINGULAR:
            raise SingularConfigurationError(
                f"singular configuration at q = {np.round(q, 6)} rad: a cylinder is aligned "
                "with the radius it drives (J = dd/dq is not invertible)", q)


def _evaluate_module(model: Model, entry, q) -> ModulePieces:
    name, kind, ni, f = entry
    D, HC, g, J, H = (np.array(x) for x in f(q))
    return ModulePieces(name, kind, D, HC.reshape(ni, ni, ni), g.ravel(), J,
                        H.reshape(ni, model.n, model.n))


def _validate(model: Model) -> None:
    """Check that every loop closes (at the reference and across the working range), that
    the cylinders close at the reference, and that the reference is not singular."""
    mech = model.mechanism
    q = mech.q_reference
    # A loop must close at the reference and stay closed in motion (a parallelogram whose
    # sides differ closes at one configuration only): check across the working range.
    rng = np.random.default_rng(0)
    lo, hi = (np.array([getattr(c, k) for c in mech.coordinates]) for k in ("lower", "upper"))
    for k, qk in enumerate([q] + [rng.uniform(lo, hi) for _ in range(8)]):
        pts = model.points(qk)
        for name, a, b in mech.loops:
            gap = float(np.linalg.norm(pts[a] - pts[b]))
            if gap > 1e-5:
                where = ("at the reference configuration" if k == 0 else
                         f"in motion (at q = {shown(mech.coordinates, qk, 3)})")
                raise ModelFileError(f"the loop does not close {where}: {a} and {b} are "
                                     f"{gap:.4g} m apart", mech.source,
                                     mech.loop_fields.get(name, f"loops.{name}"))
    d, J, _ = model.kinematics(q)
    for k, (name, act) in enumerate(mech.actuators.items()):
        lo, hi = ((act.s_min, act.s_min + act.stroke) if name in mech.cylinders
                  else (act.lower, act.upper))
        if not lo - 1e-9 <= d[k] <= hi + 1e-9:
            raise ModelFileError(f"the cylinder cannot close at the reference configuration: "
                                 f"d = {d[k]:.6g} m lies outside its stroke [{lo:.6g}, {hi:.6g}] m",
                                 mech.source, f"actuators.{name}")
    if lever_ratio(J, J) < SINGULAR:      # 1/cond J at the reference itself
        raise ModelFileError("singular configuration at the reference: J = dd/dq is not "
                             f"invertible (q = {np.round(q, 6)} rad)", mech.source, "coordinates")
