"""The fast paths for long records (issue 10, point 6) against their reference paths.

Each fast path has a slower one that states the formula directly: the compiled Kalman
loop against the per-sample NumPy recursions (and both against an extended-precision run),
the lag's subset search against the exhaustive one, the plain-number reader against the
cell-by-cell one, the likelihood grid search against the full grid, block means against
every sample. Short records, seconds; the timings are in benchmarks/bench_large_record.py.
"""

import threading

import numpy as np
import pytest

from redyn.errors import MeasurementError
from redyn.identification import estimate, kalman_native, lag
from redyn.identification.blocks import Blocks
from redyn.identification.estimate import (
    DEFAULT_INITIAL_STD,
    innovation_log_likelihood,
    innovation_log_likelihoods,
    kalman_filter,
    rts_smoother,
)
from redyn.identification.measurements import table_knots
from redyn.identification.validate import tune_jerk_psd
from redyn.io import measurement as measurement_io

needs_compiler = pytest.mark.skipif(not kalman_native.available(), reason="no C compiler")


def record(n=3000, T=6e-5, seed=0, jitter=0.0):
    """n samples every T s (times jittered by ±jitter·T) of two noisy, quantized cylinder
    positions (m): a 6 s sinusoid and a faster one."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * T + rng.uniform(-jitter, jitter, n) * T
    y = np.column_stack([1.3 + 0.15 * np.sin(np.pi * t / 3), 0.9 + 0.05 * np.sin(40 * t)])
    y = np.round((y + rng.normal(0, 5e-4, y.shape)) / 1e-4) * 1e-4
    return t, y


def prepared(t, y, jerk=(3e-3, 1e-6)):
    t, Y, _, R, q, P0 = estimate._prepare(t, y, 5e-4, jerk, 1e-4, DEFAULT_INITIAL_STD)
    return t, Y, R, q, P0


def scaled_error(a, b):
    """max |a - b| per state, relative to the largest |b| of that state: (k, 3)."""
    return np.max(np.abs(a - b), axis=0) / np.max(np.abs(b), axis=0)


# -- the Kalman filter, likelihood and smoother ---------------------------------------------
def test_step_constants_are_the_discretization_bit_for_bit():
    T = np.diff(record(500, jitter=0.4)[0])
    F, Q = estimate.discretize_constant_acceleration(T, 1.0)
    c = kalman_native.step_constants(F, Q)
    for j, entry in enumerate((F[:, 0, 1], F[:, 0, 2], Q[:, 1, 1], Q[:, 0, 2], Q[:, 0, 1],
                               Q[:, 0, 0])):
        np.testing.assert_array_equal(c[:, j], entry)
    np.testing.assert_array_equal(c[:, 1], Q[:, 1, 2])
    np.testing.assert_array_equal(c[:, 0], Q[:, 2, 2])
    np.testing.assert_array_equal(c[:, 0], F[:, 1, 2])


@needs_compiler
@pytest.mark.parametrize("T, jitter", [(6e-5, 0.0), (0.057, 0.0), (1e-3, 0.3)])
def test_compiled_filter_equals_the_reference(T, jitter):
    t, Y, R, q, P0 = prepared(*record(2000, T, jitter=jitter))
    x, std = estimate._native_or("filter", t, Y, R, q, P0)
    x_ref, std_ref = estimate._filter_reference(t, Y, R, q, P0)
    assert scaled_error(x, x_ref).max() < 1e-12
    assert np.max(np.abs(std / std_ref - 1)) < 1e-12
    ll = estimate._native_or("likelihood", t, Y, R, q, P0)
    ll_ref = estimate._log_likelihood_reference(t, Y, R, q, P0)
    np.testing.assert_allclose(ll, ll_ref, rtol=1e-12)


@needs_compiler
@pytest.mark.parametrize("T, jitter", [(6e-5, 0.0), (0.057, 0.0), (1e-3, 0.3)])
def test_compiled_smoother_equals_the_reference(T, jitter):
    t, Y, R, q, P0 = prepared(*record(2000, T, jitter=jitter))
    x, std = estimate._native_or("smoother", t, Y, R, q, P0)
    x_ref, std_ref = estimate._smoother_reference(t, Y, R, q, P0)
    # The RTS covariance recursion loses digits at high rates (see the next test): the
    # two paths agree to what the reference itself carries.
    assert scaled_error(x, x_ref).max() < 1e-9
    assert np.max(np.abs(std / std_ref - 1)) < 1e-6


def _smoother_long_double(t, Y, R, q, P0):
    """The RTS smoother of one channel in extended precision (np.longdouble), with its own
    Gaussian elimination: the accuracy yardstick of both double-precision paths."""
    L = np.longdouble
    F, Q = estimate.discretize_constant_acceleration(np.diff(t), 1.0)
    F, Q, y, R, q = F.astype(L), Q.astype(L), Y[:, 0].astype(L), L(R[0]), L(q[0])
    n = len(t)
    x, P = np.zeros((n, 3), L), np.zeros((n, 3, 3), L)
    xp, Pp = np.zeros((n, 3), L), np.zeros((n, 3, 3), L)
    xp[0], Pp[0] = estimate._prior(t, Y[:, :1], P0)[0][0].astype(L), P0.astype(L)
    H = np.array([1, 0, 0], L)
    for i in range(n):
        if i:
            xp[i], Pp[i] = F[i - 1] @ x[i - 1], F[i - 1] @ P[i - 1] @ F[i - 1].T + q * Q[i - 1]
        K = Pp[i][:, 0] / (Pp[i][0, 0] + R)
        IK = np.eye(3, dtype=L) - np.outer(K, H)
        Pn = IK @ Pp[i] @ IK.T + R * np.outer(K, K)
        P[i], x[i] = (Pn + Pn.T) / 2, xp[i] + K * (y[i] - xp[i][0])
    xs, Ps = x.copy(), P.copy()
    for i in range(n - 2, -1, -1):
        A, B = Pp[i + 1].copy(), F[i] @ P[i]
        for k in range(3):                       # elimination with partial pivoting
            p = k + int(np.argmax(np.abs(A[k:, k])))
            A[[k, p]], B[[k, p]] = A[[p, k]], B[[p, k]]
            for r in range(k + 1, 3):
                m = A[r, k] / A[k, k]
                A[r], B[r] = A[r] - m * A[k], B[r] - m * B[k]
        X = np.zeros((3, 3), L)
        for r in range(2, -1, -1):
            X[r] = (B[r] - A[r, r + 1:] @ X[r + 1:]) / A[r, r]
        C = X.T
        xs[i] = x[i] + C @ (xs[i + 1] - xp[i + 1])
        Ps[i] = P[i] + C @ (Ps[i + 1] - Pp[i + 1]) @ C.T
    return xs, np.sqrt(np.diagonal(Ps, axis1=1, axis2=2))


@needs_compiler
def test_compiled_smoother_is_as_accurate_as_the_reference():
    """Against extended precision at 16.7 kHz, the compiled smoother is no further off
    than the reference: their difference is the reference's own rounding."""
    t, Y, R, q, P0 = prepared(*record(1500), jerk=(1e-6, 1e-6))
    x_ld, s_ld = _smoother_long_double(t, Y[:, :1], R[:1], q[:1], P0)
    x, s = estimate._native_or("smoother", t, Y[:, :1], R[:1], q[:1], P0)
    x_ref, s_ref = estimate._smoother_reference(t, Y[:, :1], R[:1], q[:1], P0)
    for est, ref, truth in ((x[:, 0], x_ref[:, 0], x_ld), (s[:, 0], s_ref[:, 0], s_ld)):
        err = np.max(np.abs(est - truth), axis=0) / np.max(np.abs(truth), axis=0)
        err_ref = np.max(np.abs(ref - truth), axis=0) / np.max(np.abs(truth), axis=0)
        assert np.all(err <= 3 * err_ref + 1e-13)
        assert err.max() < 1e-5


