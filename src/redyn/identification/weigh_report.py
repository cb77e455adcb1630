"""The weighing's report: a table (weigh.csv), the running estimate (weigh_series.csv) and
a figure of the estimate over the cycle with its band (weigh.png, .svg), like validate's."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from redyn.errors import refuse_existing
from redyn.identification.weigh import WeighResult
from redyn.io.files import atomic_write


def output_paths(directory, stem: str = "weigh") -> list[Path]:
    """The files :func:`write_outputs` writes in ``directory``."""
    directory = Path(directory)
    return [directory / f"{stem}{end}" for end in (".csv", "_series.csv", ".png", ".svg")]


def table_rows(result: WeighResult) -> list[tuple[str, float, float, str]]:
    """(quantity, value, standard error or NaN, unit) rows of the table."""
    rows = [("payload.mass", result.mass, result.std_error, "kg"),
            ("payload.mass.std_statistical", result.std_statistical, np.nan, "kg"),
            ("payload.mass.std_method", result.std_method, np.nan, "kg")]
    if result.com is not None:
        rows += [("payload.com_x", result.com[0], result.com_std_error[0], "m"),
                 ("payload.com_y", result.com[1], result.com_std_error[1], "m")]
    if result.com_z is not None:
        rows.append(("payload.com_z", result.com_z, result.com_z_std_error, "m"))
    rows += [(k, v, np.nan, "N" if k.endswith("coulomb_friction") else "N s/m")
             for k, v in result.friction.items()]
    rows += [(f"residual_rms_{a}", r, np.nan, "N")
             for a, r in zip(result.actuators, result.residual_rms)]
    rows.append(("samples_used", float(result.samples), np.nan, "-"))
    return rows


def write_table(result: WeighResult, path, overwrite: bool = False) -> Path:
    path = Path(path)
    with atomic_write(path, overwrite) as fh:
        fh.write(f"# redyn weighing of the payload on '{result.body}' of {result.model_name}"
                 f" from {result.source or 'a record'}"
                 + (" (tared)" if result.tared else "") + "\n")
        for note in result.notes:
            fh.write(f"# note: {note}\n")
        fh.write("quantity,value,std_error,unit\n")
        for name, value, std, unit in table_rows(result):
            fh.write(f"{name},{value!r},{'' if np.isnan(std) else repr(float(std))},{unit}\n")
    return path


def write_series(result: WeighResult, path, overwrite: bool = False) -> Path:
    path = Path(path)
    table = np.column_stack([result.t_running, result.mass_running, result.std_running])
    with atomic_write(path, overwrite) as fh:
        fh.write(f"# running estimate over windows of the cycle; whole record: "
                 f"{result.mass!r} kg ± {result.std_error!r} kg\n")
        fh.write("t [s], mass [kg], std_error [kg]\n")
        for row in table:
            fh.write(", ".join(f"{x:.10g}" for x in row) + "\n")
    return path


def weigh_figure(result: WeighResult, truth: float | None = None):
    """The running estimate with its ±2σ band, the whole record's estimate and band."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.6))
    t, m, s = result.t_running, result.mass_running, result.std_running
    ax.fill_between(t, m - 2 * s, m + 2 * s, color="C0", alpha=0.2, label="window ±2σ")
    ax.plot(t, m, ".-", color="C0", label="estimate over a window of the cycle")
    ax.axhspan(result.mass - 2 * result.std_error, result.mass + 2 * result.std_error,
               color="C1", alpha=0.2)
    ax.axhline(result.mass, color="C1", label=f"whole record: {result.mass:.1f} ± "
               f"{2 * result.std_error:.1f} kg (2σ)")
    if truth is not None:
        ax.axhline(truth, color="k", ls="--", lw=1, label=f"truth {truth:.1f} kg")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("payload mass [kg]")
    ax.set_title(f"{result.model_name}: payload on '{result.body}'"
                 + (" (tared)" if result.tared else ""), fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def write_outputs(result: WeighResult, directory, overwrite: bool = False,
                  truth: float | None = None, stem: str = "weigh") -> list[Path]:
    """<stem>.csv, <stem>_series.csv, <stem>.png and .svg in ``directory``; nothing is
    replaced unless ``overwrite``."""
    from redyn.plots import save

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = output_paths(directory, stem)
    refuse_existing(paths, overwrite)
    write_table(result, paths[0], overwrite)
    write_series(result, paths[1], overwrite)
    save(weigh_figure(result, truth), directory / stem, overwrite=overwrite)
    return paths
