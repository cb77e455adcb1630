"""Figures of a sweep (Matplotlib, no display): the response envelope over time, a heat
map of a metric over a 2-D grid, histograms of the metrics."""

from __future__ import annotations

import numpy as np

from redyn.plots import plt

BAND = (5.0, 95.0)          # percentiles of the confidence band


def envelope_figure(result, title: str = ""):
    """Per cylinder: the runs' median position, the 5–95 % band and the min–max envelope
    over time, with the reference; needs the series (``sweep(..., series=True)``)."""
    if result.d is None:
        raise ValueError("the envelope needs the runs' series: sweep(..., series=True)")
    acts = result.actuators
    fig, axes = plt.subplots(1, len(acts), figsize=(5.5 * len(acts), 4), squeeze=False)
    ok = result.status == "ok"
    D = result.d[ok] if ok.any() else result.d
    with np.errstate(all="ignore"), _quiet():
        lo, mid, hi = np.nanpercentile(D, [BAND[0], 50.0, BAND[1]], axis=0)
        mn, mx = np.nanmin(D, axis=0), np.nanmax(D, axis=0)
    for i, a in enumerate(acts):
        ax = axes[0, i]
        ax.fill_between(result.t, mn[:, i], mx[:, i], color="C0", alpha=0.12, label="min–max")
        ax.fill_between(result.t, lo[:, i], hi[:, i], color="C0", alpha=0.3,
                        label=f"{BAND[0]:g}–{BAND[1]:g} %")
        ax.plot(result.t, mid[:, i], color="C0", label="median")
        if result.reference is not None:
            ax.plot(result.reference[0], result.reference[1][:, i], "k--", lw=0.8,
                    label="reference")
        ax.set_title(f"cylinder '{a}' ({int(ok.sum())} of {len(ok)} runs ok)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"d_{a} [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def heatmap_figure(result, metric: str, x: str, y: str):
    """A metric over the grid of two variables x, y (mean over the runs at each point)."""
    xs, ys = np.unique(result[x]), np.unique(result[y])
    Z = np.full((len(ys), len(xs)), np.nan)
    for j, yv in enumerate(ys):
        for i, xv in enumerate(xs):
            sel = (result[x] == xv) & (result[y] == yv)
            vals = result[metric][sel]
            if np.isfinite(vals).any():
                Z[j, i] = np.nanmean(vals)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    im = ax.pcolormesh(xs, ys, Z, shading="nearest", cmap="viridis")
    fig.colorbar(im, ax=ax, label=f"{metric} [{result.units.get(metric, '-')}]")
    ax.set_xlabel(f"{x} [{result.units.get(x) or '-'}]")
    ax.set_ylabel(f"{y} [{result.units.get(y) or '-'}]")
    fig.tight_layout()
    return fig


def histogram_figure(result, metrics=None):
    """Histograms of the metrics (default: every one with finite values) over the runs."""
    cols = [m for m in (metrics or result.metrics)
            if np.isfinite(result[m]).any() and np.ptp(result[m][np.isfinite(result[m])]) > 0]
    cols = cols or [m for m in result.metrics if np.isfinite(result[m]).any()][:1]
    k = max(1, len(cols))
    ncol = min(4, k)
    nrow = -(-k // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.8 * nrow), squeeze=False)
    for ax, m in zip(axes.flat, cols):
        v = result[m][np.isfinite(result[m])]
        ax.hist(v, bins=min(30, max(5, len(v) // 5)), color="C0", alpha=0.8)
        ax.set_xlabel(f"{m} [{result.units.get(m, '-')}]", fontsize=8)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(cols):]:
        ax.axis("off")
    fig.tight_layout()
    return fig


class _quiet:
    """Silence NumPy's warnings about all-NaN slices (runs that all failed there)."""

    def __enter__(self):
        import warnings
        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._w.__exit__(*exc)
