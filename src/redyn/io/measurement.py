"""Measured runs as CSV files: one row per sample, units in the header, SI inside.

Layout::

    # source: synthetic
    # model: forging_manipulator
    # seed: 1
    t [s], u_lift [V], u_horizontal [V], d_lift [m], d_horizontal [m], p_cap_lift [Pa], ...
    0.0, -3.8, -2.3, 1.3, 0.9, 5.1e6, ...

* Lines before the header that start with ``#`` are comments; those of the form
  ``# key: value`` (key: letters, digits, ``_ . -``) are metadata, read as strings.
  Blank lines are allowed before the header only; nothing but data may follow it.
* The header names every column as ``name [unit]``, cells separated by commas (spaces
  around cells are ignored):

  ====================  =============================  =================
  column                quantity                       units accepted
  ====================  =============================  =================
  ``t``                 time [s], strictly increasing  s, ms
  ``u_<actuator>``      valve input [V], required      V, mV
  ``d_<actuator>``      cylinder position [m], req.    m, mm
  ``p_cap_<actuator>``  cap-chamber pressure [Pa]      Pa, kPa, MPa, bar
  ``p_rod_<actuator>``  rod-chamber pressure [Pa]      Pa, kPa, MPa, bar
  ``v_<actuator>``      cylinder velocity [m/s]        m/s, mm/s
  ====================  =============================  =================

  The bracketed unit is the one of the column's numbers, converted to SI on reading;
  units are case-sensitive. Actuator names are a letter followed by letters, digits
  or ``_``. Pressures come for both chambers of every actuator or not at all,
  velocities for every actuator or none. Columns may come in any order.
* Every row has one finite number per column. Gaps, duplicated or decreasing times
  and unknown columns or units are errors: nothing is resampled, filled or dropped.

:func:`write_measurement` writes this layout in SI units (columns t, u_*, d_*, p_cap_*
and p_rod_* per actuator, v_*), and :func:`read_measurement` reads it back exactly.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from redyn.errors import MeasurementError, OutputExistsError
from redyn.io.files import atomic_write, read_text
from redyn.io.units import strict_float

#: Factor to SI of every unit accepted, by quantity.
UNITS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "voltage": {"V": 1.0, "mV": 1e-3},
    "length": {"m": 1.0, "mm": 1e-3},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3},
}

# Column prefix -> (Measurement field, quantity).
_KINDS = {
    "u_": ("u", "voltage"),
    "d_": ("d", "length"),
    "p_cap_": ("p_cap", "pressure"),
    "p_rod_": ("p_rod", "pressure"),
    "v_": ("v", "velocity"),
}

_HEADER_CELL = re.compile(r"^(?P<name>[^\[\]]*?)\s*\[(?P<unit>[^\[\]]*)\]$")
_ACTUATOR = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_KEY = r"[A-Za-z_][\w.\-]*"
_METADATA = re.compile(rf"^#\s*(?P<key>{_KEY})\s*:\s*(?P<value>.*?)\s*$")


@dataclass(frozen=True, eq=False)
class Measurement:
    """One measured (or synthetic) run, in SI units.

    ``t`` (N,) [s], strictly increasing; ``u`` valve inputs [V] and ``d`` cylinder
    positions [m], (N, n_act) with columns in the order of ``actuators``; optional
    ``p_cap``, ``p_rod`` chamber pressures [Pa] (both or neither) and ``v`` cylinder
    velocities [m/s], (N, n_act). ``metadata`` holds the file's ``# key: value`` lines,
    ``source`` the file read (or ``None``). Arrays are read-only.
    """

    t: np.ndarray
    u: np.ndarray
    d: np.ndarray
    actuators: tuple[str, ...]
    p_cap: np.ndarray | None = None
    p_rod: np.ndarray | None = None
    v: np.ndarray | None = None
    metadata: dict[str, str] = field(default_factory=dict)
    source: Path | None = None

    def __post_init__(self):
        # Normalize to read-only float arrays and check the invariants of the layout.
        actuators = tuple(self.actuators)
        for a in actuators:
            if not isinstance(a, str) or not _ACTUATOR.match(a):
                raise MeasurementError(f"actuator name {a!r} is not a letter followed by "
                                       f"letters, digits or '_'")
        if not actuators or len(set(actuators)) != len(actuators):
            raise MeasurementError(f"actuators must be distinct and at least one, "
                                   f"got {actuators}")
        object.__setattr__(self, "actuators", actuators)
        t = _frozen_array(self.t, "t")
        if t.ndim != 1:
            raise MeasurementError(f"t must be 1-D, got shape {t.shape}")
        if np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise MeasurementError(f"t must be strictly increasing: t[{i}] = "
                                   f"{float(t[i])!r} s follows t[{i - 1}] = "
                                   f"{float(t[i - 1])!r} s")
        object.__setattr__(self, "t", t)
        shape = (len(t), len(actuators))
        for name in ("u", "d", "p_cap", "p_rod", "v"):
            value = getattr(self, name)
            if value is None:
                continue
            a = _frozen_array(value, name)
            if a.shape != shape:
                raise MeasurementError(f"{name} must have shape {shape} (samples, "
                                       f"actuators), got {a.shape}")
            object.__setattr__(self, name, a)
        if (self.p_cap is None) != (self.p_rod is None):
            raise MeasurementError("p_cap and p_rod must be given together or not at all")
        object.__setattr__(self, "metadata", dict(self.metadata))
        if self.source is not None:
            object.__setattr__(self, "source", Path(self.source))


def read_measurement(path, actuators: Sequence[str] | None = None,
                     min_samples: int = 10) -> Measurement:
    """Read a measured run in the layout of this module, converting to SI units.

    ``actuators`` fixes the expected actuators and their column order in the result
    (a column for any other actuator is an error); by default they are those of the
    file, in order of first appearance. At least ``min_samples`` rows are required.
    Raises :class:`~redyn.errors.MeasurementError` naming the file and the line or
    column of the first defect.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise MeasurementError(f"a measurement is a Measurement or the path of its file, "
                               f"got {type(path).__name__}")
    path = Path(path)
    lines = _read_lines(path)
    metadata, header_no = _preamble(path, lines)
    columns, order = _columns(path, header_no, lines[header_no - 1], actuators)
    data, line_nos = _rows(path, lines, header_no, columns)
    if len(data) < min_samples:
        raise _error(path, f"only {len(data)} samples after the header, at least "
                           f"{min_samples} needed", line=header_no)
    where = {(c.kind, c.actuator): j for j, c in enumerate(columns)}
    j_t = where["t", None]
    _check_time(path, data[:, j_t], line_nos, columns[j_t].unit)
    # Convert to SI, dividing by 1000 rather than multiplying by the inexact 1e-3, and
    # gather each quantity's columns in actuator order.
    scale = np.array([c.scale for c in columns])
    small = scale < 1
    si = data * np.where(small, 1.0, scale) / np.where(small, np.round(1 / scale), 1.0)
    fields = {name: si[:, [where[name, a] for a in order]]
              for name in ("u", "d", "p_cap", "p_rod", "v") if (name, order[0]) in where}
    return Measurement(t=si[:, j_t], actuators=order, metadata=metadata, source=path,
                       **fields)


