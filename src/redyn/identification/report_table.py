"""Reading an identification table back (``identification.csv`` of ``redyn identify``),
checked cell by cell: what ``compare-identifications`` and sweeps drawn from an
identification's covariance trust.

A table is a header and one row per parameter, each parameter once. ``determined`` and
``identifiable`` are ``true``/``false`` (identifiable only if determined); ``identified``
and ``nominal`` are finite; ``std_error`` is ≥ 0 and finite, or ``inf`` for a parameter
the data do not determine; ``relative_std_error_percent`` is 100 · std_error / |identified|
(as ``identify`` writes it, to 1e-6); bounds hold the value; correlations lie in [−1, 1].
NaN is allowed only where ``identify`` writes it for "does not apply" (``NOT_APPLICABLE``).
Every defect is an InputError naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
import math

from redyn.errors import InputError
from redyn.io.files import read_text

REQUIRED = ("parameter", "identified", "std_error", "relative_std_error_percent",
            "determined", "identifiable")
TEXT = ("parameter", "unit", "combination")     # combination: a base parameter's (--param base)
BOOLEAN = ("determined", "identifiable", "certifiable_worst_case")
#: Columns where identify writes NaN for "does not apply" (no nominal, no truth, ...).
NOT_APPLICABLE = ("change_percent", "error_vs_true_percent", "predicted_relative_percent",
                  "achieved_over_predicted", "true", "predicted_std_error")
RELATIVE_AGREEMENT = 1e-6


def read_report(path) -> list[dict[str, object]]:
    """The rows of an identification CSV written by ``write_report``: numbers as floats,
    ``true``/``false`` as bools, checked (see the module); InputError naming the file, line
    and column of a defect."""
    text = read_text(path, InputError, "identification table")
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader, None) or []]
        body = list(reader)
    except csv.Error as exc:
        raise InputError(f"{path}: not a CSV table ({exc})") from None
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputError(f"{path}: not an identification table (no column "
                         f"{', '.join(repr(c) for c in missing)}; `redyn identify` writes "
                         "identification.csv)")
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise InputError(f"{path}: the column '{twice[0]}' appears twice in the header")
    rows, seen = [], {}
    for line, cells in enumerate(body, start=2):
        if not cells or not any(c.strip() for c in cells):
            continue
        if len(cells) != len(header):
            raise InputError(f"{path}, line {line}: {len(cells)} cells, the header has "
                             f"{len(header)}")
        row = {name: _cell(path, line, name, cell.strip()) for name, cell in zip(header, cells)}
        _check_row(path, line, row)
        if row["parameter"] in seen:
            raise InputError(f"{path}, line {line}: parameter '{row['parameter']}' appears "
                             f"twice (also on line {seen[row['parameter']]})")
        seen[row["parameter"]] = line
        rows.append(row)
    if not rows:
        raise InputError(f"{path}: no parameter rows")
    return rows


def _cell(path, line: int, name: str, cell: str):
    where = f"{path}, line {line}, column '{name}'"
    if name in TEXT:
        if name == "parameter" and not cell:
            raise InputError(f"{where}: empty parameter name")
        return cell
    if name in BOOLEAN:
        if cell.lower() not in ("true", "false"):
            raise InputError(f"{where}: {cell!r} is neither true nor false")
        return cell.lower() == "true"
    try:
        x = float(cell)
    except ValueError:
        raise InputError(f"{where}: cannot read {cell!r} as a number") from None
    if math.isnan(x) and name not in NOT_APPLICABLE:
        raise InputError(f"{where}: NaN (not a number)")
    return x


def _check_row(path, line: int, row: dict) -> None:
    """The checks between the cells of one row."""
    where = f"{path}, line {line}"
    name, value, std = row["parameter"], row["identified"], row["std_error"]
    for col in ("identified", "nominal"):
        if col in row and not math.isfinite(row[col]):
            raise InputError(f"{where}, column '{col}': {name} = {row[col]!r} is not finite")
    if std < 0:
        raise InputError(f"{where}, column 'std_error': {name}: a standard error must be "
                         f">= 0, got {std!r}")
    if math.isinf(std) and row["determined"]:
        raise InputError(f"{where}, column 'std_error': {name} is marked determined but its "
                         "standard error is infinite")
    if row["identifiable"] and not row["determined"]:
        raise InputError(f"{where}, column 'identifiable': {name} is identifiable but not "
                         "determined")
    rel, expect = row["relative_std_error_percent"], (
        100 * std / abs(value) if value != 0 else math.inf)
    agree = (rel == expect or (math.isfinite(rel) and math.isfinite(expect)
                               and abs(rel - expect) <= RELATIVE_AGREEMENT * max(abs(expect), 1e-300)))
    if not agree:
        raise InputError(f"{where}, column 'relative_std_error_percent': {name}: {rel!r} %, "
                         f"but std_error / |identified| is {expect:.6g} %")
    lo, hi = row.get("lower", -math.inf), row.get("upper", math.inf)
    if not lo <= value <= hi:
        raise InputError(f"{where}: {name} = {value!r} lies outside its bounds [{lo!r}, "
                         f"{hi!r}]")
    for col, c in row.items():
        if col.startswith("corr_") and not -1 - 1e-9 <= c <= 1 + 1e-9:
            raise InputError(f"{where}, column '{col}': a correlation must lie in [-1, 1], "
                             f"got {c!r}")
