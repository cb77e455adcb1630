"""What the printed equations are made of: a definition (one named equation) and a section
of them (export/latex/equations.py builds them, document.py prints them)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Definition:
    """One printed equation: ``lhs = poly``; ``id`` names its value for later equations."""

    id: str
    latex: str
    poly: dict
    grouping: str = ""        # how to print: "parameters", "denominator" or ""
    expand: str = ""          # the atom this definition names (printed in full here)


@dataclass
class Section:
    """A section of the document: a title, an introduction (LaTeX) and its definitions."""

    title: str
    intro: str
    definitions: list[Definition] = field(default_factory=list)
    kind: str = ""            # "module", "merged", "notation"
