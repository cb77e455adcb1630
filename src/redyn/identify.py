"""Identifying hydraulic parameters from a measured run (paper section V.B).

The paper identifies V01, V02 and C_t (eq. 30) and F_c, β (eq. 31) of every cylinder with
MATLAB's fmincon "after obtaining the state values from sensors". Here:

* the model is simulated with the measured valve inputs (a linear ``TableInput`` of the
  samples of u per cylinder) from rest at the measured initial position;
* the residuals are simulated minus measured cylinder positions at the sample times,
  and chamber pressures when the file has them, each divided by its noise level
  (the sensor model in the file's metadata, else estimated from the data), so that
  the cost is a chi-square;
* the parameters, normalized by their nominal values, are fitted by bounded nonlinear
  least squares (``scipy.optimize.least_squares``, trust-region reflective) from
  several seeded starts; the Jacobian of the residuals comes from forward
  sensitivities integrated by CVODES together with the state, from one compiled
  library per measurement (exact up to the integration tolerance, no finite
  differences). One ``Problem`` (one compilation) serves every evaluation and start.
* Two nuisance quantities per cylinder are fitted along: the offset of the initial
  position from the first (noisy, quantized) sample and, with pressures, the initial
  rod-chamber pressure (the cap pressure follows from the static balance at rest).
* Standard errors are from σ̂² (JᵀJ)⁻¹ with σ̂² the residual variance per degree of
  freedom. A parameter is *not determined* when its relative standard error exceeds
  ``max_relative_error`` (50 %), it ends at a bound, or JᵀJ is singular in its
  direction; it is *identifiable* when determined to ±``tolerance`` (5 %) at 2σ by a
  model that fits the data to the noise level (χ² test, when the noise is known): a
  model that misses the data has systematic errors its standard errors do not bound.
  Strong correlations are reported as warnings.

:func:`write_model` writes a copy of the model file with the identified values
substituted; :func:`write_report` a CSV table and a Markdown summary.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from .compiled import c_source, shared_library
from .errors import InputError, MeasurementError, refuse_existing
from .inputs import TableInput
from .io.measurement import Measurement, read_measurement
from .model import Model, as_model
from .simulate import Simulator
from .synth import PERTURBED, true_parameters
from .system import UNITS, HydraulicSystem, SystemOptions, hydraulic_parameters

#: The per-cylinder parameters identified by default (paper section V.B): V01, V02, C_t,
#: F_c, β, the ones the synthetic rig perturbs.
DEFAULT_KINDS = PERTURBED

#: Typical magnitudes, used to normalize a parameter whose nominal value is 0.
TYPICAL = {"dead_volume_cap": 1e-3, "dead_volume_rod": 1e-3, "leakage": 1e-13,
           "coulomb_friction": 1e3, "viscous_friction": 1e4, "gmax_cap": 1e-5,
           "gmax_rod": 1e-5, "valve_gain": 0.1, "deadband": 0.1, "bulk_modulus": 1e9,
           "supply_pressure": 1e7, "tank_pressure": 1e5, "compensator_dp": 1e6,
           "density": 1e3}

#: A parameter whose relative standard error exceeds this is not determined by the data.
MAX_RELATIVE_ERROR = 0.5
#: A parameter is identifiable when its 2σ interval is within ±TOLERANCE of its value.
TOLERANCE = 0.05
#: χ²/dof beyond 1 + LACK_OF_FIT_Z·sqrt(2/dof) means the model misses the data.
LACK_OF_FIT_Z = 3.0
#: Correlations beyond this are reported.
HIGH_CORRELATION = 0.95

# Nuisance scales: initial position offset [m], initial rod pressure [Pa].
_POSITION_SCALE, _PRESSURE_SCALE = 1e-3, 1e5


def _kind(name: str) -> str:
    return name.split(".")[-1]


def default_parameters(model: Model) -> list[str]:
    """V01, V02, C_t, F_c, β of every cylinder: ["lift.dead_volume_cap", ...]."""
    return [f"{a}.{k}" for a in model.actuator_names for k in DEFAULT_KINDS]


def default_bounds(name: str, nominal: float) -> tuple[float, float]:
    """[0.3, 3] × nominal; the leakage [0, 10 × nominal + 1e-13] (it may vanish)."""
    kind = _kind(name)
    typical = TYPICAL.get(kind, 1.0)
    if kind == "leakage":
        return 0.0, 10.0 * nominal + typical
    if nominal == 0:
        return 0.0, 10.0 * typical
    lo, hi = sorted((0.3 * nominal, 3.0 * nominal))
    return lo, hi


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """The outcome of :func:`identify`; arrays follow ``names``, SI units (``units``).

    values, nominal, std_errors (σ̂ (JᵀJ)⁻¹ᐟ²), relative_std_errors (std error /
    |value|), lower, upper (bounds), correlation (n, n). determined (bool): the data fix
    the parameter at all (relative std error within max_relative_error, not at a bound,
    JᵀJ regular); identifiable (bool): determined to ±tolerance at 2σ by a model that
    fits the data to the noise level. chi2_per_dof: residual variance per degree of
    freedom in units of the noise (1 for a perfect model); model_adequate: whether it is
    within 3σ of 1 (None when the noise was estimated from the data). spool: (ω rad/s,
    ζ) of the valve spool dynamics in the fitted model, if any.
    residual_rms: per channel ("d_lift", "p_cap_lift", ...) the RMS of simulated minus
    measured at the optimum (m, Pa); noise: the noise level each channel was weighted by,
    and noise_source ("metadata", "estimated" or "given"). cost: ½ Σ (residual/noise)²;
    n_residuals; status ("ok" or "failed"); message; warnings (one line each, naming the
    parameter and the reason); n_evaluations (integrations, each giving the residuals
    and their Jacobian), n_jacobians (Jacobians the optimizer used); wall_seconds
    (including compile_seconds: building and compiling the equations); starts:
    one dict per start (start values, cost, n_evaluations, message); nuisance: fitted
    initial position offsets (m) and rod pressures (Pa). truth: true values from a
    synthetic measurement's metadata, else empty.
    """

    names: tuple[str, ...]
    values: np.ndarray
    nominal: np.ndarray
    std_errors: np.ndarray
    relative_std_errors: np.ndarray
    correlation: np.ndarray
    determined: np.ndarray
    identifiable: np.ndarray
    tolerance: float
    max_relative_error: float
    lower: np.ndarray
    upper: np.ndarray
    units: tuple[str, ...]
    residual_rms: Mapping[str, float]
    noise: Mapping[str, float]
    noise_source: str
    cost: float
    chi2_per_dof: float
    model_adequate: bool | None
    n_residuals: int
    status: str
    message: str
    warnings: tuple[str, ...]
    n_evaluations: int
    n_jacobians: int
    wall_seconds: float
    compile_seconds: float
    starts: tuple[Mapping[str, object], ...]
    nuisance: Mapping[str, float]
    model_name: str
    model_source: str
    measurement_source: str
    spool: tuple[float, float] | None = None
    truth: Mapping[str, float] = field(default_factory=dict)

    @property
    def parameters(self) -> dict[str, float]:
        """Identified values by name."""
        return dict(zip(self.names, map(float, self.values)))

    @property
    def determined_parameters(self) -> dict[str, float]:
        """Identified values of the parameters the data determine, by name."""
        return {n: float(v) for n, v, ok in zip(self.names, self.values, self.determined)
                if ok}

    @property
    def identified_parameters(self) -> dict[str, float]:
        """Identified values of the identifiable parameters (±tolerance), by name."""
        return {n: float(v) for n, v, ok in zip(self.names, self.values, self.identifiable)
                if ok}

    @property
    def unidentifiable(self) -> tuple[str, ...]:
        return tuple(n for n, ok in zip(self.names, self.identifiable) if not ok)

    def rows(self) -> list[dict[str, object]]:
        """One dict per parameter, the columns of the CSV report; NaN marks what does not
        apply (change_percent of a nominal 0, error_vs_true_percent without a true value)."""
        out = []
        for i, n in enumerate(self.names):
            row = {"parameter": n, "unit": self.units[i], "nominal": float(self.nominal[i]),
                   "identified": float(self.values[i]), "std_error": float(self.std_errors[i]),
                   "relative_std_error_percent": 100 * float(self.relative_std_errors[i]),
                   "change_percent": (100 * (float(self.values[i] / self.nominal[i]) - 1)
                                      if self.nominal[i] else math.nan),
                   "lower": float(self.lower[i]), "upper": float(self.upper[i]),
                   "determined": bool(self.determined[i]),
                   "identifiable": bool(self.identifiable[i])}
            if self.truth:
                tv = self.truth.get(n, math.nan)
                row["true"] = tv
                row["error_vs_true_percent"] = (100 * (float(self.values[i]) / tv - 1)
                                                if tv else math.nan)
            out.append(row)
        return out


# -- the measurement side ----------------------------------------------------------------
def _as_measurement(measurement, model: Model) -> Measurement:
    """The Measurement (read from its file if a path), checked to have a column of every
    cylinder of ``model`` and at least 10 samples."""
    if not isinstance(measurement, Measurement):
        measurement = read_measurement(measurement, model.actuator_names)
    missing = [a for a in model.actuator_names if a not in measurement.actuators]
    if missing:
        raise MeasurementError(f"{measurement.source or 'the measurement'}: no columns for "
                               f"cylinder(s) {', '.join(missing)} of model '{model.name}' "
                               f"(the file has {', '.join(measurement.actuators)})")
    if len(measurement.t) < 10:
        raise MeasurementError(f"only {len(measurement.t)} samples; at least 10 are needed")
    return measurement


def _columns(measurement: Measurement, model: Model, name: str) -> np.ndarray | None:
    """The (N, m) array ``name`` of the measurement in the model's cylinder order."""
    a = getattr(measurement, name)
    if a is None:
        return None
    idx = [measurement.actuators.index(x) for x in model.actuator_names]
    return np.asarray(a)[:, idx]


