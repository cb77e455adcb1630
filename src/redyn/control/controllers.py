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
  valve is saturated (anti-windup), while the reference moves (|ḋ_ref| ≥ HOLD_SPEED:
  the plant integrates already, the integral only removes a held offset) and while the
  proportional part is beyond INTEGRATE_BAND of the valve's full opening (|K_p e| >
  0.02 u_max: the loop is still closing a move's following error, whose integral would
  come back as an overshoot — issue 27: the gains stable in motion leave errors of
  several mm at a move's end);
* ``ModelBasedController``: the feedforward of ``feedforward.py`` (the inverse model
  along the reference) plus feedback, v = e(u_ff) + K_p e + K_d (ḋ_ref − ḋ) + K_i ∫e.

Gains are per cylinder (scalars broadcast); units V/m, V s/m, V/(m s). A gain left at
None is tuned from the linearized plant at the start of the run (``tuning.py``: the
crossover 0.15 of the lowest hydraulic mode); the run's ``stats["tuning"]`` says
what was chosen.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from redyn.errors import InputError

#: Order of the measured signals in y (each (m,)) and of the reference row's blocks.
MEASURED = ("d", "ddot", "p_cap", "p_rod")
REFERENCE = ("d_ref", "ddot_ref", "u_ff")
HOLD_SPEED = 1e-3      # m/s: the PI integrates while the reference moves slower than this
INTEGRATE_BAND = 0.02  # ... and while |kp e| is below this fraction of the full opening


def check_gain(value, what: str):
    """value as given (None: tuned at the start), a number or a sequence of numbers, each
    finite and >= 0; else InputError naming the gain."""
    if value is None:
        return None
    items = value if isinstance(value, (list, tuple, np.ndarray)) else [value]
    items = np.ravel(np.asarray(items, dtype=object)) if isinstance(items, np.ndarray) else items
    if not len(items) or not all(isinstance(x, (int, float, np.integer, np.floating))
                                 and not isinstance(x, (bool, np.bool_)) for x in items):
        raise InputError(f"the gain {what} must be a number or one number per cylinder, "
                         f"got {value!r}")
    g = np.asarray(items, float)
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise InputError(f"the gain {what} must be finite and >= 0, got {value!r}")
    return value


def _gains(value, m: int, what: str, names=()) -> np.ndarray:
    g = np.asarray(check_gain(value, what), float).ravel()
    if g.size not in (1, m):
        raise InputError(f"the gain {what} has {g.size} values; give one number or {m}, one "
                         f"per cylinder ({', '.join(names)})")
    return np.broadcast_to(g, (m,)).copy()


class _Gains:
    """Validation of the gains at construction (a dataclass mixin)."""

    def __post_init__(self):
        wrong = []                     # (every bad value in one message)
        for k in ("kp", "ki", "kd"):
            if hasattr(self, k):
                try:
                    check_gain(getattr(self, k), k)
                except InputError as exc:
                    wrong.append(str(exc))
        w = self.width
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (np.isfinite(w) and w > 0):
            wrong.append(f"width must be a positive number of volts, got {w!r}")
        if wrong:
            raise InputError("; ".join(wrong))

    @property
    def needs_tuning(self) -> bool:
        return any(getattr(self, k, 0.0) is None for k in ("kp", "ki", "kd"))


def effective(u, u_db):
    """The valve input with the deadband removed (V)."""
    return ca.sign(u) * ca.fmax(ca.fabs(u) - u_db, 0)


def through_deadband(v, u_db, width, u_max):
    """u (V) giving the effective input v (V): v + u_db ramp(v/width), clipped to ±u_max."""
    ramp = ca.fmin(ca.fmax(v / width, -1), 1)
    return ca.fmin(ca.fmax(v + u_db * ramp, -u_max), u_max)


@dataclass(frozen=True)
class PIController(_Gains):
    """Per-cylinder PI position control with valve-deadband compensation.

    kp (V/m), ki (V/(m s)): numbers, one per cylinder, or None (default: tuned from the
    linearized plant at the start, ``tuning.py``); deadband_compensation: jump the
    deadband (``u_db`` from the model's valve); width (V) of the ramp through it."""

    kp: object = None
    ki: object = None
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
class ModelBasedController(_Gains):
    """The inverse-model feedforward along the reference plus PID feedback (see the module
    docstring); kp (V/m), kd (V s/m), ki (V/(m s)); kp, ki None: tuned at the start."""

    kp: object = None
    kd: object = 0.0
    ki: object = None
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
    if c.needs_tuning:
        raise InputError(f"the {c.name} controller's gains are tuned by the closed loop at its "
                         "start (simulate_closed_loop); give kp and ki to use it alone")
    kp, ki, kd = (_gains(v, m, w, names) for v, w in ((c.kp, "kp"), (c.ki, "ki"), (kd, "kd")))
    k_v = np.array([pars[f"{a}.valve_gain"] for a in names])
    x0 = np.array([pars[f"{a}.deadband"] for a in names])
    u_db = x0 / k_v if c.deadband_compensation else np.zeros(m)
    return np.concatenate([kp, ki, kd, u_db, 1 / k_v, [c.width, period, use_ff]])


def _law(y, r, xc, cp, m):
    """(u (m,), xc' (m,)) of the PID-with-feedforward law; cp as ``_parameters``."""
    kp, ki, kd, u_db, u_max = (cp[k * m:(k + 1) * m] for k in range(5))
    width, period, use_ff = cp[5 * m], cp[5 * m + 1], cp[5 * m + 2]
    e = r["d_ref"] - y["d"]
    v = (use_ff * effective(r["u_ff"], u_db) + kp * e + kd * (r["ddot_ref"] - y["ddot"])
         + ki * xc)
    u = through_deadband(v, u_db, width, u_max)
    # anti-windup: integrate unless saturated and the error pushes further out; without a
    # feedforward, only while the reference rests (|ḋ_ref| < HOLD_SPEED): on the integrating
    # valve-cylinder plant the ramp's following error integrated during a move is paid back
    # by an overshoot of the same area (the knuckle crane's 2.2 mm, issue 22); nor while
    # kp e is beyond the band (the end of a move's following error, issue 27)
    saturated = ca.logic_and(ca.fabs(u) >= u_max, ca.sign(e) == ca.sign(u))
    resting = ca.logic_and(ca.fabs(r["ddot_ref"]) < HOLD_SPEED,
                           ca.fabs(kp * e) < INTEGRATE_BAND * u_max)
    gate = use_ff + (1 - use_ff) * resting
    xc_next = xc + ca.if_else(saturated, 0, period * e * gate)
    return u, xc_next


CONTROLLERS = {"pi": PIController, "model-based": ModelBasedController}