def test_without_a_compiler_the_reference_runs(monkeypatch):
    t, y = record(300)
    fast = kalman_filter(t, y), rts_smoother(t, y), innovation_log_likelihood(t, y)
    monkeypatch.setattr(kalman_native, "_entry", lambda: None)
    slow = kalman_filter(t, y), rts_smoother(t, y), innovation_log_likelihood(t, y)
    T, Y, _, R, q, P0 = estimate._prepare(t, y, estimate.FILTER_POSITION_NOISE,
                                          estimate.DEFAULT_JERK_PSD,
                                          estimate.FILTER_QUANTIZATION, DEFAULT_INITIAL_STD)
    x_ref, s_ref = estimate._smoother_reference(T, Y, R, q, P0)
    np.testing.assert_array_equal(slow[1].velocity, x_ref[..., 1])
    np.testing.assert_array_equal(slow[1].velocity_std, s_ref[..., 1])
    np.testing.assert_allclose(fast[0].velocity, slow[0].velocity, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast[2], slow[2], rtol=1e-12)


@needs_compiler
def test_compiled_loop_is_thread_safe():
    t, y = record(4000)
    serial = rts_smoother(t, y).velocity
    out = [None] * 4

    def work(i):
        out[i] = rts_smoother(t, y).velocity

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for o in out:
        np.testing.assert_array_equal(o, serial)


