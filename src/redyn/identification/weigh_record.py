"""The samples a weighing uses (identification/weigh.py): one record filtered, its
regressor Y_d, the drives' forces, and which equations count — the cylinders' away from
transients and end stops, a swing drive's while its holding brake is released."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redyn.errors import InputError, MeasurementError
from redyn.hydraulics.swing_motor import SwingBrake
from redyn.io.measurement import Measurement
from redyn.mechanics.model import Model
from redyn.plant.rest import levers

TRANSIENT = 4.0               # × the median force rate: a transient, left out


@dataclass(frozen=True)
class Record:
    """The filtered samples of one record: Y_d (N, m, n_π), pressure force (N, m),
    ḋ (N, m), sample times (N,); velocity_noise (m,) m/s: the filtered ḋ's noise (from
    the positions' scatter about their smoothed values); rows (N, m): the equations used
    (a swing drive's not while its brake holds, nor in its own transients)."""

    t: np.ndarray
    Y: np.ndarray
    force: np.ndarray
    ddot: np.ndarray
    total: int
    velocity_noise: np.ndarray
    rows: np.ndarray


def record(model: Model, m: Measurement, window: float, margin: float,
           values=None) -> Record:
    """The filtered samples of ``m`` (``Record``); window (s) of the filter, margin (m)
    from the end stops; values: the run-time parameters by name (the drives' levers:
    ``areas``; None: the file's)."""
    if m.p_cap is None:
        raise MeasurementError(f"weighing needs the chamber pressures (p_cap_*, p_rod_* "
                               f"columns); {m.source or 'the record'} has none")
    if tuple(m.actuators) != tuple(model.actuator_names):
        raise MeasurementError(f"the record's cylinders {list(m.actuators)} are not the "
                               f"model's {model.actuator_names}")
    if not model.fully_actuated:
        raise InputError(f"weighing needs a fully actuated machine; '{model.name}' is not")
    t = m.t
    h = float(np.median(np.diff(t)))
    if np.max(np.abs(np.diff(t) - h)) > 1e-6 * max(h, 1e-9) + 1e-9:
        raise MeasurementError(f"weighing needs uniformly sampled records; "
                               f"{m.source or 'the record'} is not")
    k = max(5, int(round(window / h)) | 1)           # odd, at least 5 samples
    if len(t) < 3 * k:
        raise MeasurementError(f"{m.source or 'the record'} holds {len(t)} samples; "
                               f"weighing with a {window:g} s window needs at least {3 * k}")
    # scipy.signal costs ~3 s to import: here, not at `import redyn` (weigh is public)
    from scipy.signal import savgol_coeffs, savgol_filter

    mech = model.mechanism
    d = savgol_filter(m.d, k, 3, axis=0)
    dd = savgol_filter(m.d, k, 3, deriv=1, delta=h, axis=0)
    ddd = savgol_filter(m.d, k, 3, deriv=2, delta=h, axis=0)
    A1, A2 = areas(mech, d, values)
    force = savgol_filter(m.p_cap * A1 - m.p_rod * A2, k, 3, axis=0)
    # White position noise σ leaves d − d_smooth with variance σ² (1 − c0) (a projection
    # with central weight c0) and ḋ with σ |c_1|, c_1 the derivative's weights.
    c0 = savgol_coeffs(k, 3)[k // 2]
    sigma_d = np.sqrt(np.mean((m.d - d)[k:-k] ** 2, axis=0) / (1 - c0))
    sigma_v = sigma_d * np.linalg.norm(savgol_coeffs(k, 3, deriv=1, delta=h))
    lo = np.array([a.s_min for a in mech.actuators.values()])
    hi = lo + np.array([a.stroke for a in mech.actuators.values()])
    keep = np.all((d > lo + margin) & (d < hi - margin), axis=1)
    # Transients (valve steps, the oil column ringing) that the filter cannot follow:
    # a force rate beyond TRANSIENT × its median on any cylinder, widened by a window.
    rate = np.abs(savgol_filter(m.p_cap * A1 - m.p_rod * A2, k, 3, deriv=1, delta=h, axis=0))
    swing = np.array([getattr(a, "kind", "") == "swing" for a in mech.actuators.values()], bool)
    rows = np.ones_like(rate, bool)
    fast = np.any((rate > TRANSIENT * np.median(rate, axis=0))[:, ~swing], axis=1)
    keep &= ~_widen(fast, k)
    for i in np.flatnonzero(swing):     # a swing drive: its own row only while released
        released = ~_widen(brake_holds(mech, model.actuator_names[i], m.u[:, i]), k)
        busy = rate[:, i] > TRANSIENT * np.median(rate[released, i]) if np.any(released) \
            else np.ones(len(t), bool)
        rows[:, i] = released & ~_widen(busy & released, k)
    keep[: k // 2] = keep[len(t) - k // 2:] = False
    idx = np.flatnonzero(keep)
    if len(idx) < 2 * k:
        raise MeasurementError(f"{m.source or 'the record'}: only {len(idx)} samples lie "
                               f"{margin * 1e3:g} mm or more from the end stops")
    Q, QD = zip(*(model.from_actuator(d[i], dd[i]) for i in idx))
    Q, QD = np.array(Q), np.array(QD)
    QDD = np.empty_like(Q)
    for j, i in enumerate(idx):
        _, J, H = model.kinematics(Q[j])
        QDD[j] = np.linalg.solve(J, ddd[i] - np.einsum("kab,a,b->k", H, QD[j], QD[j]))
    Yq = model._regressor.batch(Q, QD, QDD)                        # (N, n, n_π)
    Js = np.array([model.kinematics(q)[1] for q in Q])            # (N, m, n)
    Yd = np.linalg.solve(np.transpose(Js, (0, 2, 1)), Yq)         # J⁻ᵀ Y
    return Record(t[idx], Yd, force[idx], dd[idx], len(t), sigma_v, rows[idx])


def _widen(flags, k: int) -> np.ndarray:
    """The flags (N,) widened by a filter window of k samples."""
    return np.convolve(np.asarray(flags, float), np.ones(k), mode="same") > 0


def areas(mech, d, values=None) -> tuple[np.ndarray, np.ndarray]:
    """(A1, A2) (N, m) with the force A1 P1 − A2 P2 of each drive at the samples d (N, m):
    the drive's levers (``plant.rest.levers``: a cylinder's areas; a rack's r A1, r A2; a
    swing motor's η a; a two-cylinder slew's port levers at ψ), ``values`` the parameters
    (a rack's radius, ...; None: the model file's)."""
    d = np.asarray(d, float)
    out = np.empty((2,) + d.shape)
    for i, (name, a) in enumerate(mech.actuators.items()):
        a1, a2 = levers(name, a, d[:, i], values)
        out[0, :, i], out[1, :, i] = a1, a2
    return out[0], out[1]


def brake_holds(mech, name: str, u) -> np.ndarray:
    """(N,) True where the swing drive's holding brake is applied (its spool within the
    brake's release of centre, hydraulics/swing_motor.py): the pressures do not show the
    torque it carries, so the drive's equation is left out there."""
    h = mech.actuators[name].hydraulics
    if not (h.extra or {}).get("brake_torque") or h.valve_gain is None:
        return np.zeros(len(u), bool)
    brake = SwingBrake(h.extra["brake_torque"])
    return np.array([float(brake.applied(h.valve_gain * x)) > 1e-3 for x in u])


def friction_columns(rec: Record, eps: float) -> np.ndarray:
    """(N, m, 2m): per cylinder its tanh(ḋ/ε') and ḋ in its own row. ε' = √(ε² +
    (1.25 σ_v)²): the smoothed sign's expectation over the filtered velocity's noise σ_v
    (E sign(v + n) = erf(v / √2σ_v) ≈ tanh(v / 1.25σ_v)), so that the noise at rest
    does not draw random Coulomb forces (which would bias the fit)."""
    N, m = rec.ddot.shape
    X = np.zeros((N, m, 2 * m))
    for i in range(m):
        scale = np.hypot(eps, 1.2533 * rec.velocity_noise[i])
        X[:, i, 2 * i] = np.tanh(rec.ddot[:, i] / scale)
        X[:, i, 2 * i + 1] = rec.ddot[:, i]
    return X
