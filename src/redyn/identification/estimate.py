"""Velocity and acceleration estimates from sampled cylinder positions.

The paper validates its model against cylinder positions sampled every 57 ms and
estimates velocities with a Kalman observer, which lags (section V). This module gives
that causal observer (:func:`kalman_filter`), an offline Rauch-Tung-Striebel smoother
without the lag (:func:`rts_smoother`) and central differences as the naive baseline
(:func:`finite_difference_velocity`). The recursions run as one compiled C loop
(:mod:`~redyn.identification.kalman_native`, about 0.1 µs a sample and channel); the per-sample
NumPy recursions here are the reference, used without a C compiler.

Model, per channel: constant acceleration driven by white jerk ``w``::

    x = [position, velocity, acceleration],   dx/dt = A x + [0, 0, 1]^T w,
    E[w(t) w(s)] = jerk_psd * delta(t - s),

discretized exactly over every interval ``T = t[i+1] - t[i]`` (the spacing may vary),
and observed as::

    y[i] = position[i] + e[i],   var(e) = position_noise**2 + quantization**2 / 12.

Units follow the data: the defaults assume positions in m, so ``position_noise`` and
``quantization`` are in m, ``jerk_psd`` in m²/s⁵ and ``initial_std`` in m, m/s, m/s².
The defaults of ``position_noise`` and ``quantization`` are the prior for a sensor the
filter is told nothing about (``sensors.FILTER_*``), not the synthetic rig's sensor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from redyn.errors import MeasurementError
from redyn.identification import kalman_native
from redyn.identification.sensors import FILTER_POSITION_NOISE, FILTER_QUANTIZATION

#: White-jerk spectral density [m²/s⁵], chosen for a 0.1 m/s velocity sinusoid of period
#: 6 s (the paper's valve inputs) seen with FILTER_POSITION_NOISE every 57 ms: it minimizes
#: the filter's RMS velocity error, 5 mm/s (amplitude +5 %, lag 11 ms), against 12 mm/s
#: for central differences; the smoother's is 1 mm/s. Raise it for faster motion.
DEFAULT_JERK_PSD = 3e-3

#: Prior standard deviations of position [m], velocity [m/s] and acceleration [m/s²]
#: around the guess from the first two samples: broad, so that the data dominate.
DEFAULT_INITIAL_STD = (1.0, 1.0, 10.0)


@dataclass(frozen=True, eq=False)
class VelocityEstimate:
    """Estimated kinematics of k channels at the sample times.

    ``t`` is (N,) in s; every other array is (N,) or (N, k) like the positions given,
    in the data's units (m, m/s, m/s² for positions in m). ``method`` is
    ``"kalman_filter"`` or ``"rts_smoother"``.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    position_std: np.ndarray
    velocity_std: np.ndarray
    acceleration_std: np.ndarray
    method: str


def discretize_constant_acceleration(T, jerk_psd: float = DEFAULT_JERK_PSD):
    """Exact transition F and process covariance Q of the constant-acceleration model.

    ``T`` is a sample period [s], scalar or array of any shape; returns ``(F, Q)``,
    each of shape ``T.shape + (3, 3)``, for the state [position, velocity,
    acceleration] and white jerk of spectral density ``jerk_psd`` [m²/s⁵].
    """
    T = np.asarray(T, dtype=float)
    one, zero = np.ones_like(T), np.zeros_like(T)
    # F = expm(A T) is a finite Taylor series because A is nilpotent.
    F = np.stack([np.stack([one, T, T**2 / 2], -1),
                  np.stack([zero, one, T], -1),
                  np.stack([zero, zero, one], -1)], -2)
    # Q = ∫₀ᵀ F(s) G q Gᵀ F(s)ᵀ ds with G = [0, 0, 1]ᵀ, integrated in closed form.
    Q = jerk_psd * np.stack([np.stack([T**5 / 20, T**4 / 8, T**3 / 6], -1),
                             np.stack([T**4 / 8, T**3 / 3, T**2 / 2], -1),
                             np.stack([T**3 / 6, T**2 / 2, T], -1)], -2)
    return F, Q


def measurement_variance(position_noise: float = FILTER_POSITION_NOISE,
                         quantization: float = FILTER_QUANTIZATION) -> float:
    """Variance of one position sample [m²]: sensor noise² plus quantization Δ²/12."""
    return position_noise**2 + quantization**2 / 12


