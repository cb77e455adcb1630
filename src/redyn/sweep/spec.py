"""What a sweep varies: grids, distributions, draws from an identification's covariance.

A variable is a grid (``1e3:5e3:9``: 9 values from 1e3 to 5e3; ``1e3,2e3,4e3``: a list), a
distribution (``uniform(lo, hi)``, ``normal(mean, sd)``, ``lognormal(median, sd_of_log)``)
or a fixed number. The grids form a full factorial (the first one varies slowest); the
random variables, and a ``Covariance`` drawn from an identification, are drawn ``n`` times
from one seeded generator and the same n draws are crossed with every grid point (common
random numbers, so grid points compare without the draws' noise). ``design`` turns that
into the runs' table (N, k); the same seed gives the same table.
"""

from __future__ import annotations

import itertools
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from redyn.errors import InputError
from redyn.expr import evaluate_constant

DISTRIBUTIONS = ("uniform", "normal", "lognormal")
#: Most runs of one sweep (grid points x draws), and so most points of one grid: checked
#: before anything is drawn or allocated (a run takes ~0.1-1 s: 1e5 runs are hours).
MAX_RUNS = 100_000
DEFAULT_RUN_TIME_LIMIT = 60.0      # s of wall time one run may take (an option of sweep)
MAX_RUN_TIME_LIMIT = 86400.0       # s: a day
_BIG = sys.float_info.max
#: A normal's (lognormal's) draws checked against a parameter's range up to this many
#: standard deviations (of the logarithm) from the mean (median): beyond, 2e-9 of draws.
TAIL_SIGMAS = 6.0
_CALL = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*$", re.S)


@dataclass(frozen=True)
class Grid:
    """The values (k,) a grid variable takes, in order."""

    values: tuple[float, ...]


