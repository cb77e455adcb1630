"""The lag between a model and a reference signal, from their cross-correlation.

``best_lag`` finds the shift tau (s) that maximizes the normalized correlation of the
detrended reference ref(t) with the detrended model(t - tau), on a grid of lags refined by
a parabola (validation, paper section V.C: the Kalman observer's lag). Costs are bounded for
long records: an exhaustive search over lags × samples up to LAG_BUDGET; beyond, a search
on a subset of the samples and a climb to the nearest maximum on all of them.
"""

from __future__ import annotations

import numpy as np

#: Lags × samples of the exhaustive search; a longer record searches on a subset first.
LAG_BUDGET = 1_000_000
#: Lags × samples interpolated at once (16 MB of float64).
LAG_BLOCK = 2_000_000


def best_lag(t: np.ndarray, ref: np.ndarray, t_model: np.ndarray, model: np.ndarray,
             max_lag: float, step: float = 1e-3) -> tuple[float, float]:
    """(tau [s], correlation) maximizing corr(ref(t), model(t - tau)) over |tau| <= max_lag.

    t (n,) s and ref (n,) the reference; t_model (M,) s increasing and model (M,) the
    model, linear in between. Only the samples at least max_lag from both ends count
    (all of them, and tau = 0, when fewer than 10 are). Every lag on the ``step`` grid is
    tried when lags × samples <= LAG_BUDGET; beyond, every lag on every s-th sample (within
    the budget) and the model thinned to the lag step, then the exact correlation climbs
    from that maximum to the nearest local maximum on all samples: the exhaustive search's
    lag whenever the correlation has one maximum near its peak. A parabola through the three grid lags around the maximum
    refines tau between them."""
    use = (t >= t[0] + max_lag) & (t <= t[-1] - max_lag)
    if use.sum() < 10:
        use = np.ones_like(t, bool)
        max_lag = 0.0
    tu, ru = t[use], ref[use]
    taus = np.arange(-max_lag, max_lag + step / 2, step) if max_lag > 0 else np.zeros(1)
    if len(taus) * len(tu) <= LAG_BUDGET:
        c = correlations(tu, ru, t_model, model, taus)
    else:
        every = -(-len(taus) * len(tu) // LAG_BUDGET)
        # The model too on a grid no finer than the lags (a table small enough to cache).
        stride = max(1, int(step * (len(t_model) - 1) / (t_model[-1] - t_model[0])))
        keep = np.unique(np.r_[np.arange(0, len(t_model), stride), len(t_model) - 1])
        k = int(np.argmax(correlations(tu[::every], ru[::every], t_model[keep],
                                       model[keep], taus)))
        c = np.full(len(taus), -np.inf)
        done = np.zeros(len(taus), bool)
        while True:      # climb on all samples, a few lags at a time
            near = np.arange(max(0, k - 4), min(len(taus), k + 5))
            todo = near[~done[near]]
            if todo.size:
                c[todo], done[todo] = correlations(tu, ru, t_model, model, taus[todo]), True
            best = int(near[np.argmax(c[near])])
            if best == k:
                break
            k = best
    k = int(np.argmax(c))
    tau = float(taus[k])
    if 0 < k < len(taus) - 1:   # parabolic refinement between grid lags
        a, b, cc = c[k - 1], c[k], c[k + 1]
        den2 = a - 2 * b + cc
        if den2 < 0:
            tau += 0.5 * step * (a - cc) / den2
    return tau, float(c[k])


def correlations(tu, ref, t_model, model, taus) -> np.ndarray:
    """Normalized correlations (lags,) of ref (n,) at the times tu (n,) s with
    model(tu - tau) for each tau of taus (lags,) s, both detrended by their least-squares
    line over tu; 0 where a detrended signal is zero. A block of lags at a time."""
    # Sums by einsum, not BLAS: OpenBLAS would wake threads that then compete with the
    # rest of the run on a busy machine.
    tc = tu - tu.mean()
    tt = float(np.einsum("i,i->", tc, tc))

    def detrend(y):      # y (..., n): minus its least-squares line in tc (orthogonal to 1)
        y = y - y.mean(axis=-1, keepdims=True)
        return y - (np.einsum("...i,i->...", y, tc) / tt)[..., None] * tc if tt > 0 else y

    r = detrend(np.asarray(ref, float))
    r_norm = np.sqrt(np.einsum("i,i->", r, r))
    out = np.empty(len(taus))
    block = max(1, LAG_BLOCK // len(tu))
    for i in range(0, len(taus), block):
        Md = detrend(np.interp(tu[None, :] - taus[i:i + block, None], t_model, model))
        num = np.einsum("ij,j->i", Md, r)
        den = np.sqrt(np.einsum("ij,ij->i", Md, Md)) * r_norm
        out[i:i + block] = np.where(den > 0, num / np.where(den > 0, den, 1), 0.0)
    return out

