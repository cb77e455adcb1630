"""Velocity estimation: Kalman filter, RTS smoother and finite differences.

The reference signal is the paper's (section V): a cylinder position following the
6 s sinusoid of the valve inputs, sampled every 57 ms, with 0.5 mm sensor noise and
0.1 mm quantization.
"""

import numpy as np
import pytest
from scipy.linalg import expm

from redyn.errors import MeasurementError
from redyn.identification.estimate import (
    VelocityEstimate,
    discretize_constant_acceleration,
    finite_difference_velocity,
    kalman_filter,
    measurement_variance,
    rts_smoother,
)

W = np.pi / 3                  # rad/s, period 6 s
NOISE, STEP = 0.5e-3, 1e-4     # m


def position(t):
    return 1.3 + 0.15 * np.sin(W * t)


def velocity(t):
    return 0.15 * W * np.cos(W * t)


@pytest.fixture(scope="module")
def run():
    """30 s of noisy, quantized samples every 57 ms (seeded)."""
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 30.0, 0.057)
    y = np.round((position(t) + rng.normal(0.0, NOISE, t.size)) / STEP) * STEP
    return t, y


def estimates(t, y):
    kw = dict(position_noise=NOISE, quantization=STEP)
    return kalman_filter(t, y, **kw), rts_smoother(t, y, **kw)


def whole_periods(t):
    """Four whole periods after the start-up transient, for unbiased statistics."""
    return (t >= 3.0) & (t < 27.0)


def rms(e):
    return float(np.sqrt(np.mean(e**2)))


def test_smoother_beats_filter_and_both_beat_finite_differences(run):
    t, y = run
    kf, rts = estimates(t, y)
    s = whole_periods(t)
    err_kf = rms(kf.velocity[s] - velocity(t[s]))
    err_rts = rms(rts.velocity[s] - velocity(t[s]))
    err_fd = rms(finite_difference_velocity(t, y)[s] - velocity(t[s]))
    err_back = rms((np.diff(y) / np.diff(t))[s[1:]] - velocity(t[1:][s[1:]]))
    assert err_rts < err_kf
    assert err_rts < err_fd / 3
    # A causal constant-acceleration filter overshoots a sinusoid's velocity by about
    # 2 (w / bandwidth)², so against the non-causal central differences it only wins
    # by ~30 %; against the causal backward differences it wins by a factor ~3.
    assert err_kf < 0.8 * err_fd
    assert err_kf < err_back / 2


def test_filter_is_causal_and_smoother_is_not(run):
    t, y = run
    k = 200
    changed = y.copy()
    changed[k:] += 0.01
    kf, rts = estimates(t, y)
    kf2, rts2 = estimates(t, changed)
    for name in ("position", "velocity", "acceleration", "velocity_std"):
        np.testing.assert_array_equal(getattr(kf, name)[:k], getattr(kf2, name)[:k])
    assert not np.array_equal(kf.velocity[k:], kf2.velocity[k:])
    assert not np.array_equal(rts.velocity[:k], rts2.velocity[:k])


def test_filter_lags_and_smoother_does_not(run):
    t, y = run
    kf, rts = estimates(t, y)
    s = whole_periods(t)
    delays = np.arange(-0.057, 0.0575, 0.001)     # s, within one sample either way

    def lag(v):
        # Delay of the estimate behind the true velocity, at the cross-correlation peak.
        corr = [np.dot(v[s], velocity(t[s] - tau)) for tau in delays]
        return delays[int(np.argmax(corr))]

    assert lag(kf.velocity) >= lag(rts.velocity)
    assert lag(kf.velocity) >= 0.003
    assert abs(lag(rts.velocity)) <= 0.001


def test_standard_deviations_are_consistent_with_the_errors(run):
    t, y = run
    kf, rts = estimates(t, y)
    s = whole_periods(t)
    for est in (kf, rts):
        assert np.all(est.position_std > 0) and np.all(est.velocity_std > 0)
        # The white-jerk prior is broader than this smooth signal needs: conservative.
        assert rms(est.position[s] - position(t[s])) < 1.2 * np.mean(est.position_std[s])
        assert rms(est.velocity[s] - velocity(t[s])) < 1.5 * np.mean(est.velocity_std[s])
    assert np.all(rts.velocity_std <= kf.velocity_std * (1 + 1e-9))


def test_shapes_single_and_two_channels(run):
    t, y = run
    y2 = np.column_stack([y, 2.0 - y])
    for estimator in (kalman_filter, rts_smoother):
        one = estimator(t, y, NOISE, quantization=STEP)
        two = estimator(t, y2, NOISE, quantization=STEP)
        assert isinstance(one, VelocityEstimate)
        assert one.method == estimator.__name__
        assert one.t.shape == (t.size,)
        for name in ("position", "velocity", "acceleration",
                     "position_std", "velocity_std", "acceleration_std"):
            assert getattr(one, name).shape == (t.size,)
            assert getattr(two, name).shape == (t.size, 2)
        # Channels are independent: the mirrored channel has the mirrored estimate.
        np.testing.assert_allclose(two.velocity[:, 0], one.velocity, rtol=0, atol=1e-12)
        np.testing.assert_allclose(two.velocity[:, 1], -one.velocity, rtol=0, atol=1e-12)
        with pytest.raises(ValueError):
            one.velocity[0] = 0.0                  # results are read-only
    assert finite_difference_velocity(t, y).shape == (t.size,)
    assert finite_difference_velocity(t, y2).shape == (t.size, 2)