@dataclass(frozen=True)
class Distribution:
    """uniform(a = low, b = high), normal(a = mean, b = standard deviation) or
    lognormal(a = median, b = standard deviation of the logarithm)."""

    kind: str
    a: float
    b: float

    def __post_init__(self):
        if self.kind not in DISTRIBUTIONS:
            raise InputError(f"unknown distribution '{self.kind}' (one of "
                             f"{', '.join(DISTRIBUTIONS)})")
        if self.kind == "uniform" and not self.b > self.a:
            raise InputError(f"uniform({self.a:g}, {self.b:g}): the upper end must exceed "
                             "the lower")
        if self.kind != "uniform" and not self.b > 0:
            raise InputError(f"{self.kind}({self.a:g}, {self.b:g}): the spread must be > 0")
        if self.kind == "lognormal" and not self.a > 0:
            raise InputError(f"lognormal({self.a:g}, {self.b:g}): the median must be > 0")

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n draws (n,)."""
        if self.kind == "uniform":
            return rng.uniform(self.a, self.b, n)
        if self.kind == "normal":
            return rng.normal(self.a, self.b, n)
        return self.a * np.exp(rng.normal(0.0, self.b, n))

    @property
    def center(self) -> float:
        """The middle (uniform), mean (normal) or median (lognormal)."""
        return 0.5 * (self.a + self.b) if self.kind == "uniform" else self.a

    @property
    def support(self) -> tuple[float, float]:
        """(lowest, highest) value a draw may take: [a, b] (uniform), every number
        (normal, as ±the largest float), (0, ∞) (lognormal, from the smallest float)."""
        if self.kind == "uniform":
            return self.a, self.b
        return (-_BIG if self.kind == "normal" else sys.float_info.min), _BIG

    @property
    def bulk(self) -> tuple[float, float]:
        """(low, high) holding all draws but ~2e-9 of them: the support (uniform), mean ±
        6 sd (normal), median · exp(±6 sd of the log) (lognormal)."""
        if self.kind == "uniform":
            return self.a, self.b
        if self.kind == "normal":
            return self.a - TAIL_SIGMAS * self.b, self.a + TAIL_SIGMAS * self.b
        return (self.a * math.exp(-TAIL_SIGMAS * self.b),
                self.a * math.exp(min(TAIL_SIGMAS * self.b, 700.0)))

    def __str__(self) -> str:
        return f"{self.kind}({self.a:g}, {self.b:g})"


@dataclass(frozen=True)
class Covariance:
    """A multivariate normal of parameters: names (k,), mean (k,), cov (k, k) in their SI
    units, and bounds lower, upper (k,): a draw outside them is drawn again (a truncated
    normal; bounds far from the mean leave the covariance as it is). ``source`` names
    where it came from, ``note`` what was assumed (e.g. no correlations known)."""

    names: tuple[str, ...]
    mean: np.ndarray
    cov: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    source: str = ""
    note: str = ""

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n draws (n, k), inside the bounds."""
        # a square root that allows rank < k, of the correlations: in SI units a leakage's
        # variance (~1e-30) lies below the rounding of a friction's (~1e4) in one eigh
        sd = np.sqrt(np.clip(np.diag(self.cov), 0.0, None))
        unit = np.where(sd > 0, sd, 1.0)
        w, V = np.linalg.eigh(self.cov / np.outer(unit, unit))
        root = sd[:, None] * (V * np.sqrt(np.clip(w, 0.0, None)))
        out, have = np.empty((n, len(self.names))), 0
        for _ in range(1000):
            x = self.mean + rng.standard_normal((n, len(self.names))) @ root.T
            ok = np.all((x >= self.lower) & (x <= self.upper), axis=1)
            take = x[ok][:n - have]
            out[have:have + len(take)] = take
            have += len(take)
            if have == n:
                return out
        raise InputError(f"{self.source}: fewer than 1 in 1000 draws fall inside the "
                         "parameters' bounds; the covariance is too wide to draw from")

    @classmethod
    def from_identification(cls, source, undetermined: bool = False) -> Covariance:
        """From an ``IdentificationResult`` or its ``identification.csv`` (correlations from
        ``corr_<name>`` columns if present, else from the Markdown report beside it, else
        none). Parameters the data do not determine (``determined`` false: their standard
        errors are not a spread) are left out unless ``undetermined``."""
        if hasattr(source, "correlation"):
            names, mean, sd = tuple(source.names), np.asarray(source.values, float), \
                np.asarray(source.std_errors, float)
            corr, det = np.asarray(source.correlation, float), np.asarray(source.determined)
            lo, hi, where, note = np.asarray(source.lower), np.asarray(source.upper), \
                f"identification of {source.model_name}", ""
        else:
            names, mean, sd, lo, hi, det, corr, where, note = _read_identification(source)
        keep = np.isfinite(sd) & (sd >= 0) & (det.astype(bool) | undetermined)
        if not keep.any():
            raise InputError(f"{where}: no parameter with a finite standard error to draw")
        idx = np.flatnonzero(keep)
        cov = corr[np.ix_(idx, idx)] * np.outer(sd[idx], sd[idx])
        return cls(tuple(names[i] for i in idx), mean[idx], cov, lo[idx], hi[idx], where, note)


def _read_identification(path):
    """(names, values, std errors, lower, upper, determined, correlation, source, note)
    of an identification.csv (``report.py``), read and checked by ``read_report``."""
    from redyn.identification.report_table import read_report

    path = Path(path)
    rows = read_report(path)
    names = tuple(r["parameter"] for r in rows)

    def col(key, default):
        return np.array([float(r.get(key, default)) for r in rows])
    det = np.array([bool(r["determined"]) for r in rows])
    corr, note = np.eye(len(rows)), "no correlations found: parameters drawn independently"
    if all(f"corr_{n}" in rows[0] for n in names):
        corr, note = np.array([[float(r[f"corr_{n}"]) for n in names] for r in rows]), ""
    elif path.with_suffix(".md").exists():
        found = _markdown_correlation(path.with_suffix(".md"), names)
        if found is not None:
            corr, note = found, "correlations from the report's table (2 decimals)"
    return (names, col("identified", math.nan), col("std_error", math.nan),
            col("lower", -math.inf), col("upper", math.inf), det, corr, str(path), note)