def write_measurement(path, m: Measurement, overwrite: bool = False) -> Path:
    """Write ``m`` in the layout of this module, in SI units; return the path.

    Refuses to replace an existing file unless ``overwrite`` is true. Numbers are
    written in shortest round-trip form, so :func:`read_measurement` gives ``m`` back
    exactly (metadata values as strings).
    """
    path = Path(path)
    for key, value in m.metadata.items():
        if not re.fullmatch(_KEY, str(key)) or "\n" in str(value):
            raise _error(path, f"metadata {key!r}: {value!r} cannot be written as one "
                               f"'# key: value' line")
    # Columns: t, every u_, every d_, cap/rod pairs per actuator, every v_.
    names, blocks = ["t [s]"], [m.t[:, None]]
    for field_name, unit in (("u", "V"), ("d", "m")):
        names += [f"{field_name}_{a} [{unit}]" for a in m.actuators]
        blocks.append(getattr(m, field_name))
    if m.p_cap is not None:
        for j, a in enumerate(m.actuators):
            names += [f"p_cap_{a} [Pa]", f"p_rod_{a} [Pa]"]
            blocks.append(np.column_stack([m.p_cap[:, j], m.p_rod[:, j]]))
    if m.v is not None:
        names += [f"v_{a} [m/s]" for a in m.actuators]
        blocks.append(m.v)
    table = np.hstack(blocks)
    text = [f"# {k}: {v}\n" for k, v in m.metadata.items()]
    text.append(", ".join(names) + "\n")
    text += [", ".join(repr(float(x)) for x in row) + "\n" for row in table]
    try:
        with atomic_write(path, overwrite) as f:
            f.writelines(text)
    except OutputExistsError:
        raise _error(path, "file exists; pass overwrite=True to replace it") from None
    return path