def test_likelihood_grid_equals_one_channel_per_density():
    t, y = record(1500)
    grid = np.array([1e-8, 1e-5, 3e-3])
    ll = innovation_log_likelihoods(t, y, [5e-4, 6e-4], grid, 1e-4)
    tiled = innovation_log_likelihood(t, np.tile(y, (1, 3)), np.tile([5e-4, 6e-4], 3),
                                      np.repeat(grid, 2), 1e-4)
    np.testing.assert_allclose(ll, tiled.reshape(3, 2), rtol=1e-13)
    with pytest.raises(MeasurementError, match="jerk_psd"):
        innovation_log_likelihoods(t, y, 5e-4, [1e-3, -1.0])


@pytest.mark.parametrize("T", [6e-5, 0.057])
def test_tuned_density_is_the_full_grids_maximum(T):
    t, y = record(3000 if T < 1e-3 else 300, T)
    grid = np.logspace(-10, -1, 37)
    full = grid[np.argmax(innovation_log_likelihoods(t, y, 5e-4, grid, 1e-4), axis=0)]
    np.testing.assert_array_equal(tune_jerk_psd(t, y, 5e-4, 1e-4, grid), full)


# -- the lag ---------------------------------------------------------------------------------
def _detrended_correlation(t, ref, model_t):
    """corr of ref and the model samples, each minus its np.polyfit line (independent)."""
    a = ref - np.polyval(np.polyfit(t, ref, 1), t)
    b = model_t - np.polyval(np.polyfit(t, model_t, 1), t)
    return float(a @ b / np.sqrt((a @ a) * (b @ b)))


def test_correlations_against_polyfit():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 4, 400)
    ref = np.sin(2 * t) + 0.3 * t + 0.01 * rng.normal(size=t.size)
    tm = np.linspace(-1, 5, 3001)
    model = np.sin(2 * (tm - 0.05)) + 0.1
    taus = np.array([-0.1, 0.0, 0.05, 0.2])
    got = lag.correlations(t, ref, tm, model, taus)
    want = [_detrended_correlation(t, ref, np.interp(t - tau, tm, model)) for tau in taus]
    np.testing.assert_allclose(got, want, rtol=1e-12)


