"""Payload weighing: the payload's mass (and com) from cylinder positions and pressures.

The cylinders' forces balance the rigid-body dynamics, which are linear in the inertial
parameters (``mechanics.regressor``): per sample k and cylinder i,

    A1 P1 − A2 P2 = Y_d(d, ḋ, d̈) (π_0 + m_p φ(c)) + F_c tanh(ḋ/ε) + β ḋ

with π_0 the empty machine's standard parameters (the model file's, or corrected by a tare
record), φ(c) = [1, c_x, c_y, |c|²] the payload's entries of π at its com c, and the
friction of the model's law (Coulomb smoothed at ``SystemOptions.coulomb_smoothing``, and
viscous) fitted with the payload: its coefficients start from the model file's, a prior
of ±50 % (friction is rarely known better). ḋ, d̈ and the pressures come from one
Savitzky–Golay filter (cubic, ``window`` s), so all terms share its delay-free bandwidth;
samples within half a window of the record's ends or ``stroke_margin`` of an end stop
(whose force the pressures do not show) are left out.

The least squares are weighted per cylinder by the residuals' RMS (two passes); the
standard error is from a Newey–West covariance (Bartlett weights over ``2 window``): the
filtered residuals are correlated over a window, and the plain formula would claim
several times too much. With ``com=True`` the payload enters as the four numbers
m, m c_x, m c_y, I_O (linear), the com reported where its standard error is below
``COM_DETERMINED`` (m). A tare record (the machine empty, the same kind of motion) fits
corrections of the empty machine's base parameters (prior ±10 %) and its friction first;
the payload is then weighed against the corrected machine, the tare's uncertainty added.

A slewing machine (docs/inertial.md): π has ten entries per body and the payload's are
φ(c) = [1, c, |c|² 1 − c cᵀ] at its com c (3,); the swing drive's equation is its torque
η a (p_A − p_B), used only while its holding brake is released (the brake's torque does
not show in the pressures) and outside its own transients; ``com=True`` fits m and m δc
by Gauss–Newton about the file's com: δc in 3-D (the lateral com_z too, reported where
its standard error is below ``COM_DETERMINED``), else in the plane with z held.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from redyn.errors import InputError, MeasurementError
from redyn.io.load import as_model
from redyn.io.measurement import Measurement, read_measurement
from redyn.mechanics.inertial import PAYLOAD, inertial_parameters
from redyn.mechanics.inertial_spatial import STANDARD as STANDARD_3D
from redyn.mechanics.model import Model
from redyn.identification.weigh_record import Record, friction_columns
from redyn.identification.weigh_record import record as filtered_record
from redyn.plant.system import SystemOptions

DEFAULT_WINDOW = 0.3          # s, the Savitzky–Golay window
DEFAULT_STROKE_MARGIN = 5e-3  # m from either end of the stroke
FRICTION_PRIOR = 0.5          # relative standard deviation of the file's friction
TARE_PRIOR = 0.1              # relative standard deviation of the empty machine's β
COM_DETERMINED = 0.05         # m: a com standard error below this is reported
RUNNING_WINDOW = 1.0          # s, the windows of the running estimate
GAUSS_NEWTON = 12            # iterations of a slewing machine's payload com
METHOD_WINDOWS = (0.7, 1.4)    # the filter windows (× window) of the method's error
LAG_WINDOWS = 4               # the Newey–West bandwidth, in filter windows
NEGATIVE_SIGMAS = 3.0         # a mass below -3σ is noted: the record does not fit


@dataclass(frozen=True)
class WeighResult:
    """A payload weighed from one record.

    mass (kg) and std_error (kg, 1σ: the statistical error, tare included, and the
    method's, std_statistical and std_method); com (2,) m in the carrying body's
    frame with com_std_error, or None where not estimated or not determined; com_z,
    com_z_std_error (m): a slewing machine's lateral com likewise (None: held at the
    file's); friction
    {"<cylinder>.coulomb_friction": N, "<cylinder>.viscous_friction": N s/m} fitted;
    residual_rms (m,) N per cylinder; t_running, mass_running, std_running (W,): the
    estimate over 1 s windows of the cycle (friction held at the whole record's; NaN in
    a window with no sample used: a transient, an end stop); samples:
    the samples used of the record's; tared: a tare record corrected the empty machine.
    """

    model_name: str
    body: str
    mass: float
    std_error: float
    com: np.ndarray | None
    com_std_error: np.ndarray | None
    friction: dict
    residual_rms: np.ndarray
    actuators: tuple[str, ...]
    t_running: np.ndarray
    mass_running: np.ndarray
    std_running: np.ndarray
    samples: int
    total_samples: int
    tared: bool
    window: float
    source: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    std_statistical: float = float("nan")    # kg: of the least squares (Newey–West, batches)
    std_method: float = float("nan")         # kg: the spread over the filter windows
    com_z: float | None = None               # m: a slewing machine's lateral com, if found
    com_z_std_error: float | None = None

    def summary(self) -> str:
        """A few lines for the terminal."""
        out = [f"payload on '{self.body}' of {self.model_name}"
               + (f" from {self.source}" if self.source else "")
               + f": {self.mass:.1f} kg ± {self.std_error:.1f} kg (1σ; "
               f"{self.samples} of {self.total_samples} samples"
               + (", tared" if self.tared else ", against the model file's empty machine")
               + ")"]
        if self.com is not None:
            out.append(f"  com ({self.com[0]:.3f}, {self.com[1]:.3f}) m ± "
                       f"({self.com_std_error[0]:.3f}, {self.com_std_error[1]:.3f}) m")
        if self.com_z is not None:
            out.append(f"  com_z (lateral) {self.com_z:.3f} m ± {self.com_z_std_error:.3f} m")
        for k, v in self.friction.items():
            out.append(f"  {k:34s} {v:12.5g}")
        out += [f"  note: {n}" for n in self.notes]
        return "\n".join(out)


def _solve(A, b, prior_mean, prior_std, lag: int, robust: bool = True, rows=None):
    """Weighted least squares of b (N, m) ≈ A (N, m, p) θ with priors (NaN std: none),
    on the equations ``rows`` (N, m) bool (default all):
    per cylinder weighted by 1 / its residuals' robust scale (MAD), each sample by
    Tukey's bisquare of its residual (c = 4.685 scales: transients the filter cannot
    follow weigh nothing), iterated. Returns (θ, covariance (p, p) Newey–West,
    residuals (N, m), per-cylinder RMS (m,) of the weighted residuals, H⁻¹, the
    weights (N, m))."""
    N, m, p = A.shape
    has = np.isfinite(prior_std)
    P = np.diag(np.where(has, 1.0 / np.where(has, prior_std, 1.0) ** 2, 0.0))
    mean = np.where(np.isfinite(prior_mean), prior_mean, 0.0)
    used = np.ones((N, m), bool) if rows is None else np.asarray(rows, bool)
    W = used.astype(float)
    floor = 1e-9 * max(1.0, float(np.max(np.abs(b))))
    for it in range(8 if robust else 2):
        Aw = A * W[:, :, None]
        H = np.einsum("kip,kiq->pq", Aw, Aw) + P
        theta = np.linalg.solve(H, np.einsum("kip,ki->p", Aw, b * W) + P @ mean)
        r = b - np.einsum("kip,p->ki", A, theta)
        scale = np.array([_mad(r[used[:, i], i]) for i in range(m)])
        scale = np.maximum(scale, floor)
        u = r / (4.685 * scale)
        bisquare = np.where(np.abs(u) < 1, (1 - u ** 2) ** 2, 0.0) if robust else 1.0
        W = np.sqrt(bisquare) / scale[None, :] * used
    rms = np.sqrt(np.sum((r * W) ** 2, axis=0) / np.maximum(np.sum(W > 0, axis=0), 1)) * scale
    g = np.einsum("kip,ki->kp", A * W[:, :, None], r * W)            # scores (N, p)
    S = g.T @ g
    for lag_k in range(1, lag + 1):
        c = g[lag_k:].T @ g[:-lag_k]
        S += (1 - lag_k / (lag + 1)) * (c + c.T)
    Hi = np.linalg.inv(H)
    cov = Hi @ (S + P) @ Hi
    return theta, cov, r, rms, Hi, W


def _mad(x) -> float:
    """1.4826 × the median absolute deviation of x (0 for none)."""
    return 1.4826 * float(np.median(np.abs(x - np.median(x)))) if len(x) else 0.0


def _payload_indices(model: Model) -> list[int]:
    """The payload's entries of π: m, m c_x, m c_y, I_O (a slewing machine's ten)."""
    names = model.inertial_names
    kinds = STANDARD_3D if model.mechanism.slew is not None else ("m", "mc_x", "mc_y", "I_O")
    return [names.index(f"{PAYLOAD}.{k}") for k in kinds]


def _point_mass_gradient(c, dims: int = 2) -> list[np.ndarray]:
    """∂/∂c_x, ∂/∂c_y (and ∂/∂c_z: dims = 3) of ``_point_mass`` at c (3,)."""
    out = []
    for j in range(dims):
        e = np.eye(3)[j]
        T = 2 * c[j] * np.eye(3) - np.outer(e, c) - np.outer(c, e)
        out.append(np.concatenate([[0.0], e, [T[0, 0], T[1, 1], T[2, 2], T[0, 1], T[0, 2],
                                              T[1, 2]]]))
    return out


def _point_mass(c) -> np.ndarray:
    """The payload's entries of π per kg for a point mass at c: [1, c_x, c_y, |c|²], or
    with c (3,) (a slewing machine) [1, c, the tensor |c|² 1 − c cᵀ about the origin]."""
    c = np.asarray(c, float)
    if len(c) == 2:
        return np.array([1.0, c[0], c[1], c @ c])
    T = c @ c * np.eye(3) - np.outer(c, c)
    return np.concatenate([[1.0], c, [T[0, 0], T[1, 1], T[2, 2], T[0, 1], T[0, 2], T[1, 2]]])


def weigh(model: Model | str, record: Measurement | str | Path,
          tare: Measurement | str | Path | None = None, *, com: bool = False,
          window: float = DEFAULT_WINDOW, stroke_margin: float = DEFAULT_STROKE_MARGIN,
          options: SystemOptions | None = None,
          parameters: Mapping[str, float] | None = None) -> WeighResult:
    """Weigh the payload of ``model`` (its ``[payload]``) in ``record``; see the module
    docstring. tare: a record of the machine without payload; com: estimate the payload's
    com too (else it is the file's); window (s): of the derivative filter; parameters:
    {name: value} overriding the model file's, as for ``simulate`` (checked as there): a
    rack's radius, a swing motor's η, i, D (the drives' levers), the empty machine's
    inertial parameters, the friction's prior, the payload's com (its mass is weighed)."""
    model = as_model(model)
    mech = model.mechanism
    if mech.payload is None:
        raise InputError(f"model '{model.name}' declares no [payload]: say which body "
                         "carries it (docs/model-format.md)")
    for label, v in (("window", window), ("stroke_margin", stroke_margin)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
            raise InputError(f"{label} must be a non-negative number, got {v!r}")
    eps = (options or SystemOptions()).coulomb_smoothing
    values = _run_time_values(model, parameters, options)
    for label, r in (("record", record), ("tare", tare)):
        if not (r is None and label == "tare" or isinstance(r, (Measurement, str, Path))):
            raise InputError(f"{label} must be a Measurement or the path of a measurement "
                             f"file, got {type(r).__name__}")
    records = [r if r is None or isinstance(r, Measurement)
               else read_measurement(r, model.actuator_names) for r in (record, tare)]
    try:
        result, lateral = None, com and mech.slew is not None
        if lateral:                 # the lateral com_z too, where the record determines it
            try:
                result = _weigh(model, records, com, window, stroke_margin, eps, values, True)
            except np.linalg.LinAlgError:
                pass
        if result is None or result.com_z is None:   # z undetermined: x, y with z held
            carried = () if result is None else tuple(
                n for n in result.notes if "lateral" in n)
            result = _weigh(model, records, com, window, stroke_margin, eps, values, False,
                            carried)
            lateral = False
        others = [_weigh(model, records, com, f * window, stroke_margin, eps, values, lateral)
                  for f in METHOD_WINDOWS]
    except np.linalg.LinAlgError:
        raise MeasurementError(f"{records[0].source or 'the record'}: the samples left "
                               "(away from transients and end stops) do not determine the "
                               "payload; record more of the machine's motion") from None
    if not all(np.isfinite([x.mass, x.std_error]).all() for x in [result, *others]):
        raise MeasurementError(f"{records[0].source or 'the record'}: the weighing is not "
                               "finite (too few samples in motion?)")
    # The method's own error: the same weighing with the filter window 0.7× and 1.4×
    # (what the filter's bias and the left-out transients do), added to the statistics'.
    method = max(abs(x.mass - result.mass) for x in others)
    out = replace(result, std_error=float(np.hypot(result.std_error, method)),
                  std_statistical=result.std_error, std_method=method)
    if out.mass < -NEGATIVE_SIGMAS * out.std_error:     # no payload weighs less than none
        out = replace(out, notes=out.notes + (
            f"the payload comes out negative, {out.mass:.4g} kg, beyond {NEGATIVE_SIGMAS:g}σ: "
            "the record does not fit the model's empty machine (another machine or model "
            "file? a tare record needed? pressures in another unit or not absolute?)",))
    if result.com is not None:          # the com's method error likewise
        spread = np.max([np.abs(x.com - result.com) if x.com is not None
                         else np.full(2, np.inf) for x in others], axis=0)
        std = np.hypot(result.com_std_error, spread)
        if np.all(std < COM_DETERMINED):
            out = replace(out, com_std_error=std)
        else:
            out = replace(out, com=None, com_std_error=None, notes=out.notes + (
                f"the record does not determine the payload's com (σ = {std[0]:.3g}, "
                f"{std[1]:.3g} m with the method's spread)",))
    if result.com_z is not None:
        spread = max(abs(x.com_z - result.com_z) if x.com_z is not None else np.inf
                     for x in others)
        std = float(np.hypot(result.com_z_std_error, spread))
        out = (replace(out, com_z_std_error=std) if std < COM_DETERMINED else replace(
            out, com_z=None, com_z_std_error=None, notes=out.notes + (
                f"the record does not determine the payload's lateral com (σ_z = {std:.3g} m "
                "with the method's spread); held at the file's",)))
    return out


def _run_time_values(model: Model, parameters, options) -> dict | None:
    """The parameters by name, the model file's with ``parameters`` over them, checked
    as ``simulate`` checks them (``HydraulicSystem.parameter_vector``); None: none given."""
    if parameters is None:
        return None
    from redyn.plant.system import HydraulicSystem

    system = HydraulicSystem(model, options=options)
    return dict(zip(system.parameter_names, system.parameter_vector(parameters)))


def _weigh(model: Model, records, com: bool, window: float, stroke_margin: float,
           eps: float, given: dict | None = None, lateral: bool = False,
           notes: tuple = ()) -> WeighResult:
    """One weighing; given: the run-time parameters (``_run_time_values``; None: the
    file's); lateral: a slewing machine's com_z fitted too (com=True); notes: carried
    over (a first attempt's)."""
    mech, m_act = model.mechanism, model.n_act
    rec = filtered_record(model, records[0], window, stroke_margin, given)
    h = float(np.median(np.diff(records[0].t)))
    lag = LAG_WINDOWS * max(1, int(round(window / h)))
    values = inertial_parameters(mech)
    values = {k: (given or {}).get(k, v) for k, v in values.items()}
    pi0 = model.inertial_vector({**values, "payload.mass": 0.0})
    spatial = mech.slew is not None
    c0 = np.array([values[f"payload.com_{x}"] for x in ("xyz" if spatial else "xy")])
    fric0 = _nominal_friction(model, given)
    fric_std = FRICTION_PRIOR * np.maximum(np.abs(fric0), [1e2, 1e3] * m_act)
    ip = _payload_indices(model)
    notes = list(notes)
    dims = 3 if lateral else 2          # the com's coordinates fitted (Gauss–Newton)

    tare_cov, tare_Yb = None, None
    if records[1] is not None:
        tr = filtered_record(model, records[1], window, stroke_margin, given)
        bp = model.base_parameters()
        Yb = tr.Y[:, :, bp.independent]
        beta0 = bp.values(pi0)
        A = np.concatenate([Yb, friction_columns(tr, eps)], axis=2)
        b = tr.force - tr.Y @ pi0
        scale = TARE_PRIOR * np.maximum(np.abs(beta0), 1e-3 * np.max(np.abs(beta0)))
        theta, cov, *_ = _solve(A, b, np.concatenate([np.zeros(bp.rank), fric0]),
                                np.concatenate([scale, fric_std]), lag, rows=tr.rows)
        r = bp.rank
        correction_beta, tare_cov = theta[:r], cov[:r, :r]
        tare_Yb = bp.independent
        fric0 = theta[r:]               # the tare's friction, prior for the load's
        notes.append(f"tare: {len(tr.t)} samples; {r} base parameters of the empty machine "
                     "corrected, its friction fitted")
    else:
        correction_beta = None

    known = rec.Y @ pi0
    if correction_beta is not None:
        known = known + rec.Y[:, :, tare_Yb] @ correction_beta
    b = rec.force - known
    F = friction_columns(rec, eps)
    Yp, c_lin = rec.Y[:, :, ip], np.zeros(3)
    for _ in range(GAUSS_NEWTON if com and spatial else 1):
        if com and spatial:         # m and m δc about c0 + c_lin: Gauss–Newton
            c = c0 + c_lin
            Ap = np.stack([Yp @ _point_mass(c)] + [Yp @ g for g in _point_mass_gradient(
                c, dims)], axis=2)
        elif com:
            Ap = Yp                                              # m, mc_x, mc_y, I_O
        else:
            Ap = (Yp @ _point_mass(c0))[:, :, None]
        A = np.concatenate([Ap, F], axis=2)
        k = Ap.shape[2]
        theta, cov, res, rms, Hi, w = _solve(
            A, b, np.concatenate([np.full(k, np.nan), fric0]),
            np.concatenate([np.full(k, np.nan), fric_std]), lag, rows=rec.rows)
        if com and spatial:
            step = np.zeros(3)
            step[:dims] = np.clip(theta[1:1 + dims] / max(abs(theta[0]), 1e-6), -0.5, 0.5)
            c_lin = c_lin + step
            if np.max(np.abs(step)) < 1e-7:
                break
    if tare_cov is not None:            # the tare's error enters through "known"
        G = Hi @ np.einsum("kip,kiq->pq", A * (w ** 2)[:, :, None], rec.Y[:, :, tare_Yb])
        cov = cov + G @ tare_cov @ G.T
    mass, std = float(theta[0]), float(np.sqrt(cov[0, 0]))
    com_est = com_std = com_z = com_z_std = None
    if com:
        m_safe = mass if abs(mass) > 1e-6 else 1e-6       # no payload: no com to find
        grad = np.hstack([-theta[1:1 + dims, None] / m_safe ** 2, np.eye(dims) / m_safe])
        c = theta[1:1 + dims] / m_safe + ((c0 + c_lin - step)[:dims] if spatial else 0.0)
        cstd = np.sqrt(np.diag(grad @ cov[:1 + dims, :1 + dims] @ grad.T))
        if lateral and cstd[2] < COM_DETERMINED:
            com_z, com_z_std = float(c[2]), float(cstd[2])
        elif lateral:
            notes.append(f"the record does not determine the payload's lateral com (σ_z = "
                         f"{cstd[2]:.3g} m): an offset along the plane normal is seen only "
                         "by the swing drive's torque under slew acceleration and by the "
                         "front's under fast swings; held at the file's")
        c, cstd = c[:2], cstd[:2]
        if np.all(cstd < COM_DETERMINED):
            com_est, com_std = c, cstd
        else:
            notes.append(f"the record does not determine the payload's com (σ = "
                         f"{cstd[0]:.3g}, {cstd[1]:.3g} m); the mass is estimated with the "
                         "com free")
    friction = {}
    for i, a in enumerate(model.actuator_names):
        friction[f"{a}.coulomb_friction"] = float(theta[k + 2 * i])
        friction[f"{a}.viscous_friction"] = float(theta[k + 2 * i + 1])
    c_run = c0.copy() if com_est is None else np.concatenate([com_est, c0[2:]])  # com held
    if com_z is not None:
        c_run[2] = com_z
    column = Yp @ _point_mass(c_run)
    t_run, m_run, s_run = _running(rec, column, b - F @ theta[k:], w, lag, h)
    std = max(std, _batch_std(m_run, s_run))
    return WeighResult(model.name, mech.payload.body, mass, std, com_est, com_std, friction,
                       rms, tuple(model.actuator_names), t_run, m_run, s_run, len(rec.t),
                       rec.total, records[1] is not None, window,
                       str(records[0].source or ""), tuple(notes), com_z=com_z,
                       com_z_std_error=com_z_std)


def _running(rec: Record, column, b, W, lag: int, h: float):
    """The payload's mass over windows of RUNNING_WINDOW s of the cycle (half
    overlapping), its com, the friction and the samples' weights W (N, m) held from the
    whole record's fit: (t, m, σ) (windows,) each; NaN where a window holds fewer than
    a filter's length of samples used."""
    out = []
    t0, t1 = rec.t[0], rec.t[-1]
    for start in np.arange(t0, max(t0, t1 - RUNNING_WINDOW) + 1e-9, RUNNING_WINDOW / 2):
        sel = (rec.t >= start) & (rec.t < start + RUNNING_WINDOW)
        a, r0, w = column[sel], b[sel], W[sel]
        H = np.sum((a * w) ** 2)
        middle = float(start + RUNNING_WINDOW / 2)
        if np.sum(sel) < lag // LAG_WINDOWS or not H > 0:
            out.append((middle, np.nan, np.nan))
            continue
        mass = np.sum(a * w * r0 * w) / H
        g = np.sum(a * w * (r0 - a * mass) * w, axis=1)           # scores (n,)
        L = min(lag, len(g) - 1)
        S = g @ g + sum(2 * (1 - k / (L + 1)) * (g[k:] @ g[:-k]) for k in range(1, L + 1))
        out.append((middle, mass, np.sqrt(max(S, 0.0)) / H))
    if not out:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    return tuple(np.array(x) for x in zip(*out))


def _batch_std(mass, std) -> float:
    """The standard error of the mean from the scatter of the non-overlapping running
    estimates (every other window), weighted by 1/σ²: batch means, honest whatever the
    residuals' correlation within a window; 0 with fewer than 4 windows."""
    m, s = mass[::2], std[::2]
    ok = np.isfinite(m) & np.isfinite(s) & (s > 0)
    m, s = m[ok], s[ok]
    if len(m) < 4:
        return 0.0
    w = 1.0 / s ** 2
    mean = np.sum(w * m) / np.sum(w)
    return float(np.sqrt(np.sum(w * (m - mean) ** 2) / ((len(m) - 1) * np.sum(w))))


def _nominal_friction(model: Model, given: dict | None = None) -> np.ndarray:
    """[F_c, β] per cylinder from ``given`` (the run-time parameters) where there, else
    the file (0 where its law has none)."""
    given, out = given or {}, []
    for name, a in model.mechanism.actuators.items():
        h = a.hydraulics
        out += [given.get(f"{name}.coulomb_friction", h.coulomb_friction or 0.0),
                given.get(f"{name}.viscous_friction", h.viscous_friction)]
    return np.array(out, float)