def kalman_filter(t, y, position_noise: float | Sequence[float] = FILTER_POSITION_NOISE,
                  jerk_psd: float | Sequence[float] = DEFAULT_JERK_PSD,
                  quantization: float | Sequence[float] = FILTER_QUANTIZATION, *,
                  initial_std: Sequence[float] = DEFAULT_INITIAL_STD) -> VelocityEstimate:
    """Causal (forward-only) Kalman estimate of position, velocity and acceleration.

    ``t`` (N,) strictly increasing sample times [s]; ``y`` (N,) or (N, k) positions of k
    independent channels [m]. ``position_noise`` [m], ``jerk_psd`` [m²/s⁵] and
    ``quantization`` [m] are scalars or one value per channel. The estimate at t[i]
    uses only y[:i+1], so it lags a moving signal.
    """
    t, Y, squeeze, R, q, P0 = _prepare(t, y, position_noise, jerk_psd, quantization,
                                       initial_std)
    x, std = _native_or("filter", t, Y, R, q, P0) or _filter_reference(t, Y, R, q, P0)
    return _estimate(t, x, std, squeeze, "kalman_filter")


def innovation_log_likelihood(t, y, position_noise=FILTER_POSITION_NOISE,
                              jerk_psd=DEFAULT_JERK_PSD, quantization=FILTER_QUANTIZATION,
                              *, initial_std: Sequence[float] = DEFAULT_INITIAL_STD) -> np.ndarray:
    """Log-likelihood (k,) of each channel of y under the filter's model: the sum of
    log N(innovation; 0, S) over the samples from the third on (the first two set the
    prior). Same arguments and units as :func:`kalman_filter`."""
    t, Y, _, R, q, P0 = _prepare(t, y, position_noise, jerk_psd, quantization, initial_std)
    ll = _native_or("likelihood", t, Y, R, q, P0)
    return _log_likelihood_reference(t, Y, R, q, P0) if ll is None else ll


def innovation_log_likelihoods(t, y, position_noise, jerk_psds, quantization=FILTER_QUANTIZATION,
                               *, initial_std: Sequence[float] = DEFAULT_INITIAL_STD
                               ) -> np.ndarray:
    """:func:`innovation_log_likelihood` of every channel of y (N,) or (N, k) under every
    white-jerk density of ``jerk_psds`` (g,) [m²/s⁵]: (g, k), without copying y per
    density."""
    return likelihood_of_densities(t, y, position_noise, quantization,
                                   initial_std=initial_std)(jerk_psds)


def likelihood_of_densities(t, y, position_noise, quantization=FILTER_QUANTIZATION, *,
                            initial_std: Sequence[float] = DEFAULT_INITIAL_STD):
    """f(jerk_psds (g,), channels=None) -> (g, c) :func:`innovation_log_likelihood` of the
    channels (default all k) of y under each density, the data checked and the step
    constants computed once for all calls (for a search over densities)."""
    t, Y, _, R, _, P0 = _prepare(t, y, position_noise, 1.0, quantization, initial_std)
    c = (kalman_native.step_constants(*discretize_constant_acceleration(np.diff(t), 1.0))
         if kalman_native.available() else None)
    x0, _ = _prior(t, Y, P0)

    def f(jerk_psds, channels=None) -> np.ndarray:
        grid = np.atleast_1d(np.asarray(jerk_psds, dtype=float))
        grid = _per_channel("jerk_psd", grid, grid.size)
        chans = np.arange(Y.shape[1]) if channels is None else np.atleast_1d(channels)
        cols = np.tile(chans, grid.size)
        R_all, q_all = R[cols], np.repeat(grid, len(chans))
        ll = (None if c is None else
              kalman_native.run("likelihood", c, Y, R_all, q_all, x0[cols], P0, cols))
        if ll is None:
            ll = _log_likelihood_reference(t, Y[:, cols], R_all, q_all, P0)
        return ll.reshape(grid.size, len(chans))
    return f


