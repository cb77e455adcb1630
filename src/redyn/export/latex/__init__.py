"""The explicit equations of a machine in print (the paper's Appendices A-C).

``algebra``: SX expressions → canonical sums of terms, and their values; ``printer``: those
sums as LaTeX or plain text; ``equations``: the engine run on named masses, inertias and
gravity, as definitions (``explicit_equations(model).evaluate(q, qdot)`` gives their values);
``document``: the LaTeX document, the PNG and the files (``write_equations``).
"""

from redyn.export.latex.algebra import Algebra, Evaluator, Normalizer
from redyn.export.latex.document import equations_latex, key_equations_png, write_equations
from redyn.export.latex.equations import (
    Definition,
    ExplicitEquations,
    Section,
    explicit_equations,
)
from redyn.export.latex.printer import Piece, Printer, Style, latex_name, split_lines

__all__ = [
    "Algebra", "Evaluator", "Normalizer", "Piece", "Printer", "Style", "latex_name",
    "split_lines", "Definition", "ExplicitEquations", "Section", "explicit_equations",
    "equations_latex", "key_equations_png", "write_equations",
]
