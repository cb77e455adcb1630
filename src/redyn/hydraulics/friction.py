"""Cylinder friction: smoothed Coulomb, viscous and optional Stribeck terms (eq. 31)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr


@dataclass(frozen=True)
class Friction:
    """f_friction(v) = F_c tanh(v/v_s) + beta v [+ (F_s - F_c) exp(-(v/v_st)^2) tanh(v/v_s)].

    The sign convention of eq. (31): force(v) has the sign of v and is SUBTRACTED from the
    pressure force, f = A1 P1 - A2 P2 - force(ddot). sgn(v) is smoothed by tanh(v/v_s):
    the Coulomb force reaches 76 % of F_c at v = v_s and 99.9 % at 4 v_s, so v_s should be
    well below the working speeds (default 1 mm/s, against some cm/s of a heavy machine).

    coulomb F_c [N]; viscous beta [N s/m]; smoothing_velocity v_s [m/s];
    stribeck: None, or (F_s [N] static (breakaway) force >= F_c, v_st [m/s] Stribeck velocity).
    """

    coulomb: float  # F_c [N]
    viscous: float  # beta [N s/m]
    smoothing_velocity: float = 1.0e-3  # v_s [m/s]
    stribeck: tuple[float, float] | None = None  # (F_s [N], v_st [m/s])

    def __post_init__(self):
        _validate.nonnegative("coulomb", self.coulomb)
        _validate.nonnegative("viscous", self.viscous)
        _validate.positive("smoothing_velocity", self.smoothing_velocity)
        if self.stribeck is not None:
            if len(self.stribeck) != 2:
                raise ModelFileError(f"must be (F_s, v_st), got {self.stribeck!r}",
                                     field="stribeck")
            static, velocity = self.stribeck
            fc = _validate.number("coulomb", self.coulomb)
            _validate.require("stribeck", static, lambda x: fc is None or x >= fc,
                              f"(F_s, v_st) with F_s >= coulomb = {self.coulomb!r}")
            _validate.positive("stribeck", velocity)
            object.__setattr__(self, "stribeck", (static, velocity))

    def force(self, v: Expr) -> Expr:
        """Friction force [N] at piston velocity v [m/s], odd in v."""
        direction = ca.tanh(v / self.smoothing_velocity)
        f = self.coulomb * direction + self.viscous * v
        if self.stribeck is not None:
            static, velocity = self.stribeck
            f += (static - self.coulomb) * ca.exp(-(v / velocity) ** 2) * direction
        return f
