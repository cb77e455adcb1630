"""A planned experiment's motion and Fisher information, from the model's own sensitivities.

The designer (``design.py``) needs, for many candidate inputs, what identification would
see: the planned motion and the Jacobian of the residuals with respect to the unknowns.
:class:`PlanModel` integrates the scaled state x and its forward sensitivities S = ∂x/∂w
by CVODES from compiled code (``Plant.sensitivities``, the integrator ``identify`` uses),
one segment of a multilevel plan (``excitation.py``) at a time: the segment's input is a
ramp from level a to level b (V) over 1/rate s, then held, with a, b and the rate among
the ODE's run-time parameters, so every segment, candidate and parameter set runs on one
compiled library. A machine with fewer cylinders than coordinates (a hanging load) is
planned in joint coordinates, its channels the lengths d(q) and pressures the record
measures (``plan_joint.py``).

The unknowns w and the residual weights are those of :class:`~redyn.identification.
sensitivities.Problem`: the fitted parameters normalized by their nominal values, then
per cylinder the initial position offset (1 mm) and, with pressures, the initial rod
pressure (0.1 MPa); positions and pressures at every sample divided by their noise
(position: sqrt(σ² + q²/12)). So J = ∂(r/σ)/∂w and the Fisher information JᵀJ are the ones
``identify`` computes at the same point, and sqrt(diag((JᵀJ)⁻¹)) its standard errors for
χ²/dof = 1 (tests/test_design.py checks both against ``Problem`` and finite differences).
"""

from __future__ import annotations

import math
from typing import Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.identification.plan_joint import JointChannels
from redyn.identification.sensors import (
    MIN_POSITION_NOISE,
    MIN_PRESSURE_NOISE,
    RIG_POSITION_NOISE,
    RIG_PRESSURE_NOISE,
    RIG_QUANTIZATION,
)
from redyn.identification.unknowns import Unknowns
from redyn.mechanics.inertial import is_inertial
from redyn.mechanics.model import Model
from redyn.plant.compile import InputODE, Plant
from redyn.plant.initial_state import initial_state
from redyn.plant.rest import levers
from redyn.plant.system import HydraulicSystem, SystemOptions

# Nuisance scales as in sensitivities.Problem: initial position offset [m], rod pressure [Pa].
POSITION_SCALE, PRESSURE_SCALE = 1e-3, 1e5

#: Most integrator steps per sample interval of a planned segment (a plan that needs more
#: is far outside the machine's working regime and is rejected as infeasible).
PLAN_MAX_STEPS = 500


def noise_model(model: Model, noise: Mapping[str, float] | None,
                use_pressures: bool) -> dict[str, float]:
    """Noise standard deviation per channel ("d_lift": m, "p_cap_lift": Pa, ...), as
    ``identify`` weights a file with this sensor metadata: ``noise`` {"position": m,
    "pressure": Pa, "quantization": m} over the rig's sensors (``sensors.RIG_*``)."""
    given = dict(noise or {})
    unknown = set(given) - {"position", "pressure", "quantization"}
    if unknown:
        raise InputError(f"noise: unknown key '{min(unknown)}' (known: position, "
                         "pressure, quantization)")
    pos = given.get("position", RIG_POSITION_NOISE)
    quant = given.get("quantization", RIG_QUANTIZATION)
    pres = given.get("pressure", RIG_PRESSURE_NOISE)
    for key, v in (("position", pos), ("quantization", quant), ("pressure", pres)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v >= 0):
            raise InputError(f"noise: '{key}' must be a non-negative number, got {v!r}")
    out = {f"d_{a}": max(math.sqrt(pos**2 + quant**2 / 12), MIN_POSITION_NOISE)
           for a in model.actuator_names}
    if use_pressures:
        for a in model.actuator_names:
            out[f"p_cap_{a}"] = out[f"p_rod_{a}"] = max(pres, MIN_PRESSURE_NOISE)
    return out


