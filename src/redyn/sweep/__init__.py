"""Sweeps and Monte Carlo runs of one machine on Dask: ``sweep`` -> ``SweepResult``.

``spec`` (grids, distributions, covariance draws, seeds), ``runs`` (what a worker does),
``metrics`` (per run), ``engine`` (Dask), ``table`` (CSV, Parquet), ``figures``.
"""

from redyn.sweep.api import sweep
from redyn.sweep.spec import Covariance, Distribution, Grid
from redyn.sweep.table import SweepResult

__all__ = ["sweep", "SweepResult", "Grid", "Distribution", "Covariance"]
