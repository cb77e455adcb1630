"""Sines and cosines of constructed angles, as algebra: a C-generation pass.

A closed-form linkage computes its angles with atan2, acos and asin (a dyad's law of
cosines, a link's direction) and then takes their sines and cosines for J, H, M, C and
G. ``polar(f)`` rebuilds an SX function with every sin θ, cos θ and tan θ whose angle is
built by +, -, negation and doubling from atan2, acos, asin and constants replaced by the
exact identities

    cos atan2(y, x) = x / r,  sin atan2(y, x) = y / r,  r = sqrt(x² + y²);
    cos acos c = c,           sin acos c = sqrt((1 - c)(1 + c));   (asin likewise)
    cos(a ± b) = cos a cos b ∓ sin a sin b,  sin(a ± b) = sin a cos b ± cos a sin b,

so that each costs a few multiplications instead of a call into libm (the forging
manipulator's right-hand side keeps none of its 14 trigonometric calls, the excavator's
none of its 25; ``ode_pair`` applies it). The angles themselves stay where they are used
as angles. Where an angle is undefined the rewritten form is not finite, and the
integrator says so: acos or asin of a number outside [-1, 1] (NaN, as before) and
atan2(0, 0) (which returns 0 for a direction that does not exist: now NaN, not cos 1 and
sin 0). r overflows only for coordinates beyond 1e154, far outside any machine's.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

_SUM = {ca.OP_ADD: 1.0, ca.OP_SUB: -1.0}


def polar(f: ca.Function) -> ca.Function:
    """f with the sines and cosines of its constructed angles as algebra (same inputs,
    outputs and names); f itself when it is not an SX function or has no such term."""
    if not f.is_a("SXFunction") or any(f.instruction_id(k) == ca.OP_CALL
                                        for k in range(f.n_instructions())):
        return f                       # (a call node, a table's lookup: left as it is)
    ins = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = [ca.SX(f.sparsity_out(i)) for i in range(f.n_out())]
    w: list = [None] * f.sz_w()
    cs: dict[int, tuple] = {}          # work index -> (cos, sin) of the angle it holds
    rewritten = 0
    for k in range(f.n_instructions()):
        op, i, o = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_OUTPUT:
            outs[o[0]].nz[o[1]] = w[i[0]]
            continue
        angle = None
        if op == ca.OP_INPUT:
            value = ins[i[0]].nz[i[1]]
        elif op == ca.OP_CONST:
            number = f.instruction_constant(k)
            value, angle = ca.SX(number), (ca.SX(ca.cos(number)), ca.SX(ca.sin(number)))
        else:
            args, tags = [w[j] for j in i], [cs.get(j) for j in i]
            if op in (ca.OP_SIN, ca.OP_COS, ca.OP_TAN) and tags[0] is not None:
                c, s = tags[0]
                value = s if op == ca.OP_SIN else c if op == ca.OP_COS else s / c
                rewritten += 1
            else:
                value = (ca.SX.unary(op, args[0]) if len(i) == 1
                         else ca.SX.binary(op, args[0], args[1]))
                angle = _angle(op, args, tags)
        w[o[0]] = value
        if angle is None:
            cs.pop(o[0], None)
        else:
            cs[o[0]] = angle
    if not rewritten:
        return f
    return ca.Function(f.name(), ins, outs, f.name_in(), f.name_out())


def _angle(op: int, args: list, tags: list) -> tuple | None:
    """(cos, sin) of the angle op(*args) when it is one of the constructed kinds (tags:
    the arguments' own (cos, sin) or None), else None."""
    if op == ca.OP_ATAN2:
        y, x = args
        r = ca.sqrt(x * x + y * y)
        return x / r, y / r
    if op in (ca.OP_ACOS, ca.OP_ASIN):
        a = args[0]       # (outside [-1, 1] both are NaN, as acos and asin themselves)
        a = ca.if_else(ca.fabs(a) <= 1, a, np.nan)
        root = ca.sqrt((1 - a) * (1 + a))
        return (a, root) if op == ca.OP_ACOS else (root, a)
    if op in _SUM and tags[0] is not None and tags[1] is not None:
        (ca_, sa), (cb, sb), sign = tags[0], tags[1], _SUM[op]
        return ca_ * cb - sign * sa * sb, sa * cb + sign * ca_ * sb
    if op == ca.OP_NEG and tags[0] is not None:
        c, s = tags[0]
        return c, -s
    if op == ca.OP_TWICE and tags[0] is not None:
        c, s = tags[0]
        return c * c - s * s, 2 * s * c
    return None
