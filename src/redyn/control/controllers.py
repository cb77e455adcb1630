"""redyn's built-in controllers, written once as CasADi expressions so that they compile
into the plant's library and run in the C loop of ``closed_loop`` (or, evaluated by
CasADi, from Python).

Each acts per cylinder i on the measured length d_i, velocity ḋ_i (m, m/s) and the
reference row of the sample (d_ref, ḋ_ref, u_ff: m, m/s, V). Both work in the valve's
*effective* input, the deadband removed: e(u) = sign(u) max(|u| − u_db, 0) with
u_db = x0/k_v (V), and map back with u = v + u_db s(v/ε) (s a saturated linear ramp of
width ε: the deadband is jumped over, without chattering at v = 0), clipped to the
valve's full opening ±1/k_v:

* ``PIController``: v = K_p e + K_i ∫e, e = d_ref − d; the integrator stops while the
  valve is saturated (anti-windup);
* ``ModelBasedController``: the feedforward of ``feedforward.py`` (the inverse model
  along the reference) plus feedback, v = e(u_ff) + K_p e + K_d (ḋ_ref − ḋ) + K_i ∫e.

Gains are per cylinder (scalars broadcast); units V/m, V s/m, V/(m s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from redyn.errors import InputError

#: Order of the measured signals in y (each (m,)) and of the reference row's blocks.
MEASURED = ("d", "ddot", "p_cap", "p_rod")
REFERENCE = ("d_ref", "ddot_ref", "u_ff")


def _gains(value, m: int, what: str) -> np.ndarray:
    g = np.broadcast_to(np.asarray(value, float), (m,)).copy()
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise InputError(f"{what} must be finite and >= 0 per cylinder, got {value!r}")
    return g


def effective(u, u_db):
    """The valve input with the deadband removed (V)."""
    return ca.sign(u) * ca.fmax(ca.fabs(u) - u_db, 0)


def through_deadband(v, u_db, width, u_max):
    """u (V) giving the effective input v (V): v + u_db ramp(v/width), clipped to ±u_max."""
    ramp = ca.fmin(ca.fmax(v / width, -1), 1)
    return ca.fmin(ca.fmax(v + u_db * ramp, -u_max), u_max)


@dataclass(frozen=True)
class PIController:
    """Per-cylinder PI position control with valve-deadband compensation.

    kp (V/m), ki (V/(m s)); deadband_compensation: jump the deadband (``u_db`` from the
    model's valve); width (V) of the ramp through it."""

    kp: object = 1000.0      # tuned on the forging manipulator: higher gains excite the
    ki: object = 500.0       # lightly damped hydraulic modes (8-14 Hz) into oscillation
    deadband_compensation: bool = True
    width: float = 0.05
    uses_feedforward: bool = field(default=False, init=False)

    @property
    def name(self) -> str:
        return "pi"

    def n_state(self, m: int) -> int:
        return m                      # the integrals of the errors (m s)

    def parameters(self, m: int, pars: dict, names, period: float) -> np.ndarray:
        """cp: [kp (m), ki (m), kd (m), u_db (m), u_max (m), width, period]."""
        return _parameters(self, m, pars, names, period, kd=0.0, use_ff=0.0)

    def law(self, t, y, r, xc, cp):
        return _law(y, r, xc, cp, xc.numel())


@dataclass(frozen=True)
class ModelBasedController:
    """The inverse-model feedforward along the reference plus PID feedback (see the module
    docstring); kp (V/m), kd (V s/m), ki (V/(m s))."""

    kp: object = 600.0
    kd: object = 0.0
    ki: object = 600.0
    deadband_compensation: bool = True
    width: float = 0.05
    uses_feedforward: bool = field(default=True, init=False)

    @property
    def name(self) -> str:
        return "model-based"

    def n_state(self, m: int) -> int:
        return m

    def parameters(self, m: int, pars: dict, names, period: float) -> np.ndarray:
        return _parameters(self, m, pars, names, period, kd=self.kd, use_ff=1.0)

    def law(self, t, y, r, xc, cp):
        return _law(y, r, xc, cp, xc.numel())


def _parameters(c, m, pars, names, period, kd, use_ff) -> np.ndarray:
    kp, ki, kd = (_gains(v, m, w) for v, w in ((c.kp, "kp"), (c.ki, "ki"), (kd, "kd")))
    k_v = np.array([pars[f"{a}.valve_gain"] for a in names])
    x0 = np.array([pars[f"{a}.deadband"] for a in names])
    u_db = x0 / k_v if c.deadband_compensation else np.zeros(m)
    if not (np.isfinite(c.width) and c.width > 0):
        raise InputError(f"width must be a positive number of volts, got {c.width!r}")
    return np.concatenate([kp, ki, kd, u_db, 1 / k_v, [c.width, period, use_ff]])


def _law(y, r, xc, cp, m):
    """(u (m,), xc' (m,)) of the PID-with-feedforward law; cp as ``_parameters``."""
    kp, ki, kd, u_db, u_max = (cp[k * m:(k + 1) * m] for k in range(5))
    width, period, use_ff = cp[5 * m], cp[5 * m + 1], cp[5 * m + 2]
    e = r["d_ref"] - y["d"]
    v = (use_ff * effective(r["u_ff"], u_db) + kp * e + kd * (r["ddot_ref"] - y["ddot"])
         + ki * xc)
    u = through_deadband(v, u_db, width, u_max)
    # anti-windup: integrate unless saturated and the error pushes further out
    saturated = ca.logic_and(ca.fabs(u) >= u_max, ca.sign(e) == ca.sign(u))
    xc_next = xc + ca.if_else(saturated, 0, period * e)
    return u, xc_next


CONTROLLERS = {"pi": PIController, "model-based": ModelBasedController}
