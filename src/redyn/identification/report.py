"""The identification's report: a CSV table and a Markdown summary.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from redyn.errors import InputError, refuse_existing
from redyn.identification.identify import IdentificationResult
from redyn.identification.report_table import read_report  # noqa: F401  (re-exported)
from redyn.io.files import write_text


def _fmt(v, digits=4) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.{digits}g}"


_ADEQUATE = {True: "yes", False: "no", None: "not testable, noise estimated"}


def report_markdown(result: IdentificationResult) -> str:
    """A short Markdown summary: setup, fit, parameter table, warnings, correlations."""
    tol = f"±{100 * result.tolerance:g} %"
    pred = result.predicted_std_errors is not None
    valve = ("ideal valve, x_v = k_v u (eq. 32)" if result.spool is None else
             f"valve spool dynamics {result.spool[0] / (2 * math.pi):.3g} Hz, "
             f"damping {result.spool[1]:.3g}")
    out = [f"# Parameter identification: {result.model_name}", "",
           f"- measurement: {result.measurement_source or '(in memory)'}",
           f"- model file: {result.model_source} ({valve})",
           "- method: bounded nonlinear least squares (scipy least_squares, trf) of simulated "
           "against measured positions and pressures, parameters normalized by their "
           "nominal values, exact Jacobian from forward sensitivities integrated by CVODES",
           f"- residuals: {result.n_residuals} ({', '.join(result.residual_rms)}), "
           f"weighted by noise ({result.noise_source}): "
           + ", ".join(f"{c} {_fmt(v, 3)}" for c, v in result.noise.items()),
           f"- status: {result.status} ({result.message})",
           f"- cost ½Σ(r/σ)²: {result.cost:.6g}, χ²/dof {result.chi2_per_dof:.3f} (fits to "
           f"the noise level: {_ADEQUATE[result.model_adequate]}); "
           f"{len(result.starts)} start(s), costs "
           + ", ".join(_fmt(st['cost'], 6) for st in result.starts),
           f"- evaluations: {result.n_evaluations} simulations with sensitivities "
           f"({result.n_jacobians} Jacobians used); wall time {result.wall_seconds:.1f} s "
           f"(building and compiling {result.compile_seconds:.1f} s)",
           "- residual RMS: " + ", ".join(
               f"{c} {v * 1e3:.3g} mm" if c.startswith("d_") else f"{c} {v / 1e6:.3g} MPa"
               for c, v in result.residual_rms.items()),
           "- nuisance: " + ", ".join(f"{n} {_fmt(v)}" for n, v in result.nuisance.items()),
           f"- determined: relative standard error ≤ {100 * result.max_relative_error:g} %, "
           "not at a bound; identifiable: "
           f"determined to {tol} (2σ) by a model that fits to the noise level",
           "- predicted: the standard errors the record was expected to give, from the "
           "Jacobian at the start values and the noise model (χ²/dof = 1), before the fit; "
           "achieved: σ̂ (JᵀJ)⁻¹ᐟ² at the optimum" if pred else "",
           "", "| parameter | unit | nominal | identified | std error | rel. std error | "
           + ("predicted rel. std error | achieved / predicted | " if pred else "")
           + f"determined | identifiable ({tol}) |"
           + (" true | error vs true |" if result.truth else ""),
           "|---|---|---|---|---|---|---|---|" + ("---|---|" if pred else "")
           + ("---|---|" if result.truth else "")]
    for row in result.rows():
        line = (f"| {row['parameter']} | {row['unit']} | {_fmt(row['nominal'])} | "
                f"{_fmt(row['identified'])} | {_fmt(row['std_error'], 2)} | "
                f"{_fmt(row['relative_std_error_percent'], 2)} % | "
                + (f"{_fmt(row['predicted_relative_percent'], 2)} % | "
                   f"{_fmt(row['achieved_over_predicted'], 3)} | " if pred else "")
                + f"{_fmt(row['determined'])} | {_fmt(row['identifiable'])} |")
        if result.truth:
            line += f" {_fmt(row['true'])} | {_fmt(row['error_vs_true_percent'], 2)} % |"
        out.append(line)
    if result.combinations:
        out += ["", "## Base parameters", "",
                "Each base parameter is the combination of the standard parameters (per "
                "body m, m c_x, m c_y, I_O about the frame origin; docs/model-format.md) "
                "that the dynamics determine. The written model file holds the named "
                "parameters of the point nearest to the prior with these values.", ""]
        out += [f"- {n} = {c}" for n, c in result.combinations.items()]
    out += ["", "## Warnings", ""]
    out += [f"- {w}" for w in result.warnings] or ["- none"]
    out += ["", "## Correlation", "", "| | " + " | ".join(
        str(i + 1) for i in range(len(result.names))) + " |",
            "|---|" + "---|" * len(result.names)]
    for i, n in enumerate(result.names):
        out.append(f"| {i + 1} {n} | " + " | ".join(f"{c:+.2f}" for c in result.correlation[i])
                   + " |")
    return "\n".join(out) + "\n"


def report_paths(directory, stem: str = "identification") -> list[Path]:
    """The files :func:`write_report` writes: <stem>.csv and <stem>.md in ``directory``."""
    directory = Path(directory)
    return [directory / f"{stem}.csv", directory / f"{stem}.md"]


def write_report(result: IdentificationResult, directory, overwrite: bool = False,
                 stem: str = "identification") -> list[Path]:
    """Write <stem>.csv (one row per parameter) and <stem>.md into ``directory``;
    refuse to replace existing files unless ``overwrite``."""
    csv_path, md_path = report_paths(directory, stem)
    refuse_existing([csv_path, md_path], overwrite)
    rows = result.rows()
    cols = list(rows[0])
    lines = [",".join(cols)]
    for row in rows:
        lines.append(",".join(
            (str(row[c]) if isinstance(row[c], str) else
             str(bool(row[c])).lower() if isinstance(row[c], (bool, np.bool_)) else
             repr(float(row[c]))) for c in cols))
    refuse_existing([csv_path, md_path], overwrite)
    write_text(csv_path, "\n".join(lines) + "\n", overwrite)
    write_text(md_path, report_markdown(result), overwrite)
    return [csv_path, md_path]


# -- comparing experiments ---------------------------------------------------------------
def _comparison(experiments):
    labels = [label for label, _ in experiments]
    bad = [lb for lb in labels if not re.fullmatch(r"[A-Za-z0-9_.+-]+", lb)]
    if bad:
        raise InputError(f"the label {bad[0]!r} must be letters, digits and _ . + - "
                         "(it names the comparison's columns)")
    twice = sorted({lb for lb in labels if labels.count(lb) > 1})
    if twice:
        raise InputError(f"the label '{twice[0]}' is given to more than one identification")
    sets = [{r["parameter"] for r in rows} for _, rows in experiments]
    for (label, _), names in zip(experiments[1:], sets[1:]):
        if not names & sets[0]:
            raise InputError(f"'{label}' ({', '.join(sorted(names))}) and '{labels[0]}' "
                             f"({', '.join(sorted(sets[0]))}) have no parameter in common: "
                             "identifications of different models cannot be compared")
    names = list(dict.fromkeys(r["parameter"] for _, rows in experiments for r in rows))
    by = [{r["parameter"]: r for r in rows} for _, rows in experiments]
    return names, by


def comparison_markdown(experiments: list[tuple[str, list[dict[str, object]]]]) -> str:
    """What each experiment (label, rows of :func:`read_report`) determines, parameter by
    parameter: the 2σ relative precision, identifiable or not, the error against the
    truth of a synthetic record."""
    names, by = _comparison(experiments)
    labels = [label for label, _ in experiments]
    out = ["# What each experiment determines", "",
           "Per parameter: ±2σ relative standard error achieved by `redyn identify`, "
           "whether it is certified identifiable (±5 % at 2σ, the model fitting to the "
           "noise level) and, for a synthetic record, the error against the rig's truth.", ""]
    for label, rows in experiments:
        n = sum(bool(r["identifiable"]) for r in rows)
        out.append(f"- {label}: {n} of {len(rows)} parameters identifiable")
    out += ["", "| parameter | " + " | ".join(f"{lb}: ±2σ | identifiable | vs true"
                                              for lb in labels) + " |",
            "|---|" + "---|---|---|" * len(labels)]
    for n in names:
        cells = []
        for rows in by:
            r = rows.get(n)
            if r is None:
                cells.append("- | - | -")
                continue
            err = r.get("error_vs_true_percent")
            cells.append(f"{_fmt(2 * float(r['relative_std_error_percent']), 3)} % | "
                         f"{_fmt(bool(r['identifiable']))} | "
                         + ("-" if err is None or math.isnan(err) else f"{err:+.2f} %"))
        out.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def comparison_text(experiments: list[tuple[str, list[dict[str, object]]]]) -> str:
    """The comparison as CSV: parameter, then per experiment <label>_two_sigma_percent,
    <label>_identifiable, <label>_error_vs_true_percent; a cell is empty where it does not
    apply (a parameter the experiment did not fit, no true value)."""
    names, by = _comparison(experiments)
    cols = ["parameter"] + [f"{lb}_{c}" for lb, _ in experiments
                            for c in ("two_sigma_percent", "identifiable",
                                      "error_vs_true_percent")]
    lines = [",".join(cols)]
    for n in names:
        cells = [n]
        for rows in by:
            r = rows.get(n)
            if r is None:                        # not fitted in this experiment
                cells += ["", "", ""]
                continue
            err = float(r.get("error_vs_true_percent", math.nan))
            cells += [repr(2 * float(r["relative_std_error_percent"])),
                      str(bool(r["identifiable"])).lower(),
                      "" if math.isnan(err) else repr(err)]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"