def _measured_inputs(measurement: Measurement, model: Model, t: np.ndarray) -> list[TableInput]:
    """The measured valve input of every cylinder, linear between the samples at t (s)."""
    u = _columns(measurement, model, "u")
    src = str(measurement.source or "measurement")
    return [TableInput(t, u[:, j], f"{src} (u_{a})") for j, a in enumerate(model.actuator_names)]


def _metadata_float(metadata: Mapping[str, str], key: str) -> float | None:
    """A finite, non-negative number of the metadata, or None (absent or unreadable)."""
    try:
        v = float(metadata[key])
    except (KeyError, ValueError):
        return None
    return v if math.isfinite(v) and v >= 0 else None


def robust_noise(y: np.ndarray) -> np.ndarray:
    """Noise standard deviation of each column of y (N, k) from its second differences
    (median absolute deviation; a smooth signal contributes little)."""
    e = np.diff(y, 2, axis=0)
    mad = np.median(np.abs(e - np.median(e, axis=0)), axis=0)
    return 1.4826 * mad / math.sqrt(6.0)


def noise_levels(measurement: Measurement, model: Model,
                 noise: Mapping[str, float] | None = None) -> tuple[dict[str, float], str]:
    """Noise standard deviations per channel ("d_lift": m, "p_cap_lift": Pa, ...) and
    their source: ``noise`` given ({"position": m, "pressure": Pa, "quantization": m}),
    else the file's metadata (position_noise, quantization, pressure_noise), else
    estimated from the data (:func:`robust_noise`)."""
    meta = measurement.metadata
    d = _columns(measurement, model, "d")
    p_cap, p_rod = _columns(measurement, model, "p_cap"), _columns(measurement, model, "p_rod")
    if noise is not None:
        source = "given"
        pos, quant, pres = noise.get("position"), noise.get("quantization", 0.0), noise.get("pressure")
    elif _metadata_float(meta, "position_noise") is not None:
        source = "metadata"
        pos, quant, pres = (_metadata_float(meta, "position_noise"),
                            _metadata_float(meta, "quantization") or 0.0,
                            _metadata_float(meta, "pressure_noise"))
    else:
        source, pos, quant, pres = "estimated", None, 0.0, None
    out = {}
    est_d = robust_noise(d)
    for j, a in enumerate(model.actuator_names):
        sd = (math.sqrt(pos**2 + quant**2 / 12) if pos is not None else float(est_d[j]))
        out[f"d_{a}"] = max(sd, 1e-6)
    if p_cap is not None:
        est_c, est_r = robust_noise(p_cap), robust_noise(p_rod)
        for j, a in enumerate(model.actuator_names):
            out[f"p_cap_{a}"] = max(pres if pres is not None else float(est_c[j]), 1e3)
            out[f"p_rod_{a}"] = max(pres if pres is not None else float(est_r[j]), 1e3)
    if pres is None and p_cap is not None and source != "estimated":
        source += "+estimated"
    return out, source


