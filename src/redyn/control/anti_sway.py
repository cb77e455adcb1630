"""Anti-sway control of a hanging load: a position loop that sees the sway (a Python
controller for ``simulate_closed_loop``, which passes it the coordinates q, q̇).

A load hanging from the tip swings at ω_s ≈ √(g m l / I_T) (the pendulum about its
suspension). A position loop alone moves the tip where the reference says and leaves
the swing undamped. Moving the tip with the swing damps it: the reference of each
cylinder is shifted by the sway angle and rate,

    e_i = d_ref,i − d_i + K_a,i φ + K_s,i φ̇,    φ = q_k − mean q_k (the sway coordinate k)

the rate term so that the tip accelerates with −ω_s² K_s φ̇ (a damping force on the
pendulum), the angle term to bring the phase of the (lagging) position loop's answer
back towards it. K_a (m/rad) and K_s (m per rad/s), per cylinder, are the gains to
choose: on the luffing boom K_a = −0.8 m/rad, K_s = 0.05 m s/rad leave a quarter of
the swing a plain position loop leaves (tests/test_control_machines.py). The PI part
is the built-in one's (``PIController``: proportional and integral on e — φ is the swing
about its running mean (``WASHOUT``), so the sway terms vanish when the load hangs still
and it comes to rest where the reference says —, the deadband jumped, clipped to the
valve's range).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from redyn.control.controllers import check_gain
from redyn.errors import InputError

#: s, the time constant of the sway angle's running mean (a few swings): φ is the swing
#: about it, so that a load at rest off the rest angle leaves no offset in the position.
WASHOUT = 5.0


@dataclass
class AntiSwayPI:
    """controller(t, y) -> u (m,) V. kp (m,) V/m, ki (m,) V/(m s); sway_gain (m,) m/(rad/s);
    sway: the index of the sway coordinate in q; angle_gain (m,) m/rad about the rest
    angle q_rest (rad) of that coordinate; u_db (m,) V the valve's deadband,
    u_max (m,) V its full opening; period (s) the control period (for the integral);
    u0 (m,) V the input at the start (the integral is started so as to give it)."""

    kp: object
    ki: object
    sway_gain: object
    sway: int
    u_db: object
    u_max: object
    period: float
    u0: object = None
    angle_gain: object = 0.0
    q_rest: float = 0.0
    _integral: np.ndarray | None = field(default=None, init=False, repr=False)
    _mean: float | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        for name in ("kp", "ki", "u_db", "u_max"):
            check_gain(getattr(self, name), name)
            setattr(self, name, np.atleast_1d(np.asarray(getattr(self, name), float)))
        for name in ("sway_gain", "angle_gain", "q_rest"):
            value = getattr(self, name)
            try:
                arr = np.atleast_1d(np.asarray(value, float))
            except (TypeError, ValueError):
                raise InputError(f"{name} must be numbers, got {value!r}") from None
            if not np.all(np.isfinite(arr)):
                raise InputError(f"{name} must be finite, got {value!r}")
            setattr(self, name, arr if name != "q_rest" else float(arr[0]))
        if not (isinstance(self.period, (int, float)) and self.period > 0):
            raise InputError(f"period must be a positive number of seconds, got {self.period!r}")

    def __call__(self, t: float, y) -> np.ndarray:
        if y.qdot is None or not 0 <= self.sway < len(y.qdot):
            raise InputError(f"the sway coordinate {self.sway} is not among the measured "
                             f"coordinates")
        if self._integral is None:
            e0 = np.zeros_like(self.kp) if self.u0 is None else self._effective(self.u0)
            self._integral = np.where(self.ki > 0, e0 / np.where(self.ki > 0, self.ki, 1), 0.0)
        position = y.d_ref - y.d
        if self._mean is None:
            self._mean = self.q_rest
        phi = y.q[self.sway] - self._mean                    # the swing about its mean
        self._mean += self.period / WASHOUT * phi
        e = position + self.angle_gain * phi + self.sway_gain * y.qdot[self.sway]
        v = self.kp * e + self.ki * self._integral
        self._integral = self._integral + self.period * e
        u = v + self.u_db * np.clip(v / 0.05, -1.0, 1.0)      # the deadband jumped
        return np.clip(u, -self.u_max, self.u_max)

    def _effective(self, u) -> np.ndarray:
        u = np.asarray(u, float)
        return np.sign(u) * np.maximum(np.abs(u) - self.u_db, 0.0)


def anti_sway(system, z0, u0, p, period: float, sway_gain, angle_gain=0.0,
              sway: int | None = None, tuning=None) -> AntiSwayPI:
    """An AntiSwayPI for ``system`` started at z0 (n_z,) with inputs u0 (m,) V on p (n_p,):
    the PI gains tuned from the linearized plant (``tuning.tune``, or ``tuning`` given),
    the sway coordinate (default: the last coordinate no cylinder drives directly, i.e.
    the one with the smallest column of J), sway_gain m/(rad/s), angle_gain m/rad about
    its angle in z0."""
    from redyn.control.circuit import valve_numbers
    from redyn.control.tuning import tune

    tuning = tuning or tune(system, z0, u0, p, period)
    nums = valve_numbers(system, p)
    k_v = np.array([nums[f"{a}.valve_gain"] for a in system.actuator_names])
    u_db = np.array([nums[f"{a}.deadband"] for a in system.actuator_names]) / k_v
    if sway is None:
        n, m = system.model.n, system.n_act
        J = np.asarray(system.output_function(0, z0, u0, p)[list(system.outputs).index("J")])
        J = J.ravel().reshape((m, n), order="F")
        sway = int(np.argmin(np.abs(J).sum(axis=0)))
    q_rest = float(z0[sway]) if system.coordinates == "joint" else 0.0
    return AntiSwayPI(tuning.kp, tuning.ki, sway_gain, sway, u_db, 1 / k_v, period, u0,
                      angle_gain, q_rest)
