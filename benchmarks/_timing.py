"""Small timing helpers shared by the benchmark scripts (no third-party dependencies).

The machine is noisy: every figure is a median over repeats, and every target is a ratio
against a baseline measured in the same run.
"""

from __future__ import annotations

import statistics
import time


def per_call_ns(fn, number: int, repeat: int) -> list[float]:
    """Per-call times [ns] of ``fn()``: ``repeat`` loops of ``number`` calls each."""
    fn()  # warm-up (first-call allocations, caches)
    out = []
    for _ in range(repeat):
        start = time.perf_counter_ns()
        for _ in range(number):
            fn()
        out.append((time.perf_counter_ns() - start) / number)
    return out


def wall_s(fn, repeat: int) -> list[float]:
    """Wall times [s] of ``repeat`` single calls of ``fn()`` (no warm-up here)."""
    out = []
    for _ in range(repeat):
        start = time.perf_counter_ns()
        fn()
        out.append((time.perf_counter_ns() - start) * 1e-9)
    return out


def median(xs) -> float:
    return float(statistics.median(xs))


def fmt_time(seconds: float) -> str:
    """A time with a sensible unit: ns, us, ms or s."""
    a = abs(seconds)
    if a < 1e-6:
        return f"{seconds * 1e9:8.1f} ns"
    if a < 1e-3:
        return f"{seconds * 1e6:8.2f} us"
    if a < 1.0:
        return f"{seconds * 1e3:8.2f} ms"
    return f"{seconds:8.3f} s "


def table(rows: list[tuple], header: tuple) -> str:
    """A plain-text table; every cell is str()-ed, columns padded to their widest cell."""
    cells = [tuple(str(c) for c in header)] + [tuple(str(c) for c in r) for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
