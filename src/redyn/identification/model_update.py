"""Writing identified values back into a copy of the model file (the input is never
overwritten).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Mapping

from redyn.errors import InputError, refuse_existing
from redyn.identification.identify import IdentificationResult
from redyn.io.files import write_text
from redyn.io.load import as_model
from redyn.mechanics.model import Model
from redyn.plant.system import (
    hydraulic_parameters,
)

# -- outputs -------------------------------------------------------------------------------
_TABLE = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")


def _format(value: float) -> str:
    return repr(float(f"{value:.7g}"))


def updated_model_text(text: str, values: Mapping[str, float], source: str = "",
                       notes: Mapping[str, str] | None = None) -> str:
    """The model file ``text`` with ``values`` ({"lift.leakage": SI value, "bulk_modulus":
    ..., "lift.counterbalance.setting": ...}) written into their fields: [actuators.<name>],
    [actuators.<name>.counterbalance] or [hydraulics]. Each changed line
    keeps its comment; ``notes`` adds a comment per name. Raises InputError when a field
    is not written as ``key = value`` in its table."""
    lines = text.splitlines(keepends=True)
    table_of = {}
    for name in values:
        if "." in name:
            act, key = name.rsplit(".", 1)
            table_of[name] = (f"actuators.{act}", key)
        else:
            table_of[name] = ("hydraulics", name)
    found = set()
    current = ""
    for i, line in enumerate(lines):
        m = _TABLE.match(line)
        if m and not line.lstrip().startswith("[["):
            current = re.sub(r"\s+", "", m.group(1)).replace('"', "")
            continue
        for name, (table, key) in table_of.items():
            if table != current:
                continue
            km = re.match(rf"^([ \t]*{re.escape(key)}[ \t]*=[ \t]*)"
                          rf"(\"[^\"\n]*\"|'[^'\n]*'|[^#\s][^#\r\n]*?)([ \t]*)(#[^\r\n]*)?"
                          rf"(\r?\n?)$", line)
            if not km:
                continue
            comment = km.group(4) or ""
            note = (notes or {}).get(name)
            if note:
                comment = (comment + "  " if comment else "# ") + note
            new_value = _format(values[name])
            pad = km.group(3) or (" " if comment else "")
            if comment and len(new_value) < len(km.group(2)):
                pad += " " * (len(km.group(2)) - len(new_value))
            lines[i] = (km.group(1) + new_value + (pad if comment else "") + comment
                        + km.group(5))
            found.add(name)
    missing = [n for n in values if n not in found]
    if missing:
        table, key = table_of[missing[0]]
        raise InputError(f"{source or 'the model file'}: cannot find the line "
                         f"'{key} = ...' in table [{table}] to write '{missing[0]}'")
    return "".join(lines)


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
    values = choices[which]
    notes = {}
    for i, n in enumerate(result.names):
        if n in values:
            quality = ("identifiable" if result.identifiable[i] else "determined"
                       if result.determined[i] else "NOT determined by the data")
            notes[n] = (f"identified, {quality} (nominal {result.nominal[i]:.4g}, "
                        f"std error {result.std_errors[i]:.2g})")
    text = source.read_text(encoding="utf-8")
    header = (f"# Identified by redyn from {result.measurement_source or 'a measurement'}: "
              f"{len(values)} hydraulic parameters written\n# ({int(result.determined.sum())} "
              f"of {len(result.names)} determined by the data, "
              f"{int(result.identifiable.sum())} to ±{100 * result.tolerance:g} %; "
              f"χ²/dof {result.chi2_per_dof:.3f}). Original: {source}\n")
    new = header + updated_model_text(text, values, str(source), notes)
    write_text(path, new, overwrite)
    written = hydraulic_parameters(read_model(path))
    for n, v in values.items():
        got = written[n]
        if not math.isclose(got, v, rel_tol=1e-6, abs_tol=0.0):
            raise InputError(f"{path}: '{n}' reads back as {got!r}, not {v!r}")
    return path
