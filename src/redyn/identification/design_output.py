"""The files of a designed experiment: input table, predicted standard errors, summary,
figure of the planned motion and pressures.
"""

from __future__ import annotations

import math
import shlex
from pathlib import Path

import numpy as np

from redyn.errors import InputError, refuse_existing
from redyn.identification.design import ExperimentDesign
from redyn.identification.excitation import Excitation, read_input_table, table_text
from redyn.io.files import read_text, write_text

INPUTS, ERRORS, SUMMARY, FIGURE = "design_inputs.csv", "design_errors.csv", "design.md", "design"


def design_paths(directory) -> list[Path]:
    """The files :func:`write_design` writes into ``directory``."""
    d = Path(directory)
    return [d / INPUTS, d / ERRORS, d / SUMMARY, d / f"{FIGURE}.png", d / f"{FIGURE}.svg"]


def _metadata(design: ExperimentDesign) -> dict[str, str]:
    e = design.excitation
    return {"source": "designed experiment (redyn.identification.design)",
            "model": design.model_name, "criterion": design.criterion,
            "segment": repr(e.segment), "ramp": repr(e.ramp),
            "sample_period": repr(e.sample_period), "segments": str(len(e.levels)),
            "fit": " ".join(design.names)}


def errors_text(design: ExperimentDesign) -> str:
    """The CSV of predicted standard errors, one row per parameter."""
    rows = design.rows()
    cols = list(rows[0])
    lines = [",".join(cols)]
    for row in rows:
        lines.append(",".join(str(row[c]).lower() if isinstance(row[c], bool) else
                              str(row[c]) if isinstance(row[c], str) else repr(float(row[c]))
                              for c in cols))
    return "\n".join(lines) + "\n"


def summary_markdown(design: ExperimentDesign, inputs_path: str = INPUTS) -> str:
    """A Markdown summary: settings, limits, predicted errors, limits per set, usage."""
    e, lim = design.excitation, design.limits
    tol = 100 * design.tolerance
    spool = design.circuit or ("ideal valve (the paper's)" if design.spool is None else
                               f"spool {design.spool[0] / (2 * math.pi):.3g} Hz, damping "
                               f"{design.spool[1]:.3g}")
    bands = ", ".join(f"{a} [{lo:.4f}, {hi:.4f}] m" for a, (lo, hi)
                      in zip(design.actuators, lim["stroke_bands"]))
    out = [f"# Designed identification experiment: {design.model_name}", "",
           f"- {e.duration:g} s sampled every {e.sample_period:g} s; {len(e.levels)} "
           f"levels of {e.segment:g} s per cylinder, level changes ramped over {e.ramp:g} s "
           f"(spool bandwidth {lim['bandwidth']:.3g} Hz); model: {spool}",
           f"- criterion {design.criterion} = {design.criterion_value:.6g} (information of "
           "the fitted parameters relative to their nominal values, nuisance eliminated)",
           "- limits: stroke bands " + bands + f"; chamber pressures "
           f"{lim['pressure_floor'] / 1e6:.3g}..{lim['pressure_ceiling'] / 1e6:.3g} MPa; "
           "|u| ≤ " + ", ".join(f"{v:g} V" for v in lim["voltage"]),
           "- noise weights: " + ", ".join(f"{c} {v:.3g}" for c, v in design.noise.items()),
           f"- {design.n_integrations} segment integrations with sensitivities, "
           f"{design.wall_seconds:.1f} s" + (
               f"; {design.rejected} candidate segments left the model's valid range and "
               "were rejected" if design.rejected else ""),
           *([f"- start: {design.start}"] if design.start else []),
           "", f"| parameter | unit | nominal | predicted std error | rel. (nominal) | "
           f"rel. (worst of {len(design.set_values)} sets, ±30 %) | certifiable ±{tol:g} % |",
           "|---|---|---|---|---|---|---|"]
    for row in design.rows():
        out.append(f"| {row['parameter']} | {row['unit']} | {row['nominal']:.4g} | "
                   f"{row['predicted_std_error']:.3g} | "
                   f"{row['predicted_relative_percent']:.3g} % | "
                   f"{row['worst_case_relative_percent']:.3g} % | "
                   f"{'yes' if row['certifiable_worst_case'] else 'no'} |")
    out += ["", "## DesignLimits on each parameter set", "",
            "| set | " + " | ".join(f"{a} length [m]" for a in design.actuators)
            + " | pressures [MPa] | within limits |", "|---|" + "---|" * (len(design.actuators) + 2)]
    for i, rep in enumerate(design.limit_report):
        out.append(f"| {'nominal' if i == 0 else i} | " + " | ".join(
            f"{lo:.4f}..{hi:.4f}" for lo, hi in zip(rep["d_min"], rep["d_max"]))
            + f" | {rep['p_min'] / 1e6:.3f}..{rep['p_max'] / 1e6:.3f} | "
            f"{'yes' if rep['ok'] else 'no'} |")
    out += [f"- {v}" for v in design.violations] or []
    model, table = shlex.quote(design.model_ref or design.model_name), shlex.quote(inputs_path)
    spool = ("" if design.spool is None else
             f" --spool-frequency {design.spool[0] / (2 * math.pi):.6g} --spool-damping "
             f"{design.spool[1]:.6g}")
    out += ["", "## Recording it", "",
            f"    redyn synth {model} --inputs {table} --sample-period "
            f"{e.sample_period:g} --duration {e.duration:g}{spool} --out run.csv",
            f"    redyn simulate {model} " + " ".join(
                shlex.quote(f"--input={a}=table:{inputs_path}:u_{a}")
                for a in design.actuators) + f" --duration {e.duration:g}", ""]
    return "\n".join(out)