def rts_smoother(t, y, position_noise: float | Sequence[float] = FILTER_POSITION_NOISE,
                 jerk_psd: float | Sequence[float] = DEFAULT_JERK_PSD,
                 quantization: float | Sequence[float] = FILTER_QUANTIZATION, *,
                 initial_std: Sequence[float] = DEFAULT_INITIAL_STD) -> VelocityEstimate:
    """Offline Rauch-Tung-Striebel estimate: the Kalman filter plus a backward pass.

    Same arguments and units as :func:`kalman_filter`. The estimate at t[i] uses every
    sample, past and future, so it has no lag; it is not usable in real time.
    """
    t, Y, squeeze, R, q, P0 = _prepare(t, y, position_noise, jerk_psd, quantization,
                                       initial_std)
    xs, std = (_native_or("smoother", t, Y, R, q, P0)
               or _smoother_reference(t, Y, R, q, P0))
    return _estimate(t, xs, std, squeeze, "rts_smoother")


def finite_difference_velocity(t, y) -> np.ndarray:
    """Naive velocity by central differences (one-sided at both ends).

    ``t`` (N,) [s], ``y`` (N,) or (N, k) [m]; returns velocities of the same shape as
    ``y`` [m/s]. Second-order accurate, also on uneven spacing; it amplifies noise.
    """
    t, Y, squeeze = _check_data(t, y)
    v = np.gradient(Y, t, axis=0, edge_order=min(2, len(t) - 1))
    return v[:, 0] if squeeze else v


def _native_or(mode, t, Y, R, q, P0, columns=None):
    """The compiled loop's result (``kalman_native.run``; channel i filters the column
    columns[i] of Y, default i), or None without a compiler."""
    x0, _ = _prior(t, Y, P0)
    if columns is not None:
        x0 = x0[columns]
    c = kalman_native.step_constants(*discretize_constant_acceleration(np.diff(t), 1.0))
    return kalman_native.run(mode, c, Y, R, q, x0, P0, columns)


# -- the reference: the recursions per sample in NumPy (the tests' independent path) ------
def _filter_reference(t, Y, R, q, P0):
    """Filtered states (N, k, 3) and their standard deviations (N, k, 3)."""
    x, P, _, _, _ = _forward(t, Y, R, q, P0)
    return x, _std(P)


def _log_likelihood_reference(t, Y, R, q, P0):
    """The innovations' log-likelihood (k,), the filter without its history: memory O(k)."""
    F, Q_unit = discretize_constant_acceleration(np.diff(t), 1.0)
    x, P = _prior(t, Y, P0)
    ll = np.zeros(Y.shape[1])
    for i in range(len(t)):
        if i > 0:
            x, P = _predict(x, P, F[i - 1], q, Q_unit[i - 1])
        x, P, e, S = _update(x, P, Y[i], R)
        if i >= 2:
            ll -= 0.5 * (np.log(2 * np.pi * S) + e * e / S)
    return ll


def _smoother_reference(t, Y, R, q, P0):
    """Smoothed states (N, k, 3) and their standard deviations (N, k, 3)."""
    x, P, x_pred, P_pred, F = _forward(t, Y, R, q, P0)
    # Backward pass: correct each filtered state by what the later samples taught.
    xs, Ps = x.copy(), P.copy()
    for i in range(len(t) - 2, -1, -1):
        # Smoother gain C = P F^T P_pred^-1, from Cᵀ = P_pred^-1 F P (both symmetric).
        C = np.linalg.solve(P_pred[i + 1], F[i] @ P[i]).transpose(0, 2, 1)
        xs[i] = x[i] + (C @ (xs[i + 1] - x_pred[i + 1])[..., None])[..., 0]
        Ps[i] = P[i] + C @ (Ps[i + 1] - P_pred[i + 1]) @ C.transpose(0, 2, 1)
    Ps = (Ps + Ps.transpose(0, 1, 3, 2)) / 2
    return xs, _std(Ps)


def _std(P):
    """Standard deviations (N, k, 3) from covariances (N, k, 3, 3)."""
    return np.sqrt(np.diagonal(P, axis1=2, axis2=3))


def _forward(t, Y, R, q, P0):
    """Kalman filter on (N, k) data: filtered and predicted states and covariances."""
    N, k = Y.shape
    F, Q_unit = discretize_constant_acceleration(np.diff(t), 1.0)
    x = np.empty((N, k, 3))
    P = np.empty((N, k, 3, 3))
    x_pred, P_pred = np.empty_like(x), np.empty_like(P)
    x_pred[0], P_pred[0] = _prior(t, Y, P0)
    for i in range(N):
        if i > 0:
            x_pred[i], P_pred[i] = _predict(x[i - 1], P[i - 1], F[i - 1], q, Q_unit[i - 1])
        x[i], P[i], _, _ = _update(x_pred[i], P_pred[i], Y[i], R)
    return x, P, x_pred, P_pred, F