def start_of(model: Model, initial_q=None, initial_rod_pressure=None
             ) -> tuple[np.ndarray, np.ndarray]:
    """(q0 (n,) rad, rod pressures (m,) Pa) of the rest state a plan starts from: the
    given ones, else the experiment's (its initial_rod_pressure, or the rod side of its
    initial_pressures: the cap side then follows from the static balance, as identify
    takes a record's start)."""
    exp = model.mechanism.experiment
    q0 = exp.initial_q if initial_q is None and exp else initial_q
    pr0 = initial_rod_pressure
    if pr0 is None and exp is not None:
        pr0 = (exp.initial_rod_pressure if exp.initial_rod_pressure is not None else
               None if exp.initial_pressures is None else exp.initial_pressures[1])
    if q0 is None or pr0 is None:
        raise InputError(f"model '{model.name}' has no [experiment] to start from: give "
                         "initial_q and initial_rod_pressure")
    q0 = np.asarray(q0, float)
    pr0 = np.broadcast_to(np.asarray(pr0, float), (model.n_act,)).copy()
    if q0.shape != (model.n,) or not np.all(np.isfinite(q0)) or not np.all(
            np.isfinite(pr0) & (pr0 > 0)):
        raise InputError(f"the start must be {model.n} finite angles (rad) and positive rod "
                         f"pressures (Pa), got {q0}, {pr0}")
    return q0, pr0


