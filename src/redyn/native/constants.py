"""Numbers of an expression as parameters, so that expressions of one form share code."""

from __future__ import annotations

import casadi as ca
import numpy as np


def lift_constants(expr: ca.SX, x: ca.SX) -> tuple[ca.SX, ca.SX, np.ndarray]:
    """(expr in x and c, c, values): every numeric constant of ``expr`` (an SX function of
    the symbols x) replaced by an entry of the new symbol vector c, whose values (k,) are
    returned, so that expressions of one form with other numbers (u = -4 + 0.5 sin(t) and
    u = -3 + 0.6 sin(t)) become the same function of (x, c) and share compiled code.
    Integers and numbers repeated within one expression are part of the form, as CasADi
    simplifies and shares them when it builds the expression (2 t becomes t + t, 1 t
    becomes t). Expressions that call other functions (tables) are returned unchanged
    (densified), with no c."""
    expr = ca.densify(expr)          # every entry stored: the outputs in their places
    f = ca.Function("lift", [x], [expr])
    ids = [f.instruction_id(k) for k in range(f.n_instructions())]
    if ca.OP_CALL in ids:
        return expr, ca.SX(0, 1), np.zeros(0)
    values = [f.instruction_constant(k) for k, op in enumerate(ids) if op == ca.OP_CONST]
    c = ca.SX.sym("c", len(values))
    w, out, j = [None] * f.sz_w(), [ca.SX(0)] * expr.numel(), 0
    for k, op in enumerate(ids):
        a, r = f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_CONST:
            w[r[0]], j = c[j], j + 1
        elif op == ca.OP_INPUT:
            w[r[0]] = x[a[1]]
        elif op == ca.OP_OUTPUT:
            out[r[1]] = w[a[0]]
        elif len(a) == 1:
            w[r[0]] = ca.SX.unary(op, w[a[0]])
        else:
            w[r[0]] = ca.SX.binary(op, w[a[0]], w[a[1]])
    return ca.reshape(ca.vertcat(*out), expr.shape), c, np.array(values, dtype=float)