def _prior(t, Y, P0):
    """From the first two samples: their position and slope, no acceleration."""
    k = Y.shape[1]
    return (np.stack([Y[0], (Y[1] - Y[0]) / (t[1] - t[0]), np.zeros(k)], -1),
            np.broadcast_to(P0, (k, 3, 3)).copy())


def _predict(x, P, F, q, Q_unit):
    """Time update of (k, 3) states and (k, 3, 3) covariances over one sample step."""
    return x @ F.T, F @ P @ F.T + q[:, None, None] * Q_unit


def _update(x_pred, P_pred, y, R):
    """Measurement update of the position y (k,), in Joseph form to keep P positive;
    also the innovations e (k,) and their variances S (k,)."""
    S = P_pred[:, 0, 0] + R
    K = P_pred[:, :, 0] / S[:, None]
    e = y - x_pred[:, 0]
    I_KH = np.eye(3) - K[:, :, None] * np.array([1.0, 0.0, 0.0])   # the position is measured
    P = I_KH @ P_pred @ I_KH.transpose(0, 2, 1) + R[:, None, None] * K[:, :, None] * K[:, None, :]
    return x_pred + K * e[:, None], (P + P.transpose(0, 2, 1)) / 2, e, S


def _estimate(t, x, std, squeeze, method) -> VelocityEstimate:
    """Pack (N, k, 3) states and standard deviations into a read-only result."""
    fields = [x[..., j] for j in range(3)] + [std[..., j] for j in range(3)]
    fields = [f[:, 0] if squeeze else f for f in fields]
    for f in (t, *fields):
        f.flags.writeable = False
    return VelocityEstimate(t, *fields, method=method)


def _check_data(t, y):
    """Check times (N,) and positions (N,) or (N, k); return t, (N, k) copy, squeeze."""
    t = np.array(t, dtype=float)
    Y = np.array(y, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise MeasurementError(f"t must be a 1-D array of at least 2 sample times, "
                               f"got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise MeasurementError(f"t[{i}] is not finite ({t[i]})")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise MeasurementError(f"t must be strictly increasing: t[{i}] = "
                               f"{float(t[i])!r} s follows t[{i - 1}] = "
                               f"{float(t[i - 1])!r} s")
    if Y.ndim not in (1, 2) or Y.shape[0] != len(t) or (Y.ndim == 2 and Y.shape[1] == 0):
        raise MeasurementError(f"y must have shape ({len(t)},) or ({len(t)}, k) to match "
                               f"t, got shape {Y.shape}")
    squeeze = Y.ndim == 1
    Y = Y.reshape(len(t), -1)
    if not np.all(np.isfinite(Y)):
        i, c = (int(v[0]) for v in np.nonzero(~np.isfinite(Y)))
        raise MeasurementError(f"y is not finite at sample {i} (t = {float(t[i])!r} "
                               f"s), channel {c}: {float(Y[i, c])}")
    return t, Y, squeeze


def _per_channel(name, value, k, allow_zero=False):
    """Broadcast a noise parameter to (k,) and check it is finite and positive."""
    try:
        v = np.broadcast_to(np.asarray(value, dtype=float), (k,))
    except ValueError:
        raise MeasurementError(f"{name} must be a scalar or one value per channel "
                               f"({k}), got shape {np.shape(value)}") from None
    if not np.all(np.isfinite(v)) or np.any(v < 0) or (not allow_zero and np.any(v == 0)):
        bound = "non-negative" if allow_zero else "positive"
        raise MeasurementError(f"{name} must be finite and {bound}, got {value!r}")
    return v


def _prepare(t, y, position_noise, jerk_psd, quantization, initial_std):
    """Validate every argument of the filter and smoother."""
    t, Y, squeeze = _check_data(t, y)
    k = Y.shape[1]
    R = measurement_variance(
        _per_channel("position_noise", position_noise, k),
        _per_channel("quantization", quantization, k, allow_zero=True))
    q = _per_channel("jerk_psd", jerk_psd, k)
    s0 = np.asarray(initial_std, dtype=float)
    if s0.shape != (3,) or not np.all(np.isfinite(s0)) or np.any(s0 <= 0):
        raise MeasurementError(f"initial_std must be three positive standard deviations "
                               f"(position, velocity, acceleration), got {initial_std!r}")
    return t, Y, squeeze, R, q, np.diag(s0**2)