def _markdown_correlation(path: Path, names) -> np.ndarray | None:
    """The correlation table of an identification.md, rows in the order of names."""
    from redyn.io.files import read_text

    rows = {}
    for line in read_text(path, InputError, "identification report").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        head = cells[0].split(" ", 1)
        if len(head) == 2 and head[1] in names and len(cells) == len(names) + 1:
            try:
                rows[head[1]] = [float(c) for c in cells[1:]]
            except ValueError:
                continue
    if set(rows) != set(names):
        return None
    C = np.array([rows[n] for n in names])
    return 0.5 * (C + C.T)


def parse_spec(text: str | float | Grid | Distribution | list | tuple, where: str):
    """A variable's value from its text or Python form: float, Grid or Distribution.
    Numbers are expressions of constants (``3e6``, ``2*pi``), never evaluated code."""
    if isinstance(text, (Grid, Distribution)):
        return text
    if isinstance(text, (list, tuple, np.ndarray)):
        if len(text) > MAX_RUNS:
            raise InputError(f"{where}: a list of {len(text)} values; a sweep runs at most "
                             f"{MAX_RUNS} runs (MAX_RUNS)")
        return Grid(tuple(_number(v, where) for v in text))
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return _number(text, where)
    if not isinstance(text, str):
        raise InputError(f"{where}: expected a number, a list, a grid 'a:b:n' or a "
                         f"distribution, got {text!r}")
    call = _CALL.match(text)
    if call and call.group(1) in DISTRIBUTIONS:
        args = [a for a in call.group(2).split(",")]
        if len(args) != 2:
            raise InputError(f"{where}: {call.group(1)}(...) takes two numbers, got '{text}'")
        try:
            return Distribution(call.group(1), *(_number(a, where) for a in args))
        except InputError as exc:       # name the parameter as well as the distribution
            raise InputError(f"{where}: {exc}") from None
    if call:
        raise InputError(f"{where}: unknown distribution '{call.group(1)}' (one of "
                         f"{', '.join(DISTRIBUTIONS)})")
    if text.count(":") == 2:
        a, b, k = (p.strip() for p in text.split(":"))
        if not k.isdigit() or int(k) < 1:
            raise InputError(f"{where}: a grid 'start:stop:count' needs a whole count >= 1, "
                             f"got '{k}'")
        if int(k) > MAX_RUNS:
            raise InputError(f"{where}: a grid of {int(k)} points; a sweep runs at most "
                             f"{MAX_RUNS} runs (MAX_RUNS)")
        return Grid(tuple(np.linspace(_number(a, where), _number(b, where), int(k))))
    if "," in text:
        if text.count(",") >= MAX_RUNS:
            raise InputError(f"{where}: a list of {text.count(',') + 1} values; a sweep runs "
                             f"at most {MAX_RUNS} runs (MAX_RUNS)")
        return Grid(tuple(_number(v, where) for v in text.split(",")))
    return _number(text, where)


def _number(v, where: str) -> float:
    x = evaluate_constant(v.strip() if isinstance(v, str) else float(v), where)
    if not math.isfinite(x):
        raise InputError(f"{where}: {v!r} is not a finite number")
    return float(x)