@pytest.mark.parametrize("signal", ["sine", "noisy", "ringing"])
def test_lag_on_a_subset_equals_the_exhaustive_search(monkeypatch, signal):
    rng = np.random.default_rng(4)
    t = np.arange(0, 9.5, 6e-4)
    tm = np.arange(-1, 10.5, 3e-4)
    shift = 0.0273
    model = np.sin(np.pi * (tm - shift) / 3)
    if signal == "ringing":
        model = model + 0.02 * np.sin(2 * np.pi * 40 * tm)
    ref = np.sin(np.pi * t / 3) + (0.05 * rng.normal(size=t.size) if signal != "sine" else 0)
    monkeypatch.setattr(lag, "LAG_BUDGET", 10**12)
    exhaustive = lag.best_lag(t, ref, tm, model, 0.5)
    monkeypatch.setattr(lag, "LAG_BUDGET", 200_000)
    fast = lag.best_lag(t, ref, tm, model, 0.5)
    assert fast == pytest.approx(exhaustive, rel=1e-12, abs=1e-15)
    assert exhaustive[0] == pytest.approx(-shift, abs=5e-3)


# -- the measured inputs -----------------------------------------------------------------------
def test_input_knots_reproduce_every_sample():
    t = np.arange(0, 12, 6e-5)
    u = -(0.5 * np.sin(np.pi * t / 3) + 3.8)
    keep = table_knots(t, u, 1e-6)
    assert keep[0] == 0 and keep[-1] == len(t) - 1 and len(keep) < len(t) / 20
    assert np.max(np.abs(np.interp(t, t[keep], u[keep]) - u)) <= 1e-6
    stairs = np.repeat(np.random.default_rng(5).normal(size=20), 50)
    tt = np.arange(stairs.size, dtype=float)
    keep = table_knots(tt, stairs, 1e-6)
    np.testing.assert_array_equal(np.interp(tt, tt[keep], stairs[keep]), stairs)
    noisy = np.random.default_rng(6).normal(size=500)
    assert len(table_knots(np.arange(500.0), noisy, 1e-6)) == 500
    coarse = np.arange(0, 12, 0.057)                   # the paper's record: every sample
    assert len(table_knots(coarse, np.sin(np.pi * coarse / 3), 1e-6)) == coarse.size


# -- reading -------------------------------------------------------------------------------------
def _slow(monkeypatch):
    monkeypatch.setattr(measurement_io, "_parse_plain", lambda rows, n: None)