# -- the simulation side ------------------------------------------------------------------
def _compile_sensitivity(functions: list[ca.Function], name: str) -> ca.Function | None:
    """Compile ``functions`` (the augmented right-hand side and its ``jac_`` function) into
    one cached shared library; the loaded first function, or None without a compiler."""
    lib = shared_library(f"redyn_{name}", " ".join(f.serialize() for f in functions),
                         lambda: c_source(functions, f"redyn_{name}"))
    return None if lib is None else ca.external(functions[0].name(), str(lib))


class Problem:
    """Residuals and their exact Jacobian for one model and one measurement.

    The unknowns are normalized: x = [parameter / scale, nuisance / nuisance scale].
    One ``Simulator`` with the measured inputs supplies the scaled right-hand side
    g(t, x, p); the forward sensitivities S = ∂x/∂w obey S' = g_x S + g_p ∂p/∂w with
    S(0) = ∂x(0)/∂w. The state and S are integrated together by CVODES (every entry
    under its error control; the Newton matrix is the block-diagonal I - γ g_x, as in
    CVODES's own simultaneous corrector) from one compiled library, so a residual
    evaluation and its Jacobian cost one integration (~30 ms for 12 s).
    """

    def __init__(self, model: Model, measurement: Measurement, names: Sequence[str],
                 noise: Mapping[str, float] | None = None, rtol: float = 1e-7,
                 options: SystemOptions | None = None, use_pressures: bool = True,
                 fixed: Mapping[str, float] | None = None):
        if not model.fully_actuated:
            raise InputError(f"model '{model.name}' has no actuator-space form "
                             f"({model.symbolic.inverse_reason}); identification needs it")
        measurement = _as_measurement(measurement, model)
        self.model, self.measurement = model, measurement
        self.system = system = HydraulicSystem(model, "actuator", options)
        unknown = [n for n in names if n not in system.nominal]
        if unknown:
            raise InputError(f"unknown parameter '{unknown[0]}' (known: "
                             f"{', '.join(system.parameter_names)})")
        if len(set(names)) != len(names):
            raise InputError("a parameter is named twice")
        self.names = list(names)
        self.p_base = system.parameter_vector(fixed)
        self.index = [system.parameter_names.index(n) for n in self.names]
        nominal = self.p_base[self.index]
        self.nominal = np.array([system.nominal[n] for n in self.names])
        self.scales = np.array([abs(v) if v != 0 else TYPICAL.get(_kind(n), 1.0)
                                for n, v in zip(self.names, nominal)])

        m, nz = model.n_act, system.n_z
        t = np.asarray(measurement.t, float)
        self.t = t - t[0]
        D = _columns(measurement, model, "d")
        Pc, Pr = _columns(measurement, model, "p_cap"), _columns(measurement, model, "p_rod")
        self.use_pressures = use_pressures and Pc is not None
        self.noise, self.noise_source = noise_levels(measurement, model, noise)

        # Unknowns w: the parameters, then per cylinder the initial position offset and,
        # with pressures, the initial rod pressure.
        exp = model.mechanism.experiment
        pr0 = (Pr[0] if Pr is not None else
               np.full(m, exp.initial_rod_pressure if exp else 2e6))
        self.d0_measured, self.pr0_measured = D[0].copy(), np.asarray(pr0, float).copy()
        self.n_nuisance = m * (2 if self.use_pressures else 1)
        self.nuisance_names = [f"{a}.initial_position_offset" for a in model.actuator_names]
        if self.use_pressures:
            self.nuisance_names += [f"{a}.initial_rod_pressure" for a in model.actuator_names]
        self.nuisance_scales = np.array([_POSITION_SCALE] * m
                                        + ([_PRESSURE_SCALE] * m if self.use_pressures else []))
        nw = self.n

        start = time.perf_counter()
        sim = Simulator(system, _measured_inputs(measurement, model, self.t), rtol, rtol,
                        compile=False)
        self.scale = sim.scale

        # Initial state at rest: d0 (measured + offset), rod pressure, cap pressure from
        # the static balance A1 P1 - A2 P2 = G_d(d0) (no friction, no end stop at rest).
        s = model.symbolic
        nu = ca.SX.sym("nu", self.n_nuisance)
        d0 = ca.DM(self.d0_measured) + nu[:m] * _POSITION_SCALE
        pr = ca.DM(self.pr0_measured) + (nu[m:] * _PRESSURE_SCALE if self.use_pressures
                                         else ca.DM.zeros(m))
        gd = ca.substitute(ca.substitute(s.G_d, s.d_sym, d0), s.ddot_sym, ca.DM.zeros(m))
        rows = []
        for i, act in enumerate(model.mechanism.actuators.values()):
            h = act.hydraulics
            rows += [d0[i], 0, (gd[i] + h.area_rod * pr[i]) / h.area_cap, pr[i]]
        rows += [0] * (nz - len(rows))        # spool states, if any: closed, at rest
        z0s = ca.vertcat(*rows) / ca.DM(self.scale)
        self._z0 = ca.Function("z0", [nu], [z0s, ca.jacobian(z0s, nu)])

        # The augmented right-hand side [g; vec(g_x S + g_p B)] and its Newton Jacobian.
        n_p = len(system.parameter_names)
        tt, xx, pp = ca.SX.sym("t"), ca.SX.sym("x", nz), ca.SX.sym("p", n_p + 1)
        g = sim.ode(tt, xx, ca.vertcat(pp, ca.DM(sim.input_values)))
        B = np.zeros((n_p + 1, nw))
        for k, i in enumerate(self.index):
            B[i, k] = self.scales[k]
        S = ca.SX.sym("S", nz, nw)
        gx = ca.jacobian(g, xx)
        Sdot = ca.mtimes(gx, S) + ca.mtimes(ca.jacobian(g, pp), ca.DM(B))
        xa = ca.vertcat(xx, ca.vec(S))
        na = xa.shape[0]
        aug = ca.Function("sens_ode", [tt, xa, pp], [ca.vertcat(g, ca.vec(Sdot))],
                          ["t", "x", "p"], ["ode"])
        out = ca.SX.sym("out", na)
        # Only the state Jacobian is ever used (by the Newton iteration); the t and p
        # blocks are given as zero, so this integrator must not be differentiated.
        jac = ca.Function("jac_sens_ode", [tt, xa, pp, out],
                          [ca.SX(na, 1), ca.diagcat(*([gx] * (1 + nw))), ca.SX(na, n_p + 1)],
                          ["t", "x", "p", "out_ode"], ["jac_ode_t", "jac_ode_x", "jac_ode_p"])
        native = _compile_sensitivity([aug, jac], "sens_ode")
        opts = {"reltol": rtol, "abstol": rtol, "max_num_steps": sim.max_steps}
        if native is not None:
            T, X, P = ca.MX.sym("t"), ca.MX.sym("x", na), ca.MX.sym("p", n_p + 1)
            dae = {"t": T, "x": X, "p": P, "ode": native(T, X, P)}
        else:   # no compiler: the same equations in CasADi's virtual machine
            dae = {"t": tt, "x": xa, "p": pp, "ode": aug(tt, xa, pp)}
        self._F = ca.integrator("sensitivities", "cvodes", dae, 0.0, self.t[1:], opts)
        self.compile_seconds = time.perf_counter() - start
        self.nz = nz

        # Channels: positions, then pressures, each weighted by 1 / its noise.
        names_z = system.state_names()
        channels, measured = [], []
        for j, a in enumerate(model.actuator_names):
            channels.append((f"d_{a}", names_z.index(f"d_{a}")))
            measured.append(D[:, j])
        if self.use_pressures:
            for j, a in enumerate(model.actuator_names):
                channels.append((f"p_cap_{a}", names_z.index(f"p_cap_{a}")))
                measured.append(Pc[:, j])
                channels.append((f"p_rod_{a}", names_z.index(f"p_rod_{a}")))
                measured.append(Pr[:, j])
        self.channels = [c for c, _ in channels]
        self._rows = np.array([k for _, k in channels])
        self.weights = np.array([1.0 / self.noise[c] for c, _ in channels])
        self._measured = np.array(measured)                  # (channels, N), SI
        self.n_residuals = self._measured.size
        self.n_evaluations = 0
        self.failure = ""        # why the last failed integration failed
        self._last: tuple[bytes, np.ndarray, np.ndarray] | None = None

    @property
    def n(self) -> int:
        return len(self.names) + self.n_nuisance

    def split(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(parameter values in SI, nuisance in SI) of a normalized x."""
        x = np.asarray(x, float)
        k = len(self.names)
        return x[:k] * self.scales, x[k:] * self.nuisance_scales

    def parameter_vector(self, x) -> np.ndarray:
        """The full parameter vector p of the system at normalized x."""
        p = self.p_base.copy()
        p[self.index] = self.split(x)[0]
        return p

    def evaluate(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Normalized residuals (n_residuals,) and their Jacobian (n_residuals, n) at x;
        NaN where the integration fails (``failure`` says why). Residuals are ordered
        channel by channel."""
        x = np.asarray(x, float)
        key = x.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1], self._last[2]
        self.n_evaluations += 1
        k, nz, nw = len(self.names), self.nz, self.n
        z0, dz0 = (np.array(v) for v in self._z0(x[k:]))
        S0 = np.zeros((nz, nw))
        S0[:, k:] = dz0
        xa0 = np.concatenate([z0.ravel(), S0.ravel(order="F")])
        try:
            xf = np.array(self._F(x0=xa0, p=np.append(self.parameter_vector(x), 0.0))["xf"])
            if not np.all(np.isfinite(xf)):
                raise RuntimeError("non-finite state")
        except RuntimeError as exc:
            lines = str(exc).strip().splitlines()
            self.failure = lines[-1][:200] if lines else type(exc).__name__
            r = np.full(self.n_residuals, np.nan)
            J = np.full((self.n_residuals, self.n), np.nan)
            self._last = (key, r, J)
            return r, J
        X = np.hstack([xa0[:, None], xf])                      # (na, N)
        rows, sc = self._rows, self.scale[self._rows]
        Y = X[rows] * sc[:, None]                              # (channels, N), SI
        R = (Y - self._measured) * self.weights[:, None]
        Sx = X[nz:].reshape(nw, nz, -1)                        # Sx[w, state, sample]
        Jc = Sx[:, rows, :] * (sc * self.weights)[None, :, None]  # (nw, channels, N)
        r = R.ravel()
        J = Jc.reshape(nw, -1).T
        self._last = (key, r, J)
        return r, J

    def residuals(self, x) -> np.ndarray:
        return self.evaluate(x)[0]

    def channel_rms(self, r: np.ndarray) -> dict[str, float]:
        """RMS of simulated minus measured per channel (SI) from normalized residuals."""
        R = r.reshape(len(self.channels), -1)
        return {c: float(np.sqrt(np.mean((R[i] / self.weights[i])**2)))
                for i, c in enumerate(self.channels)}


