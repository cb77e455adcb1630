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
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from redyn.errors import InputError
from redyn.identification.base_fit import base_truth, is_base
from redyn.identification.blocks import MAX_FIT_SAMPLES
from redyn.identification.measurements import true_parameters
from redyn.identification.parameters import default_bounds, default_parameters, parameter_kind
from redyn.identification.seeds import check_seed
from redyn.identification.sensitivities import Problem
from redyn.io.load import as_model
from redyn.io.measurement import Measurement
from redyn.mechanics.model import Model
from redyn.plant.simulate import DEFAULT_RTOL
from redyn.plant.system import (
    UNITS,
    SystemOptions,
)

#: A parameter whose relative standard error exceeds this is not determined by the data.
MAX_RELATIVE_ERROR = 0.5


#: A parameter is identifiable when its 2σ interval is within ±TOLERANCE of its value.
TOLERANCE = 0.05


#: χ²/dof beyond 1 + LACK_OF_FIT_Z·sqrt(2/dof) means the model misses the data.
LACK_OF_FIT_Z = 3.0


#: Correlations beyond this are reported.
HIGH_CORRELATION = 0.95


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
    synthetic measurement's metadata, else empty. predicted_std_errors: what the record
    was predicted to determine before the fit, sqrt(diag((JᵀJ)⁻¹)) from the Jacobian at
    the start values (the file's, or ``parameters``) with the noise model (χ²/dof = 1):
    the prediction of ``redyn design-experiment``, beside the achieved std_errors.
    block_size: samples averaged into each residual (1: every sample is one; see
    ``max_fit_samples``), so that n_residuals counts block means and residual_rms is theirs.
    combinations: with base parameters fitted ("base.1", ...), each one's combination of
    the standard parameters ("links.boom.m + 0.42·links.arm.m"); base_prior: the named
    inertial parameters they were fitted around (the start), from which write_model finds
    the consistent point nearest to them (base_fit.py).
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
    predicted_std_errors: np.ndarray | None = None
    block_size: int = 1
    combinations: Mapping[str, str] = field(default_factory=dict)
    base_prior: Mapping[str, float] = field(default_factory=dict)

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
            if self.combinations:
                row["combination"] = self.combinations.get(n, "")
            if self.predicted_std_errors is not None:
                pred = float(self.predicted_std_errors[i])
                row["predicted_std_error"] = pred
                row["predicted_relative_percent"] = (100 * pred / abs(float(self.nominal[i]))
                                                     if self.nominal[i] else math.nan)
                row["achieved_over_predicted"] = (float(self.std_errors[i]) / pred
                                                  if 0 < pred < math.inf else math.nan)
            if self.truth:
                tv = self.truth.get(n, math.nan)
                row["true"] = tv
                row["error_vs_true_percent"] = (100 * (float(self.values[i]) / tv - 1)
                                                if tv else math.nan)
            out.append(row)
        return out


# -- identification -----------------------------------------------------------------------
def _truth(true: Mapping[str, float], names, bmap) -> dict[str, float]:
    """The true values of ``names`` of a synthetic record (base parameters from its true
    inertial parameters)."""
    return {**{n: v for n, v in true.items() if n in names}, **base_truth(true, bmap)}


def _random_starts(base, lb, ub, k, starts, seed):
    """The nominal point, then seeded points log-uniform in [½, 2] × nominal (inside the
    bounds; of the magnitude for a negative nominal, as a base parameter's may be) for the
    parameters; nuisance unknowns start at zero."""
    rng = np.random.default_rng(seed)
    points = [base]
    half, double = 0.5 * base[:k], 2.0 * base[:k]
    lo_s = np.maximum(lb[:k], np.minimum(half, double))    # lo_s <= nominal <= hi_s
    hi_s = np.minimum(ub[:k], np.maximum(half, double))
    pos, neg = lo_s > 0, hi_s < 0
    for _ in range(starts - 1):
        x = base.copy()
        mag_lo = np.where(pos, lo_s, np.where(neg, -hi_s, 1.0))
        mag_hi = np.where(pos, hi_s, np.where(neg, -lo_s, 1.0))
        log_uniform = np.exp(rng.uniform(np.log(mag_lo), np.log(mag_hi)))
        x[:k] = np.where(pos, log_uniform, np.where(neg, -log_uniform,
                                                    rng.uniform(lo_s, hi_s)))
        points.append(x)
    return points


def _covariance(r: np.ndarray, J: np.ndarray,
                s2: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """(covariance of the normalized unknowns σ̂² (JᵀJ)⁻¹, standard deviations with inf
    along numerically singular directions, σ̂²); ``s2`` given: σ̂² = s2 (1: the noise
    model's variance, for a prediction)."""
    dof = max(1, len(r) - J.shape[1])
    s2 = float(r @ r) / dof if s2 is None else float(s2)
    _, sv, Vt = np.linalg.svd(J, full_matrices=False)
    singular = sv <= sv[0] * 1e-10 if sv.size else np.zeros(0, bool)
    inv2 = np.zeros_like(sv)          # (no 1/0 evaluated: NumPy's warning reached the user)
    inv2[~singular] = 1.0 / sv[~singular]**2
    cov = (Vt.T * inv2) @ Vt * s2
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    if singular.any():
        weight = np.max(np.abs(Vt[singular]), axis=0)
        std = np.where(weight > 1e-3, np.inf, std)
    return cov, std, s2


def _spool_hint(measurement: Measurement, options: SystemOptions | None) -> str | None:
    """What to try when the record's header names a valve spool (``redyn synth``:
    spool_natural_frequency, rad/s) that the fit did not model, else None."""
    meta = measurement.metadata
    try:
        w, zeta = float(meta["spool_natural_frequency"]), float(meta.get("spool_damping", 0.7))
    except (KeyError, ValueError):
        return None
    fitted = options.spool if options is not None else None       # SpoolDynamics or None
    wf = fitted.natural_frequency if fitted is not None else None
    if not w > 0 or (wf is not None and abs(wf - w) <= 1e-6 * w):
        return None
    f = w / (2 * math.pi)
    used = ("the model file's valves" if wf is None else
            f"a spool of {wf / (2 * math.pi):.4g} Hz")
    return (f"the record's header says its valves had a second-order spool of {f:.4g} Hz "
            f"(damping {zeta:g}), and this fit used {used}: fit with the record's, "
            f"`redyn identify --spool-frequency {f:.4g}` (options=SystemOptions(spool="
            f"SpoolDynamics(2*pi*{f:.4g}, {zeta:g})))")


def identify(model: Model | str, measurement: Measurement | str | Path,
             fit: Sequence[str] | None = None,
             bounds: Mapping[str, tuple[float, float]] | None = None, starts: int = 3,
             progress: Callable[[float], None] | None = None, *, seed: int = 0,
             noise: Mapping[str, float] | None = None, use_pressures: bool = True,
             tolerance: float = TOLERANCE, max_relative_error: float = MAX_RELATIVE_ERROR,
             rtol: float = DEFAULT_RTOL, max_evaluations: int = 40,
             options: SystemOptions | None = None,
             parameters: Mapping[str, float] | None = None,
             max_fit_samples: int | None = MAX_FIT_SAMPLES) -> IdentificationResult:
    """Fit hydraulic parameters of ``model`` to a measured run (section V.B).

    model: a Model, built-in name or model file; measurement: a Measurement or the path
    of a measurement file (its actuators must be the model's cylinders). fit: the names
    of the parameters to fit, as in ``HydraulicSystem.parameter_names`` (default
    :func:`default_parameters`: V01, V02, C_t, F_c, β per cylinder); "base" among them
    fits the inertial base parameters (``Model.base_parameters``, named "base.1", ...,
    their combinations in the result's ``combinations``; base_fit.py), bounds β₀ ± 0.5
    of their size. bounds: {name: (lower, upper)} in SI, overriding
    :func:`default_bounds`. starts: number of starts — the nominal values, then seeded
    random points (``seed``); the best fit wins. progress(fraction) is called as the work
    advances.

    noise: sensor noise {"position": m, "pressure": Pa, "quantization": m} overriding
    the file's metadata (else estimated). use_pressures: fit measured pressures too.
    tolerance: the relative precision asked for; a parameter is *identifiable* when
    its 2σ interval lies within ±tolerance of its value (and it is determined).
    max_relative_error: beyond this relative standard error (or at a bound, or along a
    singular direction of JᵀJ) a parameter is *not determined* at all; the updated model
    file keeps the file's value for it. rtol: integration tolerance (rtol = atol) of the
    state and its sensitivities, the simulations' default (at 1e-7 the fit of the paper's
    run agrees to four digits in cost and three in the standard errors).
    max_evaluations: per start. options: the model's SystemOptions, e.g. with valve spool
    dynamics (beyond the paper).
    parameters: {name: value} overriding the model file's values, as for ``simulate``:
    held for the parameters not fitted, the start values of the fitted ones.
    max_fit_samples: a record with more samples per channel is fitted on the means of
    blocks of consecutive samples (at most 10 ms each, :mod:`~redyn.identification.blocks`),
    each weighted by √(its samples) / noise: the same estimate and standard errors to
    within the information in the motion inside one block, at the cost of a few thousand
    output times; the result's block_size says how many (None: every sample).
    """
    from scipy.optimize import least_squares  # late: a slow import
    wall = time.perf_counter()
    if isinstance(fit, Mapping) or isinstance(fit, str):
        raise InputError("fit is the list of parameter names to fit; values to hold go "
                         "in parameters={name: value}")
    if parameters is not None and not isinstance(parameters, Mapping):
        raise InputError("parameters is a mapping {name: value} of values to use; the "
                         "names to fit go in fit=[...]")
    model = as_model(model)
    names = list(fit) if fit else default_parameters(model)
    if not isinstance(starts, int) or starts < 1:
        raise InputError(f"starts must be a positive integer, got {starts!r}")
    check_seed(seed)
    if not 0 < tolerance < 1 or not 0 < max_relative_error:
        raise InputError("tolerance must lie in (0, 1) and max_relative_error be positive")
    prob = Problem(model, measurement, names, noise, rtol, options, use_pressures, parameters,
                   max_fit_samples)
    measurement, names, bmap = prob.measurement, prob.names, prob.base
    k = len(names)
    lo, hi = np.empty(k), np.empty(k)
    for i, n in enumerate(names):
        lo[i], hi[i] = (bmap.bounds(bmap.names.index(n)) if is_base(n)
                        else default_bounds(n, prob.nominal[i]))
        if bounds and n in bounds:
            lo[i], hi[i] = map(float, bounds[n])
        start_value = prob.start[i]
        if not (lo[i] < hi[i]) or not lo[i] <= start_value <= hi[i]:
            raise InputError(f"bounds of '{n}' must satisfy lower < upper around the "
                             f"start value {start_value:g}; got [{lo[i]:g}, {hi[i]:g}]")
    big = 50.0   # nuisance bounds: ±50 mm, ±5 MPa in scaled units
    lb = np.concatenate([lo / prob.scales, np.full(prob.n_nuisance, -big)])
    ub = np.concatenate([hi / prob.scales, np.full(prob.n_nuisance, big)])
    base = np.concatenate([prob.start / prob.scales, np.zeros(prob.n_nuisance)])
    start_points = _random_starts(base, lb, ub, k, starts, seed)

    current = {"start": 0, "nfev": 0}

    # A long record (block means): the optimizer sees the residuals and Jacobian reduced by
    # a QR to n + 1 rows, the same trust-region steps without SVDs of the tall Jacobian.
    reduced = prob.blocks is not None

    def fun(x):
        r = prob.reduced(x)[0] if reduced else prob.residuals(x)
        current["nfev"] += 1
        if progress is not None:
            done = current["start"] + min(1.0, current["nfev"] / max_evaluations)
            progress(min(0.999, done / starts))
        return r

    def jac(x):
        return prob.reduced(x)[1] if reduced else prob.evaluate(x)[1]

    runs, n_jac = [], 0
    r0, J0 = prob.evaluate(start_points[0])      # the prediction at the start values
    predicted = (_covariance(r0, J0, 1.0)[1][:k] * prob.scales
                 if np.all(np.isfinite(J0)) else None)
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
        hint = _spool_hint(measurement, options)
        if hint:
            warnings.append(hint)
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
            if prob.free_cap:
                nuisance[f"{a}.initial_cap_pressure"] += float(prob.pc0_measured[j])
    return IdentificationResult(
        names=tuple(names), values=values, nominal=prob.nominal, std_errors=std,
        relative_std_errors=rel, correlation=corr, determined=determined,
        identifiable=identifiable, tolerance=float(tolerance),
        max_relative_error=float(max_relative_error), lower=lo, upper=hi,
        units=tuple(bmap.units[bmap.names.index(n)] if is_base(n) else
                    UNITS.get(parameter_kind(n), "") for n in names),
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
        truth=_truth(true_parameters(measurement), names, bmap),
        predicted_std_errors=predicted,
        combinations={} if bmap is None else dict(zip(bmap.names, bmap.labels)),
        base_prior={} if bmap is None else prob.base_prior,
        block_size=1 if prob.blocks is None else prob.blocks.size)