def design(variables: Mapping[str, object], n: int | None = None, seed: int = 0,
           covariance: Covariance | None = None) -> tuple[tuple[str, ...], np.ndarray]:
    """(names (k,), values (N, k)): one row per run. ``variables``: name -> spec (see
    ``parse_spec``); n: draws of the random variables (required when there are any);
    seed: the generator's seed; covariance: more random variables, drawn jointly."""
    specs = {name: parse_spec(v, f"parameter '{name}'") for name, v in variables.items()}
    if covariance is not None:
        twice = sorted(set(covariance.names) & set(specs))
        if twice:
            raise InputError(f"{', '.join(twice)}: given and drawn from the identification")
    grids = {k: v.values if isinstance(v, Grid) else (v,) for k, v in specs.items()
             if not isinstance(v, Distribution)}
    random = {k: v for k, v in specs.items() if isinstance(v, Distribution)}
    if (random or covariance is not None) and not n:
        raise InputError("give n, the number of draws of the random parameters")
    if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer))
                          or n < 1):
        raise InputError(f"n must be a whole number >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"the seed must be a whole number >= 0, got {seed!r}")
    if not (random or covariance is not None) and n not in (None, 1):
        raise InputError(f"n = {n} draws, but no parameter is random (a distribution or "
                         "an identification's covariance)")
    n_draws = n if (random or covariance is not None) else 1
    n_runs = n_draws * math.prod(len(v) for v in grids.values())   # before any allocation
    if n_runs > MAX_RUNS:
        sizes = " x ".join([str(len(v)) for v in grids.values() if len(v) > 1]
                           + ([f"n = {n_draws}"] if n_draws > 1 else []))
        raise InputError(f"{n_runs} runs ({sizes}): a sweep runs at most {MAX_RUNS} runs "
                         "(MAX_RUNS); sweep fewer grid points or draws, or split the sweep")
    rng = np.random.default_rng(seed)
    drawn = [random[k].draw(rng, n_draws) for k in random]
    names = list(random)
    if covariance is not None:
        drawn += list(covariance.draw(rng, n_draws).T)
        names += covariance.names
    D = np.column_stack(drawn) if drawn else np.zeros((n_draws, 0))
    combos = list(itertools.product(*grids.values()))
    points = np.array(combos, float).reshape(len(combos), len(grids))
    rows = np.hstack([np.repeat(points, n_draws, axis=0), np.tile(D, (len(points), 1))])
    return tuple(grids) + tuple(names), rows


def check_distributions(variables: Mapping[str, object], parameter_names) -> None:
    """Before any run: each distribution of a parameter of ``parameter_names`` draws values
    the parameter admits (``mechanism.admissible_parameter``): all of a uniform's, a
    normal's and lognormal's up to ``TAIL_SIGMAS`` (``Distribution.bulk``; the rare draw
    beyond is one run's refusal). The admissible values are an interval (or 0 and 1), so
    the ends and middle decide. A grid's values are left to the runs (each one reports
    its own refusal), as are variables of the inputs and initial values."""
    from redyn.mechanics.mechanism import admissible_parameter

    known = set(parameter_names)
    for name, v in variables.items():
        d = parse_spec(v, f"parameter '{name}'")
        if not isinstance(d, Distribution) or name not in known:
            continue
        ok, need = admissible_parameter(name)
        lo, hi = d.bulk
        if ok(lo) and ok(hi) and ok(0.5 * lo + 0.5 * hi):
            continue
        if d.kind == "uniform":
            raise InputError(f"parameter '{name}': {d} draws values outside what the "
                             f"parameter admits ({need}); give a range inside it")
        fits = ok(sys.float_info.min) and ok(_BIG)     # what lognormal draws, it admits
        hint = (f"lognormal({d.a:g}, {d.b / d.a:.3g}) (median, sd of the logarithm: about "
                "the same spread, never ≤ 0)" if fits and d.kind == "normal" and d.a > 0
                else "uniform(low, high) with both ends inside it")
        spread = "sd" if d.kind == "normal" else "sd of the log"
        whole = "any number" if d.kind == "normal" else "all of (0, ∞)"
        raise InputError(f"parameter '{name}' must be {need}, but {d} is unbounded "
                         f"({whole}) and within {TAIL_SIGMAS:g} {spread} of its centre "
                         f"already reaches {lo:.4g} .. {hi:.4g}: some runs would "
                         f"draw values it refuses; use {hint}")


def centers(variables: Mapping[str, object], covariance: Covariance | None = None
            ) -> dict[str, float]:
    """Each variable's center (a grid's middle value, a distribution's center, the
    covariance's mean): the reference run's values."""
    out = {}
    for name, v in variables.items():
        s = parse_spec(v, f"parameter '{name}'")
        out[name] = (float(np.median(s.values)) if isinstance(s, Grid) else
                     s.center if isinstance(s, Distribution) else s)
    if covariance is not None:
        out.update(zip(covariance.names, map(float, covariance.mean)))
    return out
