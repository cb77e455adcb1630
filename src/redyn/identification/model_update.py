"""Writing identified values back into a copy of the model file (the input is never
overwritten).

With base parameters fitted (``identify(fit=["base", ...])``) the file gets every body's
named inertial parameters: the point nearest to the prior with masses > 0 and inertias
≥ 0 whose base parameters are the fitted ones (those ``which`` selects; the prior's for
the others) — any such point has the same dynamics (base_fit.consistent_point).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Mapping

import numpy as np

from redyn.errors import InputError, refuse_existing
from redyn.identification.base_fit import BaseMap, consistent_point, is_base
from redyn.identification.identify import IdentificationResult
from redyn.identification.inline_values import (
    ELEMENTS,
    edit_element,
    element_path,
    whole_com,
    whole_tensor,
)
from redyn.identification.spool_update import with_spool
from redyn.io.files import write_text
from redyn.io.load import as_model
from redyn.mechanics.model import Model
from redyn.plant.system import (
    hydraulic_parameters,
)
from redyn.mechanics.inertial import inertial_parameters

# -- outputs -------------------------------------------------------------------------------
_TABLE = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")


def _format(value: float) -> str:
    """The shortest text that reads back as exactly ``value`` (the written model is the
    fitted one, to the last bit)."""
    return repr(float(value))


def _place(name: str) -> tuple[str, str, str | None]:
    """(table, key, inline field or None) of a parameter in the file: "lift.leakage" ->
    ("actuators.lift", "leakage", None), "lift.valve.PA.area" -> ("actuators.lift.valve",
    "PA", "area"), "fluid.density" -> ("hydraulics.fluid", "density", None); an element of
    an array (``inline_values.ELEMENTS``): "links.arm.com_y" -> ("links.arm", "com", "[1]")."""
    parts = name.split(".")
    if parts[0] in ("links", "payload"):                  # [links.NAME] mass, [payload] mass
        return ".".join(parts[:-1]), *ELEMENTS.get(parts[-1], (parts[-1], None))
    if len(parts) == 3 and parts[1] in ("barrel", "rod"):  # barrel = { mass = .. }
        return f"actuators.{parts[0]}", parts[1], parts[2]
    if parts[0] in ("fluid", "supply"):                   # [hydraulics.fluid], ...supply]
        return f"hydraulics.{parts[0]}", ".".join(parts[1:]), None
    if len(parts) == 1:
        return "hydraulics", name, None
    if len(parts) == 4 and parts[1] == "valve":           # an edge's inline table
        return f"actuators.{parts[0]}.valve", parts[2], parts[3]
    return "actuators." + ".".join(parts[:-1]), parts[-1], None


_VALUE = r"(\"[^\"\n]*\"|'[^'\n]*'|[^#\s][^#\r\n]*?)"


def _edit_inline(line: str, field: str, value: str) -> str | None:
    """The line ``KEY = { ..., field = old, ... }  # comment`` with field's value replaced
    (or the field added before the closing brace), the rest kept; None if not inline."""
    m = re.match(r"^([^=]*=[ \t]*\{)([^{}]*)(\}.*)$", line, re.S)
    if not m:
        return None
    body = m.group(2)
    fm = re.search(rf"(^|,)([ \t]*{re.escape(field)}[ \t]*=[ \t]*)"
                   r"(\"[^\"\n]*\"|'[^'\n]*'|\[[^\]]*\]|[^,}]*?)([ \t]*)(?=,|$)", body)
    if fm:
        body = body[:fm.start(3)] + value + body[fm.end(3):]
    else:
        stripped = body.rstrip()
        body = (f"{stripped}, {field} = {value} " if stripped.strip()
                else f" {field} = {value} ")
    return m.group(1) + body + m.group(3)


def _new_value(name: str, table: str, key: str, element: str | None, old: str,
               values: Mapping[str, float], current: Mapping[str, float]) -> str | None:
    """The text replacing ``old`` (a field's value) to write ``name``: the number, or the
    array with one element changed (a com coordinate, a 3-D tensor's I_zz), or a com
    written as { r, angle } rewritten as [x, y]; None if it cannot be written there."""
    new = _format(values[name])
    array = old.lstrip().startswith("[")
    if element is not None and key == "inertia":     # a tensor entry, both if off-diagonal
        i, j = element_path(element)
        if not array:
            return whole_tensor(table, values, current, _format)
        edited = edit_element(old, (i, j), new)
        return edited if edited is None or i == j else edit_element(edited, (j, i), new)
    if element is not None:                          # com = [x, y] or [x, y, z]
        edited = edit_element(old, element_path(element), new) if array else None
        return edited if edited is not None else whole_com(table, values, current, _format)
    if key == "inertia" and array:                   # a tensor: I_zz
        return edit_element(old, (2, 2), new)
    return new


def updated_model_text(text: str, values: Mapping[str, float], source: str = "",
                       notes: Mapping[str, str] | None = None,
                       current: Mapping[str, float] | None = None) -> str:
    """The model file ``text`` with ``values`` ({"lift.leakage": SI value, "bulk_modulus":
    ..., "lift.valve.PA.area": ...}) written into their fields: [actuators.<name>] and its
    [valve] (an edge's field inside its inline table ``PA = { area = ..., ... }``) and
    [counterbalance], [hydraulics] and its [fluid], [supply]. Each changed line keeps its
    comment and the rest of the line; ``notes`` adds a comment per name. A field left at
    its default is added to its table (or inline table). Raises InputError naming the
    parameter when its table (or the edge's inline table) is not in the file.

    Inertial parameters (mechanics/inertial.py) are written as the file states them: a
    mass, an inertia about the com (a 3-D tensor's I_zz), a com coordinate as its element
    of ``com = [x, y]`` or ``[x, y, z]`` (a slewing machine's "payload.com_z" its z; a
    payload placed at a point is given com = [x, y(, z)] instead: with
    ``current``, the inertial parameters' present values, for the coordinate not written)."""
    now = current or {}
    lines = text.splitlines(keepends=True)
    place = {name: _place(name) for name in values}
    headers = {re.sub(r"\s+", "", m.group(1)).replace('"', "") for m in map(_TABLE.match, lines)
               if m}
    for name, (table, key, inline) in list(place.items()):
        if (inline is not None and not inline.startswith("[")
                and f"{table}.{key}" in headers):                # [actuators.lift.valve.PA]
            place[name] = (f"{table}.{key}", inline, None)
    found, current, last_line = set(), "", {}
    for i, line in enumerate(lines):
        m = _TABLE.match(line)
        if m and not line.lstrip().startswith("[["):
            current = re.sub(r"\s+", "", m.group(1)).replace('"', "")
            last_line[current] = i
            continue
        if line.strip() and not line.lstrip().startswith("#") and current in last_line:
            last_line[current] = i
        for name, (table, key, inline) in place.items():
            if table != current:
                continue
            element = inline if inline is not None and inline.startswith("[") else None
            if element is not None:
                inline = None
            km = re.match(rf"^([ \t]*{re.escape(key)}[ \t]*=[ \t]*)" + _VALUE +
                          r"([ \t]*)(#[^\r\n]*)?(\r?\n?)$", lines[i])
            if not km and element is not None and table == "payload":   # point = "N"
                km = re.match(r"^([ \t]*)point[ \t]*=[ \t]*" + _VALUE +
                              r"([ \t]*)(#[^\r\n]*)?(\r?\n?)$", lines[i])
                if km:
                    note = (notes or {}).get(name)
                    lines[i] = (f"{km.group(1)}com = {whole_com(table, values, now, _format)}"
                                f"  # was point = {km.group(2)}" + (f"; {name[8:]} {note}"
                                                                   if note else "") + km.group(5))
                    found.add(name)
                    continue
            if not km:
                continue
            new_value = (_format(values[name]) if inline is not None else
                         _new_value(name, table, key, element, km.group(2), values, now))
            if new_value is None:
                continue
            comment = km.group(4) or ""
            note = (notes or {}).get(name)
            if note:
                if element is not None:
                    note = f"{name.rsplit('.', 1)[1]} {note}"
                comment = (comment + "  " if comment else "# ") + note
            if inline is not None:
                edited = _edit_inline(km.group(1) + km.group(2), inline, new_value)
                if edited is None:
                    continue
                lines[i] = edited + (km.group(3) or " " if comment else "") + comment + km.group(5)
                found.add(name)
                continue
            pad = km.group(3) or (" " if comment else "")
            if comment and len(new_value) < len(km.group(2)):
                pad += " " * (len(km.group(2)) - len(new_value))
            lines[i] = (km.group(1) + new_value + (pad if comment else "") + comment
                        + km.group(5))
            found.add(name)
    added: dict[int, list[str]] = {}
    missing = [(name, f"'{key} = {{ ... }}' in table [{table}]" if inline is not None
                else f"table [{table}]")
               for name, (table, key, inline) in place.items()
               if name not in found and ((inline is not None and not inline.startswith("["))
                                         or table not in last_line)]
    if missing:            # every parameter that cannot be written, in one message
        raise InputError(f"{source or 'the model file'}: cannot find " + "; ".join(
            f"{what} to write '{name}'" for name, what in missing))
    for name, (table, key, inline) in place.items():
        if name in found:
            continue
        note = (notes or {}).get(name)
        text_value = (_format(values[name]) if inline is None else
                      whole_tensor(table, values, now, _format) if key == "inertia" else
                      whole_com(table, values, now, _format))
        line = f"{key} = {text_value}" + (f"  # {note}" if note else "") + "\n"
        if line not in added.get(last_line[table], []):
            added.setdefault(last_line[table], []).append(line)
    for i in sorted(added, reverse=True):
        if not lines[i].endswith("\n"):
            lines[i] += "\n"
        lines[i + 1:i + 1] = added[i]
    return "".join(lines)


def check_writable(model: Model, names, source: str = "") -> None:
    """Raise InputError naming every one of the parameters ``names`` that could not be
    written back into the model file (before a fit, so that it fails early)."""
    model = as_model(model)
    path = Path(model.mechanism.source)
    nominal = {**hydraulic_parameters(model.mechanism), **inertial_parameters(model.mechanism)}
    if "base" in names:          # base parameters write every body's (not the payload's)
        names = [*names, *(n for n in inertial_parameters(model.mechanism)
                           if not n.startswith("payload."))]
    updated_model_text(path.read_text(encoding="utf-8"),
                       {n: nominal[n] for n in names if n in nominal}, source or str(path),
                       current=inertial_parameters(model.mechanism))


def base_point(result: IdentificationResult, model, which: str = "all") -> dict[str, float]:
    """The named inertial parameters of fitted base parameters (a result of
    ``identify(fit=["base", ...])``), as ``write_model`` writes them and as
    ``simulate(parameters=...)`` takes them: the point nearest to the prior with masses
    > 0 and inertias ≥ 0 (base_fit.consistent_point) whose β are the fitted ones (those
    ``which`` selects: "all", "determined", "identifiable"; the prior's for the others,
    on a slewing machine those nearest to the prior that rigid bodies allow)."""
    chosen = {"determined": result.determined_parameters,
              "identifiable": result.identified_parameters, "all": result.parameters}[which]
    bm = BaseMap.of(as_model(model), result.base_prior)
    beta = np.array([chosen.get(n, b) for n, b in zip(bm.names, bm.beta0)])
    if bm.mech.slew is not None:
        # A slewing machine's β mix less freely (a cylinder's axial moments are the small
        # difference of two large combinations): fitted β with the prior's for the others
        # may have no rigid bodies; only the chosen ones are held, the others the
        # consistent point's nearest to the prior (the data do not fix them).
        return consistent_point(bm, beta, result.base_prior,
                                [n in chosen for n in bm.names])
    return consistent_point(bm, beta, result.base_prior)


def write_model(result: IdentificationResult, path, model: Model | str | None = None,
                overwrite: bool = False, which: str = "all") -> Path:
    """Write a copy of the model file with the identified values; return its path.

    The original text is kept, comments included; only the identified fields change,
    each with a comment giving the nominal value, the standard error and whether the data
    determine it. which: "all" (default: the least-squares optimum as a whole, the model
    that best fits the data), "determined" (only the parameters the data determine; the
    others keep their file values) or "identifiable" (only those within the tolerance). Never
    writes over the model file itself, nor (unless ``overwrite``) over any file. The
    written file is read back and checked.
    """
    from redyn.io.modelfile import read_model

    source = Path(result.model_source if model is None else as_model(model).mechanism.source)
    path = Path(path)
    if path.resolve() == source.resolve():
        raise InputError(f"{path} is the model file itself; write the identified model "
                         "to another file")
    refuse_existing([path], overwrite)
    choices = {"determined": result.determined_parameters,
               "identifiable": result.identified_parameters, "all": result.parameters}
    if which not in choices:
        raise InputError(f"which must be one of {', '.join(choices)}, got {which!r}")
    values = {n: v for n, v in choices[which].items() if not is_base(n)}
    notes = {}
    if result.combinations:     # base parameters: the consistent point nearest the prior
        values.update(base_point(result, model or str(source), which))
        notes.update(dict.fromkeys(
            [n for n in values if n not in result.names],
            "from the fitted base parameters (the consistent point nearest to the prior, "
            "identification/base_fit.py)"))
    for i, n in enumerate(result.names):
        if n in values:
            quality = ("identifiable" if result.identifiable[i] else "determined"
                       if result.determined[i] else "NOT determined by the data")
            notes[n] = (f"identified, {quality} (nominal {result.nominal[i]:.4g}, "
                        f"std error {result.std_errors[i]:.2g})")
    text = source.read_text(encoding="utf-8")
    header = (f"# Identified by redyn from {result.measurement_source or 'a measurement'}: "
              f"{len(values)} parameters written\n# ({int(result.determined.sum())} "
              f"of {len(result.names)} determined by the data, "
              f"{int(result.identifiable.sum())} to ±{100 * result.tolerance:g} %; "
              f"χ²/dof {result.chi2_per_dof:.3f}). Original: {source}\n")
    new = updated_model_text(text, values, str(source), notes,
                             current=inertial_parameters(as_model(model or str(source)).mechanism))
    renames = {}
    if result.spool is not None:        # the written model is the fitted one
        omega, zeta = result.spool
        new, renames = with_spool(new, as_model(model or str(source)).actuator_names,
                                  result.spool, str(source))
        header += (f"# Every valve with the spool the fit used: second order, "
                   f"{omega / (2 * math.pi):.6g} Hz, damping {zeta:.6g}.\n")
    write_text(path, header + new, overwrite)
    mech = read_model(path)
    written = {**hydraulic_parameters(mech), **inertial_parameters(mech)}
    for n, v in values.items():
        got = written[renames.get(n, n)]
        if not math.isclose(got, v, rel_tol=1e-12, abs_tol=1e-15 * (n.endswith("com")
                                                                   or "com_" in n)):
            raise InputError(f"{path}: '{n}' reads back as {got!r}, not {v!r}")
    if result.spool is not None:
        for a, act in mech.actuators.items():
            v = act.hydraulics.valve
            if v is None or v.data.get("spool_order") != 2 or not math.isclose(
                    v.values["spool_bandwidth"] * 2 * math.pi, result.spool[0], rel_tol=1e-8):
                raise InputError(f"{path}: the valve of '{a}' does not read back with the "
                                 "spool the fit used")
    return path
