"""Block means: a long record fitted on the means of consecutive samples.

A record sampled far faster than the machine moves (the paper's 12 s at 16.7 kHz: 200 001
rows) carries its information in a few thousand numbers per channel. The fit then compares
the means of ``size`` consecutive samples (blocks) with the model's means over the same
samples, so that the sensitivities are integrated to a few thousand output times instead
of every sample. Statistically nothing is lost that matters: with white sensor noise σ, a
block mean has noise σ/√n (n samples), and it is weighted by √n/σ, so the cost is still a
χ² and the estimate and its standard errors are those of the fit on every sample up to
the information in the model's variation within one block (tests/test_large_record.py:
with 10 ms blocks, estimates within 0.15σ and standard errors within 3 % of the fit on
every sample, most of it the scatter of σ̂² itself).

The model's mean over a block is not its value at the block's mean time c: for samples
t_j of the block, mean f(t_j) = f(c) + f''(c)·s/2 + f'''(c)·m/6 + O(f'''' h⁴), with
s = mean (t_j − c)² and m = mean (t_j − c)³ (the f' term vanishes by the choice of c, the
f''' term on evenly spaced samples). f''(c) comes from the model's values at the
neighbouring blocks' times (a second divided difference; at the first and last block
extrapolated linearly from the next two), so the model is evaluated only at the block
times; the mean is exact for quadratics and, on even samples, accurate to
O(f'''' h⁴) (for 6 ms blocks of the paper's run, within 4 % of the block means' noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: A record with more samples per channel than this is fitted on block means.
MAX_FIT_SAMPLES = 2000
#: ... with blocks at most this long [s], whatever the record's length.
MAX_BLOCK_SECONDS = 0.01


@dataclass(frozen=True, eq=False)
class Blocks:
    """Consecutive samples in blocks: block b holds samples starts[b] .. starts[b] +
    counts[b] - 1 (all ``size`` long but possibly the last). t (B,) their mean times
    [s]; spread (B,) the mean squared offset of their times from t [s²]; w (3, B - 2)
    the weights of the second divided difference at the interior blocks."""

    size: int
    starts: np.ndarray
    counts: np.ndarray
    t: np.ndarray
    spread: np.ndarray
    w: np.ndarray

    @classmethod
    def of(cls, t: np.ndarray, max_samples: int | None = MAX_FIT_SAMPLES,
           max_seconds: float = MAX_BLOCK_SECONDS) -> Blocks | None:
        """Blocks for the sample times t (N,) s, increasing: size = ⌈N / max_samples⌉,
        but no block longer than max_seconds; None when that is one sample (every sample
        is fitted), max_samples is None, or fewer than four blocks result."""
        t = np.asarray(t, float)
        N = len(t)
        if max_samples is None or N <= max_samples:
            return None
        size = math.ceil(N / max_samples)
        step = float(np.median(np.diff(t)))
        size = min(size, max(1, int(max_seconds / step + 1e-9)))
        starts = np.arange(0, N, size)
        if size < 2 or len(starts) < 4:
            return None
        counts = np.diff(np.append(starts, N))
        tb = np.add.reduceat(t, starts) / counts
        offset = t - np.repeat(tb, counts)
        spread = np.add.reduceat(offset * offset, starts) / counts
        x0, x1, x2 = tb[:-2], tb[1:-1], tb[2:]
        w = np.stack([2 / ((x1 - x0) * (x2 - x0)), -2 / ((x1 - x0) * (x2 - x1)),
                      2 / ((x2 - x1) * (x2 - x0))])
        return cls(size, starts, counts, tb, spread, w)

    def means(self, y: np.ndarray) -> np.ndarray:
        """Block means (..., B) of samples y (..., N)."""
        return np.add.reduceat(np.asarray(y, float), self.starts, axis=-1) / self.counts

    def model_means(self, f: np.ndarray) -> np.ndarray:
        """The block means (..., B) of a smooth signal from its values f (..., B) at the
        block times t: f + f''·spread/2, f'' by divided differences (exact for quadratics)."""
        inner = (self.w[0] * f[..., :-2] + self.w[1] * f[..., 1:-1] + self.w[2] * f[..., 2:])
        t = self.t
        first = inner[..., :1] + (t[0] - t[1]) / (t[2] - t[1]) * (inner[..., 1:2] - inner[..., :1])
        last = inner[..., -1:] + (t[-1] - t[-2]) / (t[-2] - t[-3]) * (inner[..., -1:]
                                                                      - inner[..., -2:-1])
        return f + 0.5 * self.spread * np.concatenate([first, inner, last], axis=-1)
