"""``redyn sweep``: many runs of one machine on Dask, a table and figures."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from redyn.cli.common import Progress, add_once, check_free, out_option
from redyn.errors import RedynError


def _pairs(specs, option: str) -> dict[str, str]:
    out = {}
    for spec in specs or []:
        name, sep, value = spec.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise RedynError(f"{option} needs NAME=VALUE, got '{spec}'")
        add_once(out, name.strip(), value.strip(), option)
    return out


def _check_heatmap(metric: str, metrics, model, params) -> None:
    """--heatmap names a metric column of this sweep, over a 2-D grid of its --param."""
    from redyn.sweep.metrics import check_metrics, metric_columns
    from redyn.sweep.spec import Grid, parse_spec

    columns = metric_columns(check_metrics(metrics), model.actuator_names)
    if metric not in columns:
        raise RedynError(f"--heatmap {metric}: not a metric column of this sweep (one of "
                         f"{', '.join(columns)})")
    grids = [k for k, v in params.items()
             if isinstance(s := parse_spec(v, f"parameter '{k}'"), Grid) and len(s.values) > 1]
    if len(grids) != 2:
        raise RedynError(f"--heatmap needs a sweep over a 2-D grid (two --param grids), got "
                         f"{len(grids)}: {', '.join(grids) or 'none'}")


def cmd_sweep(args) -> int:
    client = None
    if args.scheduler:                         # before the model is built: bounded waits
        from redyn.sweep.engine import connect
        client = connect(args.scheduler)
    try:
        return _sweep(args, client)
    finally:
        if client is not None:
            client.close()


def _sweep(args, client) -> int:
    from redyn.io.load import load_model
    from redyn.plots import save
    from redyn.sweep.api import sweep
    from redyn.sweep.figures import envelope_figure, heatmap_figure, histogram_figure

    model = load_model(args.model)
    params, inputs = _pairs(args.param, "--param"), _pairs(args.input, "--input")
    if args.heatmap:                           # before any run
        _check_heatmap(args.heatmap, args.metric, model, params)
    out = Path(args.out)
    csv_path, pq_path = out / "sweep.csv", out / "sweep.parquet"
    figure = out / ("envelope" if args.series else "histograms")
    series_path = out / "series.npz"
    check_free([csv_path, pq_path, figure.with_suffix(".png"), figure.with_suffix(".svg")]
               + ([series_path] if args.series else []), args.force)
    where = (f"the Dask scheduler at {args.scheduler}" if args.scheduler else
             "this process" if args.workers == 0 else "a local Dask cluster")
    print(f"sweeping {model.name} on {where} (compiling its equations on first use; "
          "cached)...", file=sys.stderr)
    result = sweep(model, params, inputs,
                   metrics=args.metric, n=args.n, seed=args.seed,
                   from_identification=args.from_identification,
                   reference=False if args.reference == "none" else args.reference,
                   duration=args.duration, rtol=args.rtol, output_period=args.output_period,
                   series=args.series, scheduler=client, workers=args.workers,
                   batch_size=args.batch_size, run_time_limit=args.run_time_limit,
                   progress=Progress("sweeping"))
    written = [result.to_csv(csv_path, overwrite=args.force)]
    written += [p for p in [result.to_parquet(pq_path, overwrite=args.force)] if p]
    if args.series:          # t (n_t,) s, d (runs, n_t, m) m, the reference's t and d
        np.savez_compressed(series_path, t=result.t, d=result.d, run=result["run"],
                            actuators=np.array(result.actuators),
                            **({} if result.reference is None else
                               {"t_reference": result.reference[0],
                                "d_reference": result.reference[1]}))
        written.append(series_path)
    title = f"{model.mechanism.title}: {len(result)} runs"
    fig = envelope_figure(result, title) if args.series else histogram_figure(result)
    written += save(fig, figure, overwrite=args.force)
    grids = [v for v in result.variables if 1 < len(set(result[v])) < len(result)]
    if args.heatmap:
        if len(grids) != 2:
            raise RedynError(f"--heatmap needs a sweep over a 2-D grid, got the grid "
                             f"variables {', '.join(grids) or 'none'}")
        heat = out / f"heatmap_{args.heatmap}"
        written += save(heatmap_figure(result, args.heatmap, *grids), heat,
                        overwrite=args.force)
    st = result.stats
    print(f"{len(result)} runs ({result.failed} not ok) in {st['wall_seconds']:.2f} s on "
          f"{st['workers']} worker(s), {st['tasks']} tasks of {st['smallest_batch']}–"
          f"{st['batch_size']} runs; wrote "
          + ", ".join(str(p) for p in written))
    for i in [i for i, s in enumerate(result.status) if s != "ok"][:5]:
        print(f"warning: run {i}: {result.status[i]}: {result['message'][i]}", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    """Add the subcommand sweep to an argparse subparsers object."""
    from redyn.sweep.spec import DEFAULT_RUN_TIME_LIMIT

    s = subparsers.add_parser("sweep", help="many runs with varied parameters (grids, "
                              "distributions, an identification's covariance) on Dask")
    s.add_argument("model", nargs="?", default="forging_manipulator",
                   help="built-in name or model file (default: forging_manipulator)")
    s.add_argument("--param", action="append", metavar="NAME=SPEC",
                   help="a parameter (lift.coulomb_friction), q0.<coordinate> (rad), p_rod0 "
                   "(Pa) or a name in an --input: a number, a list 1,2,3, a grid a:b:n, "
                   "uniform(a,b), normal(mean,sd) or lognormal(median,sd_of_log)")
    s.add_argument("--input", action="append", metavar="NAME=EXPR",
                   help="valve input of a cylinder in V, an expression of t that may use "
                   "--param names (default: the model's experiment)")
    s.add_argument("--n", type=int, help="draws of the random parameters")
    s.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    s.add_argument("--from-identification", metavar="CSV",
                   help="draw the determined parameters from an identification.csv's "
                   "covariance (correlations from the identification.md beside it)")
    s.add_argument("--reference", default=None, metavar="FILE|none",
                   help="errors against a measurement file (default: the run at every "
                   "parameter's center), or none")
    s.add_argument("--metric", action="append", help="a metric group (default all): "
                   "max_error, rms_error, peak_pressure, cavitation, end_stop, settling_time")
    s.add_argument("--series", action="store_true",
                   help="keep every run's positions (series.npz); draw the response "
                   "envelope")
    s.add_argument("--heatmap", metavar="METRIC", help="a heat map of a metric column over "
                   "the sweep's 2-D grid (e.g. max_error_lift)")
    s.add_argument("--duration", type=float, help="s (default: the model's experiment)")
    s.add_argument("--rtol", type=float, help="relative tolerance (default 1e-6)")
    s.add_argument("--output-period", type=float, default=0.01, help="s (default 0.01)")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler (default: a local cluster)")
    s.add_argument("--workers", type=int, help="local worker processes (default one per "
                   "core; 0: run in this process)")
    s.add_argument("--batch-size", type=int, help="runs per task (default: ~16 tasks per "
                   "worker, at most 64 runs)")
    s.add_argument("--run-time-limit", type=float, default=DEFAULT_RUN_TIME_LIMIT,
                   metavar="S", help="s of wall time one run may take; a run past it stops "
                   f"as failed (default {DEFAULT_RUN_TIME_LIMIT:g})")
    s.add_argument("--out", type=out_option, default="redyn-out", help="output folder (default redyn-out)")
    s.add_argument("--force", action="store_true", help="replace existing output files")
    s.set_defaults(func=cmd_sweep)
