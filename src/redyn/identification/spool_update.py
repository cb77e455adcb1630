"""Writing the valve spool an identification used into a copy of the model file, so the
written model is the fitted one (issue 22): ``identify --spool-frequency 8`` fits with a
second-order spool on every cylinder (``SystemOptions(spool=...)``), and the identified
file must say so.

Each cylinder's ``[actuators.NAME.valve]`` gets ``spool = "second_order"``,
``spool_bandwidth`` (Hz) and ``spool_damping``, replacing any spool it had. A cylinder with
the paper's valve written on it (``valve_gain``, ``deadband``, ``gmax_cap``, ``gmax_rod`` in
``[actuators.NAME]``) gets the same valve as a ``kind = "pressure_compensated"`` table (the
same equations, the only place a spool can be written), with ``[hydraulics]``'
``compensator_dp`` and ``flow_gain_polynomial`` copied into it; those two leave
``[hydraulics]`` once no cylinder has the valve written on it. The parameters moved are
renamed accordingly (``lift.deadband`` -> ``lift.valve.deadband``, ``compensator_dp`` ->
``lift.valve.compensator_dp``).
"""

from __future__ import annotations

import math
import re

from redyn.errors import InputError

ON_CYLINDER = ("valve_gain", "deadband", "gmax_cap", "gmax_rod")
FROM_CIRCUIT = ("compensator_dp", "flow_gain_polynomial")
SPOOL_KEYS = ("spool", "spool_bandwidth", "spool_damping")
_HEADER = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")


def _tables(lines: list[str]) -> dict[str, tuple[int, int]]:
    """table name -> (header line, index past its last content line); "" the top."""
    out, current, start = {}, "", -1
    for i, line in enumerate(lines):
        m = _HEADER.match(line)
        if m and not line.lstrip().startswith("[["):
            current, start = re.sub(r"\s+", "", m.group(1)).replace('"', ""), i
            out[current] = (start, i + 1)
        elif line.strip() and not line.lstrip().startswith("#"):
            out[current] = (out.get(current, (start, 0))[0], i + 1)
    return out


def _key_line(lines, span, key) -> int | None:
    head, end = span
    for i in range(head + 1, end):
        if re.match(rf"^\s*{re.escape(key)}\s*=", lines[i]):
            return i
    return None


def _spool_lines(frequency_hz: float, damping: float) -> list[str]:
    return ['spool = "second_order"             # the spool the identification used\n',
            f'spool_bandwidth = "{float(f"{frequency_hz:.9g}")!r} Hz"\n',
            f"spool_damping = {float(f'{damping:.9g}')!r}\n"]


def with_spool(text: str, actuators, spool: tuple[float, float], source: str = ""
               ) -> tuple[str, dict[str, str]]:
    """(the model file ``text`` with every cylinder's valve given the second-order spool
    ``spool`` = (ω rad/s, ζ), {old parameter name: new name} of the moved fields)."""
    omega, zeta = spool
    if not (math.isfinite(omega) and omega > 0 and math.isfinite(zeta) and zeta >= 0):
        raise InputError(f"a spool needs a positive frequency and a damping ≥ 0, got {spool}")
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
    renames: dict[str, str] = {}
    inserts: list[tuple[int, list[str]]] = []
    removed: set[int] = set()
    tables = _tables(lines)
    circuit = tables.get("hydraulics")
    circuit_lines = {k: _key_line(lines, circuit, k) for k in FROM_CIRCUIT} if circuit else {}
    converted = 0
    for name in actuators:
        valve = tables.get(f"actuators.{name}.valve")
        if valve is not None:
            for k in SPOOL_KEYS:
                i = _key_line(lines, valve, k)
                if i is not None:
                    removed.add(i)
            inserts.append((valve[1], _spool_lines(omega / (2 * math.pi), zeta)))
            continue
        table = tables.get(f"actuators.{name}")
        if table is None:
            raise InputError(f"{source or 'the model file'}: cannot find table "
                             f"[actuators.{name}] to write the spool the fit used")
        body = []
        for k in ON_CYLINDER:
            i = _key_line(lines, table, k)
            if i is not None:
                body.append(lines[i])
                removed.add(i)
                renames[f"{name}.{k}"] = f"{name}.valve.{k}"
        for k, i in circuit_lines.items():
            if i is not None:
                body.append(lines[i])
                if k == "compensator_dp":
                    renames.setdefault(k, f"{name}.valve.{k}")
        converted += 1
        inserts.append((table[1], ["\n", f"[actuators.{name}.valve]          # the paper's "
                                   "valve, with the spool the identification used\n",
                                   'kind = "pressure_compensated"\n', *body,
                                   *_spool_lines(omega / (2 * math.pi), zeta)]))
    if converted:        # no cylinder keeps the paper's valve written on it
        removed |= {i for i in circuit_lines.values() if i is not None}
    out, at = [], {}
    for i, block in inserts:
        at.setdefault(i, []).extend(block)
    for i, line in enumerate(lines):
        if i in at:
            out += at.pop(i)
        if i not in removed:
            out.append(line)
    for i in sorted(at):
        out += at[i]
    return "".join(out), renames