class PlanModel:
    """Segments of a plan for ``model``: the state, its sensitivities, the weighted Jacobian.

    fit: the parameter names (as ``HydraulicSystem.parameter_names``); options: the
    model's SystemOptions (spool dynamics); parameters: {name: value} overriding the file's
    values (the design's nominal point); noise, use_pressures: as ``identify``;
    sample_period, samples (per segment) fix the output grid; rtol: of the integration
    (rtol = atol on the scaled state); initial_q (rad), initial_rod_pressure (Pa): the
    rest state the plan starts from (default the model's experiment); limit(n_z, n_w):
    called before anything is compiled, raises to refuse a size (``design_size.py``).
    """

    def __init__(self, model: Model, fit: Sequence[str], *, options: SystemOptions | None,
                 parameters: Mapping[str, float] | None, noise: Mapping[str, float] | None,
                 use_pressures: bool, sample_period: float, samples: int, rtol: float,
                 initial_q=None, initial_rod_pressure=None,
                 limit: Callable[[int, int], None] | None = None):
        self.model, m = model, model.n_act
        self.joint = not model.fully_actuated          # channels d(q), p (plan_joint.py)
        self.system = system = HydraulicSystem(model, "joint" if self.joint else "actuator",
                                               options)
        if isinstance(fit, str) or not fit:
            raise InputError(f"fit must be a list naming at least one parameter, got {fit!r}")
        twice = sorted({n for n in fit if list(fit).count(n) > 1})
        if twice:
            raise InputError(f"named more than once (--param): {', '.join(twice)}")
        self.p_nominal = system.parameter_vector(parameters)
        # The unknowns as identify's (unknowns.py): "base" for the inertial base parameters.
        self.unknowns = u = Unknowns(model, system, fit, self.p_nominal)
        if self.joint and (u.base is not None or any(map(is_inertial, fit))):
            raise InputError(f"model '{model.name}' is not fully actuated: a design for the "
                             f"inertial parameters ({', '.join(filter(is_inertial, fit))}) "
                             "needs the actuator-space rest state; design for the hydraulic "
                             "ones")
        self.names, self.index, self.scales = u.names, u.index, u.scales
        self.start = u.start            # (k,) SI: the unknowns at the nominal point
        self.use_pressures = use_pressures
        self.noise = noise_model(model, noise, use_pressures)
        self.n_nuisance = m * (2 if use_pressures else 1)
        self.n_w = len(self.names) + self.n_nuisance
        self.samples, self.sample_period = int(samples), float(sample_period)
        if limit is not None:
            limit(system.n_z, self.n_w)

        q0 = start_of(model, initial_q, initial_rod_pressure)[0]
        z_eq = initial_state(system, self.p_nominal, q=q0,
                             back_pressure=initial_rod_pressure).z     # (plant/initial_state.py)
        names_z = system.state_names()
        self._joint = JointChannels(system, q0) if self.joint else None
        self.d0 = (self._joint.lengths(q0) if self.joint else
                   np.array([z_eq[names_z.index(f"d_{a}")] for a in model.actuator_names]))
        self.pr0 = np.array([z_eq[names_z.index(f"p_rod_{a}")] for a in model.actuator_names])
        self._initial: tuple[bytes, np.ndarray] | None = None
        values = system.values(self.p_nominal)          # f = a1 P1 − a2 P2 (rest.levers)
        self._areas = np.array([levers(a, act, float(x), values) for (a, act), x in
                                zip(model.mechanism.actuators.items(), self.d0)])

        self.plant = plant = Plant(system)
        self.scale = plant.scale
        self._ode = self._segment_ode()
        n_P = self._ode.function.numel_in(2)
        B = u.sensitivity_matrix(n_P, self.n_w)
        grid = np.arange(1, self.samples + 1) * self.sample_period
        self._F = plant.sensitivities(self._ode, B, grid, rtol, PLAN_MAX_STEPS)
        self._grid, self._rtol = grid, rtol
        self.n_integrations = 0
        self.n_failed = 0              # segments whose integration failed (not finite)
        self.n_screened = 0            # segments integrated without sensitivities (states)

        # Channels (as Problem): positions, then cap and rod pressure per cylinder.
        channels = [f"d_{a}" for a in model.actuator_names]
        if use_pressures:
            for a in model.actuator_names:
                channels += [f"p_cap_{a}", f"p_rod_{a}"]
        self.channels = channels
        self._weights = np.array([1.0 / self.noise[c] for c in channels])
        if self.joint:      # rows of h = [d, p_cap, p_rod] (plan_joint.py) per channel
            outs = ([f"d_{a}" for a in model.actuator_names]
                    + [f"p_cap_{a}" for a in model.actuator_names]
                    + [f"p_rod_{a}" for a in model.actuator_names])
            self._rows = np.array([outs.index(c) for c in channels])
            return
        self._rows = np.array([names_z.index(c) for c in channels])
        self._d_rows = np.array([names_z.index(f"d_{a}") for a in model.actuator_names])
        self._pc_rows = np.array([names_z.index(f"p_cap_{a}") for a in model.actuator_names])
        self._pr_rows = np.array([names_z.index(f"p_rod_{a}") for a in model.actuator_names])

    def _rest(self):
        """(z, ∂z/∂d, ∂z/∂p_rod, ∂z/∂p) at rest at the plan's start (d0, pr0). In joint
        coordinates ∂z/∂p is left zero: the plan refuses inertial parameters there."""
        if self.joint:
            z, dz_dd, dz_dp = self._joint.rest(self.d0, self.pr0, self.p_nominal)
            return z, dz_dd, dz_dp, np.zeros((self.system.n_z, len(self.p_nominal)))
        return tuple(np.array(v) for v in self.plant.rest_state(self.d0, self.pr0,
                                                                self.p_nominal))

    def rest_pressures(self) -> tuple[np.ndarray, np.ndarray]:
        """(p_cap, p_rod) (m,) Pa of the rest state the plan starts from."""
        z = np.ravel(self._rest()[0])
        names_z = self.system.state_names()
        return tuple(np.array([z[names_z.index(f"{c}_{a}")] for a in self.model.actuator_names])
                     for c in ("p_cap", "p_rod"))

    def hold_with_back_pressure(self, back: np.ndarray) -> None:
        """Start at rest with each cylinder's lower chamber at ``back`` (m,) Pa and the
        other from the static balance A1 P1 − A2 P2 = G_d: P2 = max(back, (A1 back − G_d)
        / A2) (the rod side at the back pressure when the load pushes, raised when it
        pulls)."""
        p_cap, p_rod = self.rest_pressures()
        A1, A2 = self._areas.T
        G = A1 * p_cap - A2 * p_rod
        self.pr0 = np.maximum(back, (A1 * back - G) / A2)

    def _segment_ode(self) -> InputODE:
        """The scaled right-hand side of ``Plant.ode`` with the segment's input built in:
        u_j(t) = a_j + (b_j − a_j) clip(rate t, 0, 1), parameters P = [p, t0, a, b, rate]
        (t0 unused: the system does not depend on time)."""
        s, m = self.system, self.model.n_act
        t0, x = ca.SX.sym("t0"), ca.SX.sym("x", s.n_z)
        a, b, rate = ca.SX.sym("a", m), ca.SX.sym("b", m), ca.SX.sym("rate")
        u = a + (b - a) * ca.fmin(ca.fmax(s.t * rate, 0), 1)
        sc = ca.DM(self.scale)
        ode = ca.substitute(ca.substitute(s.zdot, s.u, u), s.z, x * sc) / sc
        f = ca.Function("plan_ode", [s.t, x, ca.vertcat(s.p, t0, a, b, rate)], [ode],
                        ["t", "x", "p"], ["ode"])
        return InputODE(f, np.zeros(0))

    def initial(self) -> np.ndarray:
        """The augmented state [x (n_z,), vec S (n_z n_w,)] at rest at the plan's start
        (the static balance holds the load; no hydraulic parameter enters): ∂x0/∂w from
        its dependence on the initial position and rod pressure."""
        key = np.concatenate([self.d0, self.pr0]).tobytes()
        if self._initial is not None and self._initial[0] == key:
            return self._initial[1].copy()
        m, k = self.model.n_act, len(self.names)
        z, dz_dd, dz_dp, dz_dpar = self._rest()
        nz = self.system.n_z
        S0 = np.zeros((nz, self.n_w))
        S0[:, :k] = dz_dpar @ self.unknowns.dp_dx(self.p_nominal) / self.scale[:, None]
        S0[:, k:k + m] = dz_dd * POSITION_SCALE / self.scale[:, None]
        if self.use_pressures:
            S0[:, k + m:] = dz_dp * PRESSURE_SCALE / self.scale[:, None]
        xa = np.concatenate([z.ravel() / self.scale, S0.ravel(order="F")])
        self._initial = (key, xa)
        return xa.copy()

    def segment(self, xa: np.ndarray, start: np.ndarray, level: np.ndarray, rate: float,
                p: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """One segment from the augmented state xa: the input ramps from ``start`` to
        ``level`` (m,) V at ``rate`` (1/s). Returns (X (n_a, samples): the augmented
        states at the segment's samples, G (n_w, n_w): the segment's Fisher information
        JᵀJ), or None where the integration fails or is not finite."""
        self.n_integrations += 1
        P = np.concatenate([p, [0.0], start, level, [rate]])
        try:
            X = np.array(self._F(x0=xa, p=P)["xf"])
        except RuntimeError:
            self.n_failed += 1
            return None
        if not np.all(np.isfinite(X)):
            self.n_failed += 1
            return None
        return X, self.fisher(X)

    def states(self, x: np.ndarray, start: np.ndarray, level: np.ndarray, rate: float,
               p: np.ndarray) -> np.ndarray | None:
        """One segment as :meth:`segment`, from the scaled state x (n_z,) without the
        sensitivities: the scaled states (n_z, samples), or None where the integration
        fails. What the limits are checked on (``motion``), some 4× cheaper than
        ``segment`` with twenty parameters: the planner screens its candidates with it."""
        self.n_screened += 1
        F = self.plant.cvodes(self._ode.function, self._grid, self._rtol, self._rtol,
                              PLAN_MAX_STEPS)
        try:
            X = np.array(F(x0=x[:self.system.n_z], p=np.concatenate([p, [0.0], start, level,
                                                                      [rate]]))["xf"])
        except RuntimeError:
            X = None
        if X is None or not np.all(np.isfinite(X)):
            self.n_failed += 1
            return None
        return X

    def jacobian(self, X: np.ndarray) -> np.ndarray:
        """The weighted Jacobian (n_samples · channels, n_w) of augmented states X (n_a,
        n_samples), rows ordered channel by channel as ``Problem.evaluate``."""
        nz, nw = self.system.n_z, self.n_w
        Sx = X[nz:].reshape(nw, nz, -1)
        if self.joint:                   # ∂h/∂w = ∂h/∂z · diag(scale) · S, per sample
            _, H = self._joint.evaluate(X[:nz] * self.scale[:, None])
            dh = np.einsum("kcz,wzk->wck", H[:, self._rows, :] * self.scale[None, None, :], Sx)
            return (dh * self._weights[None, :, None]).reshape(nw, -1).T
        w = self.scale[self._rows] * self._weights
        return (Sx[:, self._rows, :] * w[None, :, None]).reshape(nw, -1).T

    def fisher(self, X: np.ndarray) -> np.ndarray:
        """JᵀJ (n_w, n_w) of the samples X (n_a, n_samples), J = ``jacobian(X)``."""
        A = self.jacobian(X).T
        return A @ A.T

    def motion(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(d (n_samples, m) m, p_cap, p_rod (n_samples, m) Pa) of augmented states X."""
        sc = self.scale
        if self.joint:
            h, _ = self._joint.evaluate(X[:self.system.n_z] * sc[:, None])
            m = self.model.n_act
            return tuple(h[i * m:(i + 1) * m].T for i in range(3))
        return tuple((X[r] * sc[r][:, None]).T for r in (self._d_rows, self._pc_rows,
                                                          self._pr_rows))

    def parameter_vector(self, values: np.ndarray) -> np.ndarray:
        """p (n_p,) with the fitted parameters at ``values`` (k,) SI, others nominal."""
        return self.unknowns.parameter_vector(self.p_nominal, values)
