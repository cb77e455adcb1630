"""Editing one element of a TOML array value in place (a centre of mass ``com = [x, y]``
or ``[x, y, z]``, a 3-D inertia tensor's I_zz), keeping the rest of its text.

The model writer (model_update.py) names a com coordinate "links.arm.com_y": the element
[1] of the field ``com`` of [links.arm]; a slewing machine's ``inertia = [[...], ...]``
tensor holds the planar "inertia" (about the plane's normal z) as its element [2][2].
"""

from __future__ import annotations

from typing import Mapping

from redyn.errors import InputError

#: Parameter kind -> (field, element) of the file: the com's coordinates, a slewing
#: machine's tensor entries (about the com; "inertia" itself is I_zz, [2][2]).
ELEMENTS = {"com_x": ("com", "[0]"), "com_y": ("com", "[1]"), "com_z": ("com", "[2]"),
            **{f"inertia_{k}": ("inertia", f"[{i}][{j}]") for k, (i, j) in
               {"xx": (0, 0), "yy": (1, 1), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}.items()}}
_TENSOR = (("xx", "xy", "xz"), ("xy", "yy", "yz"), ("xz", "yz", "zz"))


def element_path(element: str) -> tuple[int, ...]:
    """"[2][2]" -> (2, 2)."""
    return tuple(int(k) for k in element.strip("[]").split("]["))


def _items(text: str) -> list[tuple[int, int]] | None:
    """(start, end) of the top-level elements of the array ``text`` ("[a, [b, c], d]"),
    None if text is not one array."""
    text_s = text.rstrip()
    if not (text_s.startswith("[") and text_s.endswith("]")):
        return None
    spans, depth, start, quote = [], 0, None, None
    for i, ch in enumerate(text_s):
        if quote:
            quote = None if ch == quote else quote
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
            if depth == 1:
                start = i + 1
                continue
        elif ch in "]})":
            depth -= 1
            if depth == 0:
                if text_s[start:i].strip():
                    spans.append(_trim(text_s, start, i))
                if i != len(text_s) - 1:
                    return None
                return spans
        if depth == 1 and ch == ",":
            spans.append(_trim(text_s, start, i))
            start = i + 1
    return None


def _trim(text: str, a: int, b: int) -> tuple[int, int]:
    while a < b and text[a].isspace():
        a += 1
    while b > a and text[b - 1].isspace():
        b -= 1
    return a, b


def edit_element(text: str, path: tuple[int, ...], value: str) -> str | None:
    """The array text with its element at ``path`` replaced by ``value``, the rest (spacing,
    other elements, expressions) kept; None if text has no such element."""
    spans = _items(text)
    if spans is None or path[0] >= len(spans):
        return None
    a, b = spans[path[0]]
    if len(path) > 1:
        inner = edit_element(text[a:b], path[1:], value)
        if inner is None:
            return None
        value = inner
    return text[:a] + value + text[b:]


def _value(name: str, values: Mapping[str, float], current: Mapping[str, float], fmt):
    if name in values:
        return fmt(values[name])
    if name in current:
        return fmt(current[name])
    raise InputError(f"writing '{name.rsplit('.', 1)[0]}' as an array needs '{name}' too")


def whole_tensor(table: str, values: Mapping[str, float], current: Mapping[str, float],
                 fmt) -> str:
    """"[[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]" of ``table`` (a body whose
    file gives only the planar moment gets its full tensor written)."""
    rows = [", ".join(_value(f"{table}.inertia" if k == "zz" else f"{table}.inertia_{k}",
                             values, current, fmt) for k in row) for row in _TENSOR]
    return "[" + ", ".join(f"[{r}]" for r in rows) + "]"


def whole_com(table: str, values: Mapping[str, float], current: Mapping[str, float],
              fmt) -> str:
    """"[x, y]" (or "[x, y, z]" with a lateral offset being written) of the com of
    ``table`` ("links.arm", "payload"): the values being written, else the current ones
    (a com given as { r, angle } or as a payload's point is rewritten as the array)."""
    out = []
    for kind in ("com_x", "com_y") + (("com_z",) if f"{table}.com_z" in values else ()):
        name = f"{table}.{kind}"
        if name in values:
            out.append(fmt(values[name]))
        elif name in current:
            out.append(fmt(current[name]))
        else:
            raise InputError(f"writing the com of [{table}] as [x, y] needs '{name}' too")
    return f"[{', '.join(out)}]"