# -- identification -----------------------------------------------------------------------
def _random_starts(base, lb, ub, k, starts, seed):
    """The nominal point, then seeded points log-uniform in [½, 2] × nominal (inside the
    bounds) for the parameters; nuisance unknowns start at zero."""
    rng = np.random.default_rng(seed)
    points = [base]
    for _ in range(starts - 1):
        x = base.copy()
        lo_s = np.maximum(lb[:k], 0.5 * base[:k])
        hi_s = np.minimum(ub[:k], 2.0 * base[:k])
        pos = lo_s > 0
        x[:k] = np.where(pos, np.exp(rng.uniform(np.log(np.where(pos, lo_s, 1.0)),
                                                 np.log(np.where(pos, hi_s, 1.0)))),
                         rng.uniform(lo_s, hi_s))
        points.append(x)
    return points


def _covariance(r: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(covariance of the normalized unknowns σ̂² (JᵀJ)⁻¹, standard deviations with inf
    along numerically singular directions, σ̂²)."""
    dof = max(1, len(r) - J.shape[1])
    s2 = float(r @ r) / dof
    _, sv, Vt = np.linalg.svd(J, full_matrices=False)
    singular = sv <= sv[0] * 1e-10 if sv.size else np.zeros(0, bool)
    inv2 = np.where(singular, 0.0, 1.0 / np.maximum(sv, 1e-300)**2)
    cov = (Vt.T * inv2) @ Vt * s2
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    if singular.any():
        weight = np.max(np.abs(Vt[singular]), axis=0)
        std = np.where(weight > 1e-3, np.inf, std)
    return cov, std, s2


def identify(model: Model | str, measurement: Measurement | str | Path,
             parameters: Sequence[str] | None = None,
             bounds: Mapping[str, tuple[float, float]] | None = None, starts: int = 3,
             progress: Callable[[float], None] | None = None, *, seed: int = 0,
             noise: Mapping[str, float] | None = None, use_pressures: bool = True,
             tolerance: float = TOLERANCE, max_relative_error: float = MAX_RELATIVE_ERROR,
             rtol: float = 1e-7, max_evaluations: int = 40,
             options: SystemOptions | None = None,
             fixed: Mapping[str, float] | None = None) -> IdentificationResult:
    """Fit hydraulic parameters of ``model`` to a measured run (section V.B).

    model: a Model, built-in name or model file; measurement: a Measurement or the path
    of a measurement file (its actuators must be the model's cylinders). parameters:
    names as in ``HydraulicSystem.parameter_names`` (default :func:`default_parameters`:
    V01, V02, C_t, F_c, β per cylinder). bounds: {name: (lower, upper)} in SI,
    overriding :func:`default_bounds`. starts: number of starts — the nominal values,
    then seeded random points (``seed``); the best fit wins. progress(fraction) is
    called as the work advances.

    noise: sensor noise {"position": m, "pressure": Pa, "quantization": m} overriding
    the file's metadata (else estimated). use_pressures: fit measured pressures too.
    tolerance: the relative precision asked for; a parameter is *identifiable* when
    its 2σ interval lies within ±tolerance of its value (and it is determined).
    max_relative_error: beyond this relative standard error (or at a bound, or along a
    singular direction of JᵀJ) a parameter is *not determined* at all; the updated model
    file keeps the file's value for it. rtol: integration tolerance. max_evaluations:
    per start. options: the model's SystemOptions, e.g. with valve spool dynamics
    (beyond the paper). fixed: values of other parameters to hold.
    """
    from scipy.optimize import least_squares  # late: a slow import
    wall = time.perf_counter()
    model = as_model(model)
    names = list(parameters) if parameters else default_parameters(model)
    if not isinstance(starts, int) or starts < 1:
        raise InputError(f"starts must be a positive integer, got {starts!r}")
    if not 0 < tolerance < 1 or not 0 < max_relative_error:
        raise InputError("tolerance must lie in (0, 1) and max_relative_error be positive")
    prob = Problem(model, measurement, names, noise, rtol, options, use_pressures, fixed)
    measurement = prob.measurement
    k = len(names)
    lo, hi = np.empty(k), np.empty(k)
    for i, n in enumerate(names):
        lo[i], hi[i] = default_bounds(n, prob.nominal[i])
        if bounds and n in bounds:
            lo[i], hi[i] = map(float, bounds[n])
        start_value = prob.p_base[prob.index[i]]
        if not (lo[i] < hi[i]) or not lo[i] <= start_value <= hi[i]:
            raise InputError(f"bounds of '{n}' must satisfy lower < upper around the "
                             f"start value {start_value:g}; got [{lo[i]:g}, {hi[i]:g}]")
    big = 50.0   # nuisance bounds: ±50 mm, ±5 MPa in scaled units
    lb = np.concatenate([lo / prob.scales, np.full(prob.n_nuisance, -big)])
    ub = np.concatenate([hi / prob.scales, np.full(prob.n_nuisance, big)])
    base = np.concatenate([prob.p_base[prob.index] / prob.scales, np.zeros(prob.n_nuisance)])
    start_points = _random_starts(base, lb, ub, k, starts, seed)

    current = {"start": 0, "nfev": 0}

    def fun(x):
        r = prob.residuals(x)
        current["nfev"] += 1
        if progress is not None:
            done = current["start"] + min(1.0, current["nfev"] / max_evaluations)
            progress(min(0.999, done / starts))
        return r

    def jac(x):
        return prob.evaluate(x)[1]

    runs, n_jac = [], 0
    for s_i, x0 in enumerate(start_points):
        current.update(start=s_i, nfev=0)
        start_values = dict(zip(names, map(float, prob.split(x0)[0])))
        if not np.all(np.isfinite(prob.residuals(x0))):
            runs.append({"start": start_values, "cost": math.inf, "n_evaluations": 1,
                         "message": "the simulation failed at the start", "x": x0,
                         "success": False})
            continue
        res = least_squares(fun, x0, jac=jac, bounds=(lb, ub), method="trf", x_scale=1.0,
                            max_nfev=max_evaluations, xtol=1e-8, ftol=1e-10, gtol=1e-10)
        n_jac += int(res.njev or 0)
        runs.append({"start": start_values, "cost": float(res.cost),
                     "n_evaluations": int(res.nfev), "message": str(res.message),
                     "x": res.x, "success": bool(res.status > 0)})
    if progress is not None:
        progress(1.0)
    best = min(runs, key=lambda run: run["cost"])
    if not math.isfinite(best["cost"]):
        raise InputError("the simulation failed at every start: the model cannot follow "
                         "this measurement (check the inputs and the model); last failure: "
                         f"{prob.failure or 'unknown'}")

    # Statistics at the optimum, from the exact Jacobian there.
    r, J = prob.evaluate(best["x"])
    values, nuis = prob.split(best["x"])
    cov, std_n, s2 = _covariance(r, J)
    std_all = std_n * np.concatenate([prob.scales, prob.nuisance_scales])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov[:k, :k] / np.outer(std_n[:k], std_n[:k])
        std = std_all[:k]
        rel = np.where(values != 0, std / np.abs(values), np.inf)
    corr = np.clip(np.nan_to_num(corr), -1, 1)
    np.fill_diagonal(corr, 1.0)

    # Lack of fit: with the noise known, χ²/dof should be 1 ± sqrt(2/dof). A model that
    # misses the data beyond the noise has errors its standard errors do not bound.
    dof = max(1, len(r) - J.shape[1])
    chi2 = s2
    z = (chi2 - 1) / math.sqrt(2 / dof)
    adequate = None if "estimated" in prob.noise_source else bool(z <= LACK_OF_FIT_Z)

    warnings = []
    determined, identifiable = np.ones(k, bool), np.ones(k, bool)
    x_best, span = best["x"][:k], ub[:k] - lb[:k]
    for i, n in enumerate(names):
        reasons = []
        if not math.isfinite(std[i]):
            reasons.append("JᵀJ is singular in its direction (the data do not depend on it)")
        elif rel[i] > max_relative_error:
            reasons.append(f"relative standard error {100 * rel[i]:.0f} % > "
                           f"{100 * max_relative_error:.0f} %")
        at = ("lower" if x_best[i] - lb[i] <= 1e-6 * span[i] else
              "upper" if ub[i] - x_best[i] <= 1e-6 * span[i] else None)
        if at:
            reasons.append(f"ended at its {at} bound {lo[i] if at == 'lower' else hi[i]:.4g}")
        if reasons:
            determined[i] = identifiable[i] = False
            warnings.append(f"{n}: not determined by the data: " + "; ".join(reasons))
        elif 2 * rel[i] > tolerance:
            identifiable[i] = False
            warnings.append(f"{n}: determined only to ±{200 * rel[i]:.1f} % (2σ), coarser than "
                            f"the tolerance ±{100 * tolerance:g} %")
        elif adequate is False:
            identifiable[i] = False
            warnings.append(f"{n}: ±{200 * rel[i]:.1f} % (2σ) by its standard error, but the "
                            "model does not fit the data to the noise level, so that error "
                            "is not bounded (systematic model error)")
    for i in range(k):
        for j in range(i + 1, k):
            if abs(corr[i, j]) > HIGH_CORRELATION:
                warnings.append(f"{names[i]} and {names[j]} are correlated (ρ = "
                                f"{corr[i, j]:+.3f}): the data fix mainly a combination")
    if adequate is False:
        warnings.append(f"the model misses the data beyond the sensor noise (χ²/dof = "
                        f"{chi2:.3f}, expected 1 ± {math.sqrt(2 / dof):.3f}): unmodelled "
                        "dynamics; the estimates carry systematic errors that their "
                        "standard errors do not bound, so none is certified as identifiable")
    elif adequate is None:
        warnings.append("the noise levels were estimated from the data, so the fit's "
                        "adequacy (χ² test) cannot be checked")
    status = "ok" if best["success"] else "failed"
    if not best["success"]:
        warnings.append(f"the optimizer stopped without converging: {best['message']}")

    nuisance = dict(zip(prob.nuisance_names, map(float, nuis)))
    if prob.use_pressures:
        for j, a in enumerate(model.actuator_names):
            nuisance[f"{a}.initial_rod_pressure"] += float(prob.pr0_measured[j])
    return IdentificationResult(
        names=tuple(names), values=values, nominal=prob.nominal, std_errors=std,
        relative_std_errors=rel, correlation=corr, determined=determined,
        identifiable=identifiable, tolerance=float(tolerance),
        max_relative_error=float(max_relative_error), lower=lo, upper=hi,
        units=tuple(UNITS.get(_kind(n), "") for n in names),
        residual_rms=prob.channel_rms(r), noise=dict(prob.noise),
        noise_source=prob.noise_source, cost=0.5 * float(r @ r), chi2_per_dof=chi2,
        model_adequate=adequate,
        n_residuals=len(r), status=status, message=best["message"],
        warnings=tuple(warnings), n_evaluations=prob.n_evaluations, n_jacobians=n_jac,
        wall_seconds=time.perf_counter() - wall, compile_seconds=prob.compile_seconds,
        starts=tuple({key: v for key, v in run.items() if key != "x"} for run in runs),
        nuisance=nuisance, model_name=model.name, model_source=str(model.mechanism.source),
        measurement_source=str(measurement.source or ""),
        spool=None if prob.system.options.spool is None else (
            prob.system.options.spool.natural_frequency, prob.system.options.spool.damping),
        truth={n: v for n, v in true_parameters(measurement).items() if n in names})


# -- outputs -------------------------------------------------------------------------------
_TABLE = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")


def _format(value: float) -> str:
    return repr(float(f"{value:.7g}"))


def updated_model_text(text: str, values: Mapping[str, float], source: str = "",
                       notes: Mapping[str, str] | None = None) -> str:
    """The model file ``text`` with ``values`` ({"lift.leakage": SI value, "bulk_modulus":
    ..., "lift.counterbalance.setting": ...}) written into their fields: [actuators.<name>],
    [actuators.<name>.counterbalance] or [hydraulics]. Each changed line
    keeps its comment; ``notes`` adds a comment per name. Raises InputError when a field
    is not written as ``key = value`` in its table."""
    lines = text.splitlines(keepends=True)
    table_of = {}
    for name in values:
        if "." in name:
            act, key = name.rsplit(".", 1)
            table_of[name] = (f"actuators.{act}", key)
        else:
            table_of[name] = ("hydraulics", name)
    found = set()
    current = ""
    for i, line in enumerate(lines):
        m = _TABLE.match(line)
        if m and not line.lstrip().startswith("[["):
            current = re.sub(r"\s+", "", m.group(1)).replace('"', "")
            continue
        for name, (table, key) in table_of.items():
            if table != current:
                continue
            km = re.match(rf"^([ \t]*{re.escape(key)}[ \t]*=[ \t]*)"
                          rf"(\"[^\"\n]*\"|'[^'\n]*'|[^#\s][^#\r\n]*?)([ \t]*)(#[^\r\n]*)?"
                          rf"(\r?\n?)$", line)
            if not km:
                continue
            comment = km.group(4) or ""
            note = (notes or {}).get(name)
            if note:
                comment = (comment + "  " if comment else "# ") + note
            new_value = _format(values[name])
            pad = km.group(3) or (" " if comment else "")
            if comment and len(new_value) < len(km.group(2)):
                pad += " " * (len(km.group(2)) - len(new_value))
            lines[i] = (km.group(1) + new_value + (pad if comment else "") + comment
                        + km.group(5))
            found.add(name)
    missing = [n for n in values if n not in found]
    if missing:
        table, key = table_of[missing[0]]
        raise InputError(f"{source or 'the model file'}: cannot find the line "
                         f"'{key} = ...' in table [{table}] to write '{missing[0]}'")
    return "".join(lines)


def write_model(result: IdentificationResult, path, model: Model | str | None = None,
                overwrite: bool = False, which: str = "all") -> Path:
    """Write a copy of the model file with the identified values; return its path.

    The original text is kept, comments included; only the identified fields change,
    each with a comment giving the nominal value, the standard error and whether the data
    determine it. which: "all" (default: the least-squares optimum as a whole, the model
    that best fits the data), "determined" (only the parameters the data determine; the
    others keep their file values) or "identifiable" (only those within the tolerance). Never
    writes over the model file itself, nor (unless ``overwrite``) over any file. The
    written file is read back and checked.
    """
    from .io.modelfile import read_model

    source = Path(result.model_source if model is None else as_model(model).mechanism.source)
    path = Path(path)
    if path.resolve() == source.resolve():
        raise InputError(f"{path} is the model file itself; write the identified model "
                         "to another file")
    refuse_existing([path], overwrite)
    choices = {"determined": result.determined_parameters,
               "identifiable": result.identified_parameters, "all": result.parameters}
    if which not in choices:
        raise InputError(f"which must be one of {', '.join(choices)}, got {which!r}")
    values = choices[which]
    notes = {}
    for i, n in enumerate(result.names):
        if n in values:
            quality = ("identifiable" if result.identifiable[i] else "determined"
                       if result.determined[i] else "NOT determined by the data")
            notes[n] = (f"identified, {quality} (nominal {result.nominal[i]:.4g}, "
                        f"std error {result.std_errors[i]:.2g})")
    text = source.read_text(encoding="utf-8")
    header = (f"# Identified by redyn from {result.measurement_source or 'a measurement'}: "
              f"{len(values)} hydraulic parameters written\n# ({int(result.determined.sum())} "
              f"of {len(result.names)} determined by the data, "
              f"{int(result.identifiable.sum())} to ±{100 * result.tolerance:g} %; "
              f"χ²/dof {result.chi2_per_dof:.3f}). Original: {source}\n")
    new = header + updated_model_text(text, values, str(source), notes)
    with open(path, "w" if overwrite else "x", encoding="utf-8") as fh:
        fh.write(new)
    written = hydraulic_parameters(read_model(path))
    for n, v in values.items():
        got = written[n]
        if not math.isclose(got, v, rel_tol=1e-6, abs_tol=0.0):
            raise InputError(f"{path}: '{n}' reads back as {got!r}, not {v!r}")
    return path


def _fmt(v, digits=4) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.{digits}g}"


_ADEQUATE = {True: "yes", False: "no", None: "not testable, noise estimated"}


def report_markdown(result: IdentificationResult) -> str:
    """A short Markdown summary: setup, fit, parameter table, warnings, correlations."""
    tol = f"±{100 * result.tolerance:g} %"
    valve = ("ideal valve, x_v = k_v u (eq. 32)" if result.spool is None else
             f"valve spool dynamics {result.spool[0] / (2 * math.pi):.3g} Hz, "
             f"damping {result.spool[1]:.3g}")
    out = [f"# Parameter identification: {result.model_name}", "",
           f"- measurement: {result.measurement_source or '(in memory)'}",
           f"- model file: {result.model_source} ({valve})",
           "- method: bounded nonlinear least squares (scipy least_squares, trf) of simulated "
           "against measured positions and pressures, parameters normalized by their "
           "nominal values, exact Jacobian from forward sensitivities integrated by CVODES",
           f"- residuals: {result.n_residuals} ({', '.join(result.residual_rms)}), "
           f"weighted by noise ({result.noise_source}): "
           + ", ".join(f"{c} {_fmt(v, 3)}" for c, v in result.noise.items()),
           f"- status: {result.status} ({result.message})",
           f"- cost ½Σ(r/σ)²: {result.cost:.6g}, χ²/dof {result.chi2_per_dof:.3f} (fits to "
           f"the noise level: {_ADEQUATE[result.model_adequate]}); "
           f"{len(result.starts)} start(s), costs "
           + ", ".join(_fmt(st['cost'], 6) for st in result.starts),
           f"- evaluations: {result.n_evaluations} simulations with sensitivities "
           f"({result.n_jacobians} Jacobians used); wall time {result.wall_seconds:.1f} s "
           f"(building and compiling {result.compile_seconds:.1f} s)",
           "- residual RMS: " + ", ".join(
               f"{c} {v * 1e3:.3g} mm" if c.startswith("d_") else f"{c} {v / 1e6:.3g} MPa"
               for c, v in result.residual_rms.items()),
           "- nuisance: " + ", ".join(f"{n} {_fmt(v)}" for n, v in result.nuisance.items()),
           f"- determined: relative standard error ≤ {100 * result.max_relative_error:g} %, "
           "not at a bound; identifiable: "
           f"determined to {tol} (2σ) by a model that fits to the noise level",
           "", "| parameter | unit | nominal | identified | std error | rel. std error | "
           f"determined | identifiable ({tol}) |"
           + (" true | error vs true |" if result.truth else ""),
           "|---|---|---|---|---|---|---|---|" + ("---|---|" if result.truth else "")]
    for row in result.rows():
        line = (f"| {row['parameter']} | {row['unit']} | {_fmt(row['nominal'])} | "
                f"{_fmt(row['identified'])} | {_fmt(row['std_error'], 2)} | "
                f"{_fmt(row['relative_std_error_percent'], 2)} % | "
                f"{_fmt(row['determined'])} | {_fmt(row['identifiable'])} |")
        if result.truth:
            line += f" {_fmt(row['true'])} | {_fmt(row['error_vs_true_percent'], 2)} % |"
        out.append(line)
    out += ["", "## Warnings", ""]
    out += [f"- {w}" for w in result.warnings] or ["- none"]
    out += ["", "## Correlation", "", "| | " + " | ".join(
        str(i + 1) for i in range(len(result.names))) + " |",
            "|---|" + "---|" * len(result.names)]
    for i, n in enumerate(result.names):
        out.append(f"| {i + 1} {n} | " + " | ".join(f"{c:+.2f}" for c in result.correlation[i])
                   + " |")
    return "\n".join(out) + "\n"


def report_paths(directory, stem: str = "identification") -> list[Path]:
    """The files :func:`write_report` writes: <stem>.csv and <stem>.md in ``directory``."""
    directory = Path(directory)
    return [directory / f"{stem}.csv", directory / f"{stem}.md"]


def write_report(result: IdentificationResult, directory, overwrite: bool = False,
                 stem: str = "identification") -> list[Path]:
    """Write <stem>.csv (one row per parameter) and <stem>.md into ``directory``;
    refuse to replace existing files unless ``overwrite``."""
    Path(directory).mkdir(parents=True, exist_ok=True)
    csv_path, md_path = report_paths(directory, stem)
    refuse_existing([csv_path, md_path], overwrite)
    rows = result.rows()
    cols = list(rows[0])
    lines = [",".join(cols)]
    for row in rows:
        lines.append(",".join(
            (str(row[c]) if isinstance(row[c], str) else
             str(bool(row[c])).lower() if isinstance(row[c], (bool, np.bool_)) else
             repr(float(row[c]))) for c in cols))
    mode = "w" if overwrite else "x"
    with open(csv_path, mode, encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")
    with open(md_path, mode, encoding="utf-8") as fh:
        fh.write(report_markdown(result))
    return [csv_path, md_path]