def test_per_channel_noise_parameters(run):
    t, y = run
    y2 = np.column_stack([y, y])
    two = kalman_filter(t, y2, position_noise=[NOISE, 2 * NOISE], jerk_psd=[3e-3, 1e-2])
    other = kalman_filter(t, y, position_noise=2 * NOISE, jerk_psd=1e-2)
    np.testing.assert_allclose(two.velocity[:, 1], other.velocity, rtol=0, atol=1e-12)


def test_variable_sample_period():
    # Jittered sampling: the exact discretization per interval keeps the estimate good.
    rng = np.random.default_rng(2)
    t = np.cumsum(rng.uniform(0.04, 0.075, 500))
    y = position(t) + rng.normal(0.0, NOISE, t.size)
    rts = rts_smoother(t, y, NOISE)
    s = (t > t[0] + 2) & (t < t[-1] - 2)
    assert rms(rts.velocity[s] - velocity(t[s])) < 2e-3


def test_noise_free_polynomial_is_tracked_exactly():
    # The model's own motion, a parabola, is estimated without error once converged.
    t = np.linspace(0.0, 5.0, 88)
    y = 0.5 + 0.1 * t - 0.02 * t**2
    rts = rts_smoother(t, y, position_noise=1e-6, jerk_psd=1e-6)
    np.testing.assert_allclose(rts.velocity, 0.1 - 0.04 * t, atol=1e-6)
    np.testing.assert_allclose(rts.acceleration, -0.04, atol=1e-5)
    np.testing.assert_allclose(finite_difference_velocity(t, y), 0.1 - 0.04 * t, atol=1e-12)


@pytest.mark.parametrize("T", [0.057, 0.001, 0.5, 2.0])
@pytest.mark.parametrize("q", [1.0, 3e-3])
def test_exact_discretization_matches_matrix_exponential(T, q):
    # Van Loan: expm([[-A, G q Gᵀ], [0, Aᵀ]] T) = [[., F⁻¹ Q], [0, Fᵀ]].
    A = np.diag([1.0, 1.0], k=1)
    GqG = np.zeros((3, 3))
    GqG[2, 2] = q
    M = expm(np.block([[-A, GqG], [np.zeros((3, 3)), A.T]]) * T)
    F_ref = M[3:, 3:].T
    Q_ref = F_ref @ M[:3, 3:]
    F, Q = discretize_constant_acceleration(T, q)
    np.testing.assert_allclose(F, expm(A * T), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(F, F_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Q, Q_ref, rtol=1e-9, atol=1e-18 * q)


def test_discretization_is_vectorized_over_periods():
    T = np.array([0.05, 0.06, 0.07])
    F, Q = discretize_constant_acceleration(T, 2.0)
    assert F.shape == Q.shape == (3, 3, 3)
    for i, Ti in enumerate(T):
        Fi, Qi = discretize_constant_acceleration(Ti, 2.0)
        np.testing.assert_array_equal(F[i], Fi)
        np.testing.assert_array_equal(Q[i], Qi)


def test_measurement_variance_adds_quantization():
    assert measurement_variance(1e-3, 0.0) == pytest.approx(1e-6)
    assert measurement_variance(1e-3, 1e-3) == pytest.approx(1e-6 + 1e-6 / 12)


@pytest.mark.parametrize("estimator", [kalman_filter, rts_smoother,
                                       finite_difference_velocity])
def test_bad_data_is_rejected(estimator):
    t = np.arange(10) * 0.057
    y = np.ones(10)
    cases = [
        (t, np.r_[y[:4], np.nan, y[5:]], r"not finite at sample 4"),
        (np.r_[t[:3], np.inf, t[4:]], y, r"t\[3\] is not finite"),
        (t, y[:-1], r"shape \(10,\) or \(10, k\).*\(9,\)"),
        (t, np.ones((10, 2, 1)), r"shape"),
        (t.reshape(2, 5), y, r"1-D"),
        (np.r_[t[:5], t[4], t[6:]], y, r"strictly increasing: t\[5\] = 0.228 s follows "
                                       r"t\[4\] = 0.228 s"),
        (t[::-1], y, r"strictly increasing"),
        (t[:1], y[:1], r"at least 2"),
    ]
    for tt, yy, message in cases:
        with pytest.raises(MeasurementError, match=message):
            estimator(tt, yy)


@pytest.mark.parametrize("estimator", [kalman_filter, rts_smoother])
@pytest.mark.parametrize("kwargs, message", [
    (dict(position_noise=0.0), "position_noise must be finite and positive"),
    (dict(position_noise=-1e-3), "position_noise must be finite and positive"),
    (dict(jerk_psd=0.0), "jerk_psd must be finite and positive"),
    (dict(jerk_psd=np.nan), "jerk_psd must be finite and positive"),
    (dict(quantization=-1e-4), "quantization must be finite and non-negative"),
    (dict(position_noise=[1e-3, 1e-3, 1e-3]), r"one value per channel \(2\)"),
    (dict(initial_std=(1.0, 0.0, 1.0)), "initial_std must be three positive"),
])
def test_bad_noise_parameters_are_rejected(estimator, kwargs, message):
    t = np.arange(10) * 0.057
    with pytest.raises(MeasurementError, match=message):
        estimator(t, np.ones((10, 2)), **kwargs)
    assert issubclass(MeasurementError, ValueError)
