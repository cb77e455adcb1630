"""Reading a machine from a TOML model file into a validated ``Mechanism``.

The file format is documented in docs/model-format.md; the built-in machines in
``redyn/models`` are examples. Every problem raises ``ModelFileError`` naming the file and
the dotted field (``actuators.lift.stroke``). Units are converted here and nowhere else.

A model file is a joint graph (``io.graphfile``): links, the pins and other joints of
``[topology]``, cylinders by their pins, coordinates as pin angles. The legacy form of
earlier versions (links with a ``joint`` and an ``angle`` linear in q, ``[loops]``) is
refused with a message that says what to write instead.
"""

from __future__ import annotations

from pathlib import Path

from redyn.io.graphfile import read_graph_model
from redyn.io.reader import Reader, Table, load_toml
from redyn.mechanics.mechanism import Mechanism

LEGACY = (
    "the legacy form of model files (links with 'joint' and 'angle', cylinders with "
    "'barrel_pivot' and 'rod_eye', [loops]) is no longer read; write the joint-graph form "
    "(docs/model-format.md): give each link the points of its pins (its joint included), "
    "list the pins in [topology] revolute = [[body, point, body, point], ...] (\"ground\" "
    "and a fixed point for the frame), make each coordinate a pin angle ([coordinates.NAME] "
    "pin = [body, body], angle = \"absolute\" or \"relative\"), pin each cylinder by base = "
    "{ body, point } and eye = { body, point }, and drop [loops]: a link that duplicates a "
    "side of a parallelogram goes in [topology] redundant, a body rigid with another in "
    "[topology] weld; [modules] list links = [...] or actuator = \"...\" without 'kind' "
    "(the built-in files are examples)"
)


def _legacy_field(data: dict) -> str | None:
    """The first field of the legacy form in a parsed file, or None."""
    for name, link in (data.get("links") or {}).items():
        for k in ("joint", "angle"):
            if isinstance(link, dict) and k in link:
                return f"links.{name}.{k}"
    for name, act in (data.get("actuators") or {}).items():
        for k in ("barrel_pivot", "rod_eye"):
            if isinstance(act, dict) and k in act:
                return f"actuators.{name}.{k}"
    return "loops" if "loops" in data else None


def read_model(path: str | Path) -> Mechanism:
    """Parse and validate a model file; raise ModelFileError naming file and field."""
    path = str(path)
    data = load_toml(path)
    r = Reader(path)
    top = Table(r, data, "")
    if "topology" not in data:
        legacy = _legacy_field(data) if isinstance(data, dict) else None
        if legacy is not None:
            raise r.error(LEGACY, legacy)
    return read_graph_model(r, top)