def design_figure(design: ExperimentDesign):
    """Inputs, cylinder lengths (with the stroke bands) and chamber pressures (with the
    floor and ceiling) of the plan: nominal in colour, the sampled sets in grey."""
    from redyn.plots import plt  # Matplotlib on the Agg backend

    m, lim, t = len(design.actuators), design.limits, design.t
    fig, axes = plt.subplots(3, m, figsize=(5.5 * m, 8), sharex=True, squeeze=False)
    for j, a in enumerate(design.actuators):
        ax = axes[:, j]
        ax[0].plot(t, design.u[:, j], color="C2")
        ax[0].axhline(lim["voltage"][j], color="k", ls=":", lw=0.8)
        ax[0].axhline(-lim["voltage"][j], color="k", ls=":", lw=0.8)
        ax[0].set_ylabel("valve input u [V]")
        ax[0].set_title(f"cylinder '{a}'")
        for d, pc, pr in design.set_motion[1:]:
            ax[1].plot(t, d[:, j], color="0.7", lw=0.7)
            ax[2].plot(t, pc[:, j] / 1e6, color="0.7", lw=0.7)
            ax[2].plot(t, pr[:, j] / 1e6, color="0.7", lw=0.7)
        ax[1].plot(t, design.d[:, j], color="C0")
        for b in lim["stroke_bands"][j]:
            ax[1].axhline(b, color="k", ls=":", lw=0.8)
        ax[1].set_ylabel(f"d_{a} [m]")
        ax[2].plot(t, design.p_cap[:, j] / 1e6, label="cap side P1")
        ax[2].plot(t, design.p_rod[:, j] / 1e6, label="rod side P2")
        for b in (lim["pressure_floor"], lim["pressure_ceiling"]):
            ax[2].axhline(b / 1e6, color="k", ls=":", lw=0.8)
        ax[2].set_ylabel("pressure [MPa]")
        ax[2].set_xlabel("t [s]")
        ax[2].legend(loc="best", fontsize=8)
        for x in ax:
            x.grid(True, alpha=0.3)
    fig.suptitle(f"Designed experiment ({design.criterion}-optimal): nominal plan, grey: "
                 f"{len(design.set_values) - 1} parameter sets in ±30 %; dotted: limits")
    fig.tight_layout()
    return fig


def write_design(design: ExperimentDesign, directory, overwrite: bool = False) -> list[Path]:
    """Write the input table, the predicted errors (CSV), the summary (Markdown) and the
    figure (PNG, SVG) into ``directory``; nothing is replaced unless ``overwrite``."""
    from redyn.plots import save

    paths = design_paths(directory)
    refuse_existing(paths, overwrite)
    write_text(paths[0], table_text(design.excitation, _metadata(design)), overwrite)
    write_text(paths[1], errors_text(design), overwrite)
    write_text(paths[2], summary_markdown(design, str(paths[0])), overwrite)
    save(design_figure(design), Path(directory) / FIGURE, overwrite)
    return paths


def read_excitation(path, actuators) -> Excitation:
    """The plan of an input table written by :func:`write_design` (its ``segment``,
    ``ramp`` and ``sample_period`` metadata and the levels at the segment ends), checked
    to reproduce every row of the table; InputError naming the file otherwise."""
    meta = {}
    for line in read_text(path, InputError, "input table").splitlines():
        if line.startswith("#") and ":" in line:
            k, _, v = line[1:].partition(":")
            meta[k.strip()] = v.strip()
    try:
        segment, ramp, dt = (float(meta[k]) for k in ("segment", "ramp", "sample_period"))
    except (KeyError, ValueError):
        raise InputError(f"{path}: not a designed input table (needs '# segment:', "
                         "'# ramp:' and '# sample_period:' lines)") from None
    tables = read_input_table(path, actuators)
    t = next(iter(tables.values())).t
    k = round(segment / dt)
    n_seg = (len(t) - 1) // k if k > 0 else 0
    if n_seg < 1:
        raise InputError(f"{path}: shorter than one segment of {segment:g} s")
    ends = np.arange(1, n_seg + 1) * k
    levels = np.column_stack([tables[a].u[ends] for a in actuators])
    exc = Excitation(tuple(actuators), levels, segment, ramp, dt)
    u = np.column_stack([tables[a].u for a in actuators])
    if len(t) != len(exc.times()) or not np.allclose(exc.evaluate(t), u, atol=1e-8):
        raise InputError(f"{path}: the rows are not the multilevel plan its metadata "
                         "describes")
    return exc
