"""Named intermediate quantities: long square roots, denominators and functions printed once.

A dyad's closed form nests square roots and quotients (the inner pin's law of cosines, the
inverse of G_own), and the algebra keeps each such sum as one atom, printed in full wherever
it occurs: a Hessian entry of the excavator's bucket-cylinder module ran to 40 000 characters
of repeated roots. ``name_intermediates`` gives every atom whose printed form is longer than
``LIMIT`` characters a name ρ_k, defined once, just before the first equation that uses it
(its own sum in terms of the names before it); the equations then read in ρ_k. A long
argument of a function (an atan2's) is named the same way, so that the function prints as
atan2(ρ_k, ρ_l) and its arguments, being sums, break into lines. The values do not change:
ρ_k is defined as the very sum (or function) it stands for.
"""

from __future__ import annotations

from redyn.export.latex.definitions import Definition
from redyn.export.latex.printer import Style

LIMIT = 60      # LaTeX characters of an atom printed in full above which it gets a name


def name_intermediates(eq, limit: int = LIMIT) -> int:
    """Name the long atoms of the equations ``eq`` (ExplicitEquations) in place, section by
    section; returns how many were named."""
    alg, printer, st = eq.alg, eq.printer, Style("latex")
    count = [0]

    def name(poly: dict, out: list, expand: str = "") -> str:
        count[0] += 1
        k = count[0]
        id, latex = f"rho_{k}", f"\\rho_{{{k}}}"
        alg.symbol(id, latex)
        eq.order.setdefault(id, len(eq.order))
        out.append(Definition(id, latex, poly, expand=expand))
        return id

    def visit_poly(p: dict, out: list) -> None:
        for mono, _ in p:
            for a, _ in mono:
                visit_atom(a, out)

    def visit_atom(a: str, out: list, top: bool = False) -> None:
        atom = alg.atoms[a]
        if atom.kind == "sym" or a in printer.alias:
            return
        for arg in atom.args:
            visit_poly(arg, out)
        if atom.kind == "func" and atom.fn != "pow":
            for i, arg in enumerate(atom.args):
                if (a, i) not in printer.arg_alias and len(arg) > 1 and \
                        len(printer.poly(arg, st)) > limit:
                    printer.arg_alias[a, i] = name(arg, out)
        if top or len(printer.atom(a, st)) <= limit:
            return
        if atom.kind == "group":        # ρ_k is the sum; the atom prints as ρ_k^e
            printer.alias[a] = name(atom.args[0], out)
        else:                           # ρ_k is fn(args) itself
            printer.alias[a] = name(alg.atom_poly(a), out, expand=a)

    for sec in eq.sections:
        defs = []
        for d in sec.definitions:
            named: list = []
            # φ = atan2(…) − β: the definition itself names its atoms (their arguments may
            # still get names)
            top = len(d.poly) <= 2
            for mono, _ in d.poly:
                for a, _ in mono:
                    visit_atom(a, named, top)
            defs += named + [d]
        sec.definitions = defs
    return count[0]