def test_plain_reader_equals_the_cell_by_cell_reader(tmp_path, monkeypatch):
    rng = np.random.default_rng(7)
    n = 400
    cells = rng.normal(size=(n, 4)) * 10.0 ** rng.integers(-300, 300, (n, 4))
    formats = [lambda v: repr(float(v)), lambda v: f"{v:.17e}", lambda v: f"  {v:+.6E}\t",
               lambda v: f"{v:.3f}", lambda v: f"{v:g}"]
    lines = ["# a: b", "t [ms], u_a [mV], d_a [mm], p_cap_a [bar], p_rod_a [MPa]"]
    for i in range(n):
        row = [f"{i}." if i % 3 else f"+{i}"]
        row += [formats[(i + j) % len(formats)](v) for j, v in enumerate(cells[i])]
        lines.append(", ".join(row))
    lines += ["", ""]
    (tmp_path / "m.csv").write_text("\n".join(lines))
    fast = measurement_io.read_measurement(tmp_path / "m.csv")
    _slow(monkeypatch)
    slow = measurement_io.read_measurement(tmp_path / "m.csv")
    for name in ("t", "u", "d", "p_cap", "p_rod"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
    assert fast.metadata == slow.metadata


@pytest.mark.parametrize("bad", ["1_0", "١٢", "１", "1e309", "nan", "", "1e", "0x10",
                                 "1 2", "--1", "1,"])
def test_plain_reader_leaves_every_defect_to_the_located_reader(tmp_path, monkeypatch, bad):
    lines = ["t [s], u_a [V], d_a [m]"] + [f"{i}, 0.5, 1.0" for i in range(12)]
    lines[7] = f"6, {bad}, 1.0"
    (tmp_path / "m.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(MeasurementError) as fast:
        measurement_io.read_measurement(tmp_path / "m.csv")
    _slow(monkeypatch)
    with pytest.raises(MeasurementError) as slow:
        measurement_io.read_measurement(tmp_path / "m.csv")
    assert str(fast.value) == str(slow.value) and "line 8" in str(fast.value)


def test_plain_reader_leaves_blank_rows_to_the_located_reader(tmp_path):
    lines = ["t [s], u_a [V], d_a [m]"] + [f"{i}, 0.5, 1.0" for i in range(12)]
    lines.insert(6, "  \t")
    (tmp_path / "m.csv").write_text("\n".join(lines))
    with pytest.raises(MeasurementError, match="line 7: blank line inside the data"):
        measurement_io.read_measurement(tmp_path / "m.csv")


# -- block means ---------------------------------------------------------------------------------
def test_blocks_of_a_record():
    assert Blocks.of(np.arange(2000) * 0.057) is None           # short: every sample
    b = Blocks.of(np.arange(200_001) * 6e-5)
    assert b.size == 101 and b.counts.sum() == 200_001 and len(b.t) == 1981
    b = Blocks.of(np.arange(200_001) * 1e-3)                    # 200 s at 1 kHz
    assert b.size == 10                                         # at most 10 ms a block
    assert Blocks.of(np.arange(5000) * 1e-3, max_samples=None) is None


def test_block_means_against_a_loop():
    rng = np.random.default_rng(8)
    t = np.cumsum(rng.uniform(0.5, 1.5, 1003)) * 1e-4
    b = Blocks.of(t, max_samples=100)
    y = rng.normal(size=(2, t.size))
    loop = np.array([[row[s:s + c].mean() for s, c in zip(b.starts, b.counts)] for row in y])
    np.testing.assert_allclose(b.means(y), loop, rtol=1e-13)
    np.testing.assert_allclose(b.t, [t[s:s + c].mean() for s, c in zip(b.starts, b.counts)],
                               rtol=1e-14)
    # The model's means from its values at the block times: exact for a quadratic; for a
    # sinusoid to O(h⁴) on even samples and blocks (h the block length), O(h³) where not
    quad = lambda s: 3 - 2 * s + 40 * s**2
    np.testing.assert_allclose(b.model_means(quad(b.t)), b.means(quad(t)), rtol=1e-12)
    w = 2 * np.pi * 10
    for times, even in ((t, False), (np.arange(1003) * 1e-4, False),
                        (np.arange(1100) * 1e-4, True)):
        b = Blocks.of(times, max_samples=100)
        mean_sin = b.means(np.sin(w * times))
        plain = np.abs(np.sin(w * b.t) - mean_sin)
        corrected = np.abs(b.model_means(np.sin(w * b.t)) - mean_sin)
        assert np.all(corrected < plain.max() / 20)
        if even:
            assert corrected.max() < (w * b.size * 1e-4) ** 4 / 20


# -- identification on block means ----------------------------------------------------------------
FIT = ["lift.dead_volume_rod", "lift.coulomb_friction", "horizontal.dead_volume_rod"]


def spool():
    """The fitted model with the rig's valve spool: the rig's structure, so that what
    the fit leaves is noise."""
    from redyn.identification.synth import DEFAULT_SPOOL
    from redyn.plant.system import SystemOptions
    return SystemOptions(spool=DEFAULT_SPOOL)


@pytest.fixture(scope="module")
def dense(forging, shared_cache):
    """3 s of the paper's experiment sampled every 2 ms (1501 rows), seed 1."""
    from redyn.identification.synth import synthesize
    return synthesize(forging, sample_period=2e-3, duration=3.0)[0]


def test_block_residuals_are_the_samples_residuals_averaged(forging, dense):
    """At the same parameters, each block residual is √n times the mean of its samples'
    residuals (to the block mean's O(h⁴) and the integration tolerance), and so is each
    row of the Jacobian."""
    from redyn.identification.sensitivities import Problem
    full = Problem(forging, dense, FIT, options=spool(), max_fit_samples=None)
    blocked = Problem(forging, dense, FIT, options=spool(), max_fit_samples=300)
    assert full.blocks is None and blocked.blocks.size == 5 and len(blocked.blocks.t) == 301
    x = np.concatenate([full.p_base[full.index] / full.scales, np.full(full.n_nuisance, 0.3)])
    r_f, J_f = full.evaluate(x)
    r_b, J_b = blocked.evaluate(x)
    b, w = blocked.blocks, full.weights[:, None]
    n = len(full.channels)
    # Residuals in units of each block mean's noise, σ/√n (the worst at the valve step):
    want = b.means(r_f.reshape(n, -1) / w) * w * np.sqrt(b.counts)
    assert np.max(np.abs(r_b.reshape(n, -1) - want)) < 0.1
    assert np.sqrt(np.mean((r_b.reshape(n, -1) - want) ** 2)) < 0.01
    want_J = b.means(J_f.T.reshape(-1, n, len(dense.t)) / w) * w * np.sqrt(b.counts)
    got_J = J_b.T.reshape(-1, n, len(b.t))
    scale = np.max(np.abs(want_J), axis=(1, 2), keepdims=True)
    assert np.max(np.abs(got_J - want_J) / scale) < 1e-2
    assert blocked.n_residuals == n * 301


def test_identify_on_block_means_is_statistically_every_samples(forging, dense):
    """The fit on 10 ms block means, of the model with the rig's structure (its spool):
    the same estimates within a fraction of their standard error, and standard errors
    within a few percent of the fit on every sample."""
    from redyn.identification.identify import identify
    kw = {"fit": FIT, "starts": 1, "options": spool()}
    every = identify(forging, dense, max_fit_samples=None, **kw)
    blocks = identify(forging, dense, max_fit_samples=300, **kw)
    assert (every.block_size, blocks.block_size) == (1, 5)
    assert every.n_residuals == 6 * 1501 and blocks.n_residuals == 6 * 301
    assert np.all(np.abs(blocks.values - every.values) < 0.3 * every.std_errors)
    np.testing.assert_allclose(blocks.std_errors, every.std_errors, rtol=0.05)
    assert blocks.chi2_per_dof == pytest.approx(every.chi2_per_dof, rel=0.1)


def test_reduced_problem_takes_the_same_steps(forging, dense):
    """The optimizer on the QR-reduced residuals (n + 1 rows) against the full ones."""
    from scipy.optimize import least_squares

    from redyn.identification.sensitivities import Problem
    prob = Problem(forging, dense, FIT, options=spool(), max_fit_samples=300)
    x0 = np.concatenate([prob.p_base[prob.index] / prob.scales * 1.2,
                         np.full(prob.n_nuisance, 0.5)])
    r, J = prob.evaluate(x0)
    rr, JJ = prob.reduced(x0)
    assert rr.shape == (prob.n + 1,) and JJ.shape == (prob.n + 1, prob.n)
    assert rr @ rr == pytest.approx(r @ r, rel=1e-12)
    np.testing.assert_allclose(JJ.T @ JJ, J.T @ J, rtol=1e-9, atol=1e-12 * np.abs(J.T @ J).max())
    np.testing.assert_allclose(JJ.T @ rr, J.T @ r, rtol=1e-8, atol=1e-10 * np.abs(J.T @ r).max())
    bounds = (np.r_[x0[:3] * 0.5, np.full(prob.n_nuisance, -50)],
              np.r_[x0[:3] * 2.0, np.full(prob.n_nuisance, 50)])
    kw = {"bounds": bounds, "method": "trf", "x_scale": 1.0, "max_nfev": 6, "xtol": 1e-8,
          "ftol": 1e-10, "gtol": 1e-10}
    full = least_squares(prob.residuals, x0, jac=lambda x: prob.evaluate(x)[1], **kw)
    reduced = least_squares(lambda x: prob.reduced(x)[0], x0, jac=lambda x: prob.reduced(x)[1],
                            **kw)
    assert reduced.nfev == full.nfev
    np.testing.assert_allclose(reduced.x, full.x, rtol=1e-7)
    assert reduced.cost == pytest.approx(full.cost, rel=1e-9)