@dataclass(frozen=True)
class _Column:
    """A header cell: Measurement field ('t', 'u', ...), actuator, name, unit, to SI."""

    kind: str
    actuator: str | None
    name: str
    unit: str
    scale: float


def _error(path, message, line=None, column=None) -> MeasurementError:
    """A MeasurementError located as "file, line n, column 'c': message".

    The location is also kept as its attributes ``path``, ``line`` and ``column``.
    """
    where = ", ".join(w for w in (str(path), line and f"line {line}",
                                  column and f"column '{column}'") if w)
    error = MeasurementError(f"{where}: {message}")
    error.path, error.line, error.column = path, line, column
    return error


def _read_lines(path) -> list[str]:
    """The lines of the file; errors for a missing, unreadable or empty file."""
    text = read_text(path, MeasurementError, "file")
    if not text or text.isspace():     # (no stripped copy of a large file)
        raise _error(path, "file is empty")
    # Only CR/LF end lines, so that line numbers are those of any text editor.
    return re.split(r"\r\n?|\n", text) if "\r" in text else text.split("\n")


def _preamble(path, lines) -> tuple[dict[str, str], int]:
    """Metadata of the '# key: value' lines, and the 1-based line number of the header."""
    metadata, seen = {}, {}
    for no, line in enumerate(lines, 1):
        if not line.strip():
            continue
        if not line.lstrip().startswith("#"):
            return metadata, no
        match = _METADATA.match(line.strip())
        if match:
            key = match["key"]
            if key in metadata:
                raise _error(path, f"metadata key '{key}' repeats line {seen[key]}",
                             line=no)
            metadata[key], seen[key] = match["value"], no
    raise _error(path, f"no header line: all {len(lines)} lines are comments or blank")


def _columns(path, header_no, header, actuators):
    """Parse and check the header: its columns and the actuators in result order."""
    if actuators is not None:
        actuators = tuple(actuators)
        bad = [a for a in actuators if not isinstance(a, str) or not _ACTUATOR.match(a)]
        if bad or not actuators or len(set(actuators)) != len(actuators):
            raise _error(path, f"expected actuators must be distinct names (a letter, "
                               f"then letters, digits or '_'), got {actuators}")
    cells = header.split(",")
    if _is_number(cells[0]):
        raise _error(path, "no header line: this line is data, but the first line that "
                           "is not a comment must name the columns", line=header_no)
    columns, first = [], {}
    for k, cell in enumerate(cells, 1):
        cell = cell.strip()
        if not cell:
            raise _error(path, f"header cell {k} is empty", line=header_no)
        match = _HEADER_CELL.match(cell)
        if not match or not match["unit"].strip():
            name = cell.split("[")[0].strip()
            raise _error(path, f"no unit in brackets in header cell '{cell}'; write it "
                               f"as '{name} [unit]'", line=header_no, column=name)
        name, unit = match["name"], match["unit"].strip()
        field_name, actuator, quantity = _classify(path, header_no, name)
        if actuators is not None and actuator is not None and actuator not in actuators:
            expected = ", ".join(f"'{a}'" for a in actuators)
            raise _error(path, f"column for actuator '{actuator}', which is not among "
                               f"the expected actuators {expected}",
                         line=header_no, column=name)
        allowed = UNITS[quantity]
        if unit not in allowed:
            raise _error(path, f"unit '{unit}' is not a {quantity} unit; allowed: "
                               f"{', '.join(allowed)}", line=header_no, column=name)
        if name in first:
            raise _error(path, f"column repeats header cell {first[name]}",
                         line=header_no, column=name)
        first[name] = k
        columns.append(_Column(field_name, actuator, name, unit, allowed[unit]))
    if "t" not in first:
        raise _error(path, "no time column 't [s]' in the header", line=header_no)
    order = actuators or tuple(dict.fromkeys(c.actuator for c in columns if c.actuator))
    if not order:
        raise _error(path, "no actuator columns (u_<actuator>, d_<actuator>) in the "
                           "header", line=header_no)
    # Required columns per actuator; optional ones per actuator and across actuators.
    for a in order:
        for prefix in ("u_", "d_"):
            if prefix + a not in first:
                raise _error(path, f"no column '{prefix}{a}' for actuator '{a}'",
                             line=header_no)
        for have, lack in (("p_cap_", "p_rod_"), ("p_rod_", "p_cap_")):
            if have + a in first and lack + a not in first:
                raise _error(path, f"pressure of one chamber only: no '{lack}{a}' to go "
                                   f"with '{have}{a}'; give both chambers or neither",
                             line=header_no, column=have + a)
    for prefix, what in (("p_cap_", "pressures"), ("v_", "velocities")):
        given = [a for a in order if prefix + a in first]
        if given and len(given) != len(order):
            missing = [a for a in order if a not in given]
            raise _error(path, f"{what} are given for {', '.join(given)} but not for "
                               f"{', '.join(missing)}; give them for every actuator or "
                               f"none", line=header_no)
    return columns, order


