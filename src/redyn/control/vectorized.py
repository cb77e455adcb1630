"""Scalar CasADi SX functions evaluated on many points at once by NumPy.

``vectorized(f)`` reads f's algorithm (one SX input, scalar or dense outputs) and returns
g(t (N,)) -> [output (N,) per output element], evaluating each instruction once on the
whole array — a reference expression over 12 001 samples in a few tens of µs per
instruction, where CasADi's virtual machine maps it point by point (6 ms to build the map
and 6 ms to run it per cylinder). None when f uses an operation not listed here (the
caller falls back to CasADi's map). Same IEEE arithmetic; NumPy's transcendental
functions may differ from libm's in the last bit.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

_UNARY = {"OP_NEG": np.negative, "OP_EXP": np.exp, "OP_LOG": np.log, "OP_SQRT": np.sqrt,
          "OP_SQ": np.square, "OP_TWICE": lambda x: 2 * x, "OP_SIN": np.sin,
          "OP_COS": np.cos, "OP_TAN": np.tan, "OP_ASIN": np.arcsin, "OP_ACOS": np.arccos,
          "OP_ATAN": np.arctan, "OP_NOT": lambda x: (x == 0).astype(float),
          "OP_FLOOR": np.floor, "OP_CEIL": np.ceil, "OP_FABS": np.fabs, "OP_SIGN": np.sign,
          "OP_INV": np.reciprocal, "OP_SINH": np.sinh, "OP_COSH": np.cosh,
          "OP_TANH": np.tanh, "OP_ASINH": np.arcsinh, "OP_ACOSH": np.arccosh,
          "OP_ATANH": np.arctanh, "OP_ASSIGN": lambda x: x}
_BINARY = {"OP_ADD": np.add, "OP_SUB": np.subtract, "OP_MUL": np.multiply,
           "OP_DIV": np.divide, "OP_POW": np.power, "OP_CONSTPOW": np.power,
           "OP_LT": lambda a, b: (a < b).astype(float),
           "OP_LE": lambda a, b: (a <= b).astype(float),
           "OP_EQ": lambda a, b: (a == b).astype(float),
           "OP_NE": lambda a, b: (a != b).astype(float),
           "OP_AND": lambda a, b: ((a != 0) & (b != 0)).astype(float),
           "OP_OR": lambda a, b: ((a != 0) | (b != 0)).astype(float),
           "OP_FMOD": np.fmod, "OP_COPYSIGN": np.copysign, "OP_FMIN": np.fmin,
           "OP_FMAX": np.fmax, "OP_ATAN2": np.arctan2,
           "OP_IF_ELSE_ZERO": lambda c, x: np.where(c != 0, x, 0.0)}
_NAMES = {getattr(ca, k): k for k in dir(ca) if k.startswith("OP_")}


def vectorized(f: ca.Function):
    """g(t) -> list of (N,) arrays, one per element of f's outputs (dense, column-major),
    for an SX Function f of one input of one element; None if f cannot be read so."""
    if not f.is_a("SXFunction") or f.n_in() != 1 or f.nnz_in(0) != 1:
        return None
    program = []
    for k in range(f.n_instructions()):
        name = _NAMES.get(f.instruction_id(k))
        args, out = f.instruction_input(k), f.instruction_output(k)
        if name == "OP_CONST":
            program.append(("const", out[0], f.instruction_constant(k)))
        elif name == "OP_INPUT":
            program.append(("input", out[0], None))
        elif name == "OP_OUTPUT":
            program.append(("output", args[0], tuple(out)))
        elif name in _UNARY and len(args) >= 1:
            program.append((_UNARY[name], out[0], (args[0],)))
        elif name in _BINARY and len(args) >= 2:
            program.append((_BINARY[name], out[0], (args[0], args[1])))
        else:
            return None
    shapes = [(f.sparsity_out(i), f.numel_out(i)) for i in range(f.n_out())]

    def evaluate(t):
        t = np.asarray(t, float)
        w: dict = {}
        nz = [np.zeros((max(sp.nnz(), 1), len(t))) for sp, _ in shapes]
        with np.errstate(all="ignore"):        # (non-finite values are checked by the caller)
            for op, dest, a in program:
                if op == "const":
                    w[dest] = np.full(len(t), a)
                elif op == "input":
                    w[dest] = t
                elif op == "output":
                    nz[a[0]][a[1]] = w[dest]
                else:
                    w[dest] = op(*(w[i] for i in a))
        cols = []
        for (sp, n), values in zip(shapes, nz):
            dense = np.zeros((n, len(t)))
            dense[np.asarray(sp.find(), dtype=np.intp)] = values[:sp.nnz()]
            cols.extend(dense)
        return cols

    return evaluate
