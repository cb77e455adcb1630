"""The fitted parameters as entries of the plant's parameter vector p, for identify's
``Problem`` (sensitivities.py) and the designer's ``PlanModel`` (plan.py).

A named parameter is one entry of p, normalized by its scale. "base" stands for the
inertial base parameters β ("base.1", ...; base_fit.py): each moves all the named
inertial parameters of the bodies through π(β), so ∂p/∂β depends on p and the
sensitivities get it as a function of p (``Plant.sensitivities``).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.identification.base_fit import BASE, BaseMap, is_base
from redyn.identification.parameters import TYPICAL, parameter_kind
from redyn.mechanics.inertial import is_inertial


class Unknowns:
    """The fitted parameters of ``system`` (a HydraulicSystem) around p0 (its parameter
    vector with the caller's overrides).

    names: with "base" expanded; index (k,): each one's entry of p (-1: a base parameter);
    start (k,): the start values, SI (β of p0's inertial values); scales (k,): |start| or
    the kind's typical size; base: the BaseMap or None, prior: the named inertial values
    it is built around."""

    def __init__(self, model, system, names: Sequence[str], p0: np.ndarray):
        names = list(names)
        self.base, self.prior = None, {}
        if any(map(is_base, names)):
            bad = [n for n in names if is_base(n) and n != BASE] + [BASE] * (
                names.count(BASE) > 1)
            if bad:
                raise InputError(f"fit 'base' for all base parameters, not {', '.join(bad)}")
            inertial = [n for n in names if is_inertial(n)]
            if inertial:
                raise InputError("'base' fits every inertial combination the data can "
                                 "determine; drop the named inertial parameters "
                                 f"{', '.join(inertial)} from the fit (hold them with "
                                 "parameters={...})")
            self.prior = {n: float(p0[i]) for i, n in enumerate(system.parameter_names)
                          if is_inertial(n)}
            self.base = BaseMap.of(model, self.prior)
            k = names.index(BASE)
            names = names[:k] + list(self.base.names) + names[k + 1:]
        unknown = [n for n in names if n not in system.nominal and not is_base(n)]
        if unknown:
            raise InputError(f"unknown parameter{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(repr(u) for u in unknown)} (known: "
                             f"{', '.join(system.parameter_names)})")
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise InputError(f"named more than once: {', '.join(twice)}")
        self.names = names
        self.index = [-1 if is_base(n) else system.parameter_names.index(n) for n in names]
        self.base_cols = [k for k, n in enumerate(names) if is_base(n)]
        self.targets = ([] if self.base is None else
                        [system.parameter_names.index(n) for n in self.base.targets])
        self.start = np.array([self.base.beta0[self._beta(n)] if is_base(n) else p0[i]
                               for n, i in zip(names, self.index)])
        self.scales = np.array([self.base.scales[self._beta(n)] if is_base(n) else
                                abs(v) if v != 0 else TYPICAL.get(parameter_kind(n), 1.0)
                                for n, v in zip(names, self.start)])

    @staticmethod
    def _beta(name: str) -> int:
        return int(name[len(BASE) + 1:]) - 1

    def nominal(self, values: Mapping[str, float]) -> np.ndarray:
        """(k,) the unknowns at named parameter values ``values`` (the file's: nominal)."""
        beta = None if self.base is None else self.base.beta(
            {n: values[n] for n in self.base.targets})
        return np.array([beta[self._beta(n)] if is_base(n) else values[n] for n in self.names])

    def parameter_vector(self, p0: np.ndarray, values) -> np.ndarray:
        """p0 with the unknowns at ``values`` (k,) SI."""
        p = np.array(p0, float)
        values = np.asarray(values, float)
        for v, i in zip(values, self.index):
            if i >= 0:
                p[i] = v
        if self.base is not None:
            named = self.base.named(values[self.base_cols])
            p[self.targets] = [named[n] for n in self.base.targets]
        return p

    def dp_dx(self, p: np.ndarray) -> np.ndarray:
        """∂p/∂x (n_p, k) at p for the normalized unknowns x = values / scales."""
        D = np.zeros((len(p), len(self.names)))
        for c, i in enumerate(self.index):
            if i >= 0:
                D[i, c] = self.scales[c]
        if self.base is not None:
            D[np.ix_(self.targets, self.base_cols)] = (
                self.base.jacobian(np.asarray(p)[self.targets]) * self.scales[self.base_cols])
        return D

    def sensitivity_matrix(self, n_P: int, n_w: int):
        """B = ∂P/∂w (n_P, n_w) for ``Plant.sensitivities`` (P: the ODE's parameters, p
        first; w: the unknowns then n_w − k nuisance ones, zero here): a constant matrix,
        or with base parameters a function of P."""
        B = np.zeros((n_P, n_w))
        for c, i in enumerate(self.index):
            if i >= 0:
                B[i, c] = self.scales[c]
        if self.base is None:
            return B
        rows, cols, jac = self.targets, self.base_cols, self.base.jacobian
        sc = ca.diag(ca.DM(self.scales[cols]))

        def of(pp):
            out = ca.SX(ca.DM(B))
            block = ca.mtimes(jac(pp[rows]), sc)
            for a, i in enumerate(rows):
                for b, c in enumerate(cols):
                    out[i, c] = block[a, b]
            return out
        return of