def _classify(path, header_no, name):
    """Field, actuator and quantity of a column name such as 'p_cap_lift'."""
    if name == "t":
        return "t", None, "time"
    for prefix, (field_name, quantity) in _KINDS.items():
        if name.startswith(prefix) and _ACTUATOR.match(name[len(prefix):]):
            return field_name, name[len(prefix):], quantity
    raise _error(path, "unknown column; expected t, u_<actuator>, d_<actuator>, "
                       "p_cap_<actuator>, p_rod_<actuator> or v_<actuator>",
                 line=header_no, column=name)


def _rows(path, lines, header_no, columns):
    """Parse the data rows into an (N, columns) array of file units, and their lines."""
    last = len(lines)
    while last > header_no and not lines[last - 1].strip():
        last -= 1                      # blank lines at the very end are not rows
    data = _parse_plain(lines[header_no:last], len(columns))
    if data is not None:
        return data, range(header_no + 1, last + 1)
    rows, line_nos = [], []
    for no in range(header_no + 1, last + 1):
        line = lines[no - 1]
        if not line.strip():
            raise _error(path, "blank line inside the data", line=no)
        if line.lstrip().startswith("#"):
            raise _error(path, "comment after the header; comments go before it",
                         line=no)
        cells = line.split(",")
        if len(cells) != len(columns):
            raise _error(path, f"{len(cells)} cells, but the header (line {header_no}) "
                               f"has {len(columns)} columns", line=no)
        rows.append([_number(path, no, c.name, cell) for c, cell in zip(columns, cells)])
        line_nos.append(no)
    return np.array(rows, dtype=float).reshape(len(rows), len(columns)), line_nos


#: Every byte a data block read by :func:`_parse_plain` may hold.
_PLAIN = b"0123456789+-.eE, \t\n"


def _parse_plain(rows: list[str], n_columns: int) -> np.ndarray | None:
    """The (N, n_columns) numbers of data rows written plainly, parsed by NumPy's C
    reader, or None for the cell-by-cell path to parse or locate the defect: any byte
    outside ASCII digits, signs, points, e/E, commas, spaces and tabs, a cell NumPy cannot
    read, a row of another length, a blank row, a number that is not finite. Over those
    bytes NumPy reads exactly the numbers :func:`~redyn.io.units.strict_float` reads."""
    if not rows:
        return None
    block = "\n".join(rows)
    try:
        if block.encode("ascii").translate(None, _PLAIN):
            return None
    except UnicodeEncodeError:
        return None
    try:
        data = np.loadtxt(rows, dtype=float, delimiter=",", comments=None, ndmin=2)
    except ValueError:
        return None
    if data.shape != (len(rows), n_columns) or not np.isfinite(data).all():
        return None                    # (NumPy skips blank rows: then fewer rows)
    return data


def _number(path, no, column, cell) -> float:
    """One finite number of a data cell."""
    text = cell.strip()
    if not text:
        raise _error(path, "empty cell (gap)", line=no, column=column)
    try:
        value = strict_float(text)
    except ValueError:
        raise _error(path, f"cannot read '{text}' as a number", line=no,
                     column=column) from None
    if not math.isfinite(value):
        raise _error(path, f"'{text}' is not a finite number (gap)", line=no,
                     column=column)
    return value


def _is_number(text) -> bool:
    """Whether a cell reads as a number."""
    try:
        strict_float(text)
    except ValueError:
        return False
    return True


def _check_time(path, t, line_nos, unit):
    """Times must strictly increase: name the offending line and the two times."""
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        what = "repeats" if t[i] == t[i - 1] else "is earlier than"
        raise _error(path, f"time t = {float(t[i])!r} {unit} {what} t = "
                           f"{float(t[i - 1])!r} {unit} on line {line_nos[i - 1]}; "
                           f"times must strictly increase",
                     line=line_nos[i], column="t")


def _frozen_array(value, name) -> np.ndarray:
    """A read-only float copy of value, which must be finite."""
    a = np.array(value, dtype=float)
    if not np.all(np.isfinite(a)):
        index = tuple(int(i[0]) for i in np.nonzero(~np.isfinite(a)))
        raise MeasurementError(f"{name} is not finite at index {index}: "
                               f"{float(a[index])}")
    a.flags.writeable = False
    return a
