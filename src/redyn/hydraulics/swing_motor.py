"""The swing drive of a slewing base: a hydraulic motor turning the carriage through a
reduction gear, its port relief valves and its holding brake (issue 26).

The drive's coordinate is the slew angle ψ [rad]; port A (the "cap" chamber of the
state, p_cap) turns the carriage towards +ψ, port B (p_rod) towards −ψ. With D the motor
displacement [m^3/rev], i the gear ratio (motor revolutions per carriage revolution) and
a = i D / (2π) [m^3/rad] the oil the motor swallows per radian of slew:

    q_motor = a ψ̇,      τ = η a (p_A − p_B)                                 [m^3/s, N m]
    p_A' = β_e/V_A (q_a − a ψ̇ − C_t (p_A − p_B) − q_r)
    p_B' = β_e/V_B (q_b + a ψ̇ + C_t (p_A − p_B) + q_r)                      [Pa/s]

(η mechanical efficiency, C_t the cross-port leakage that stands for the volumetric
losses, V_A, V_B the volumes of the lines between valve and motor, constant: a motor has
no stroke). The port relief valves (crossport, one per direction) pass
q_r = g_r ramp(|p_A − p_B| − p_r) sign(p_A − p_B) from the high port to the low one above
their setting p_r (g_r = RELIEF_GAIN, m^3/(s Pa) over the setting, C1 ramp over 1 bar), so a
closing valve decelerates the carriage at τ ≈ η a p_r instead of spiking the pressure.

The holding brake (spring-applied, released by the pilot whenever the swing is commanded)
is a hybrid element with three states (``plant/brake.py`` switches them as events):

* released (|x_v| > x_r, the command outside its release threshold): no torque;
* slipping (applied, the carriage still turning): the friction torque
  T_b s(x_v) tanh(ψ̇/ω_b) opposing the motion, with s = 1 − smooth_step(|x_v| − x_r, w)
  (1 inside the threshold, 0 beyond x_r + w);
* engaged (applied and |ψ̇| came to within ω_e of zero, while the torque needed to hold
  the carriage is at most T_b): the swing locked, ψ̇ = 0, ψ constant, the brake torque the
  reaction that holds it. It slips when that reaction would exceed T_b and is released
  when the command leaves the threshold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from redyn.hydraulics.base import BulkModulus, Expr
from redyn.hydraulics.bulk_modulus import as_bulk_modulus
from redyn.hydraulics.cavitation import stretchable
from redyn.hydraulics.smooth import smooth_ramp, smooth_step

#: Flow of a port relief valve per Pa above its setting [m^3/(s Pa)]: 1 L/s at 1 MPa.
RELIEF_GAIN = 1.0e-9
#: Pressure band [Pa] over which the relief's ramp is rounded.
RELIEF_BAND = 1.0e5


@dataclass(frozen=True)
class SwingMotor:
    """Motor, gear and port reliefs of a swing drive (module docstring); the same interface
    as ``chamber.Cylinder`` (pressure_rates, pressure_force, end_stop_force), its "length"
    d the slew angle [rad]."""

    displacement: Expr          # D [m^3/rev]
    gear_ratio: Expr            # i [-]
    efficiency: Expr            # η [-], mechanical
    dead_volume_cap: Expr       # V_A [m^3], port A lines
    dead_volume_rod: Expr       # V_B [m^3]
    leakage: Expr               # C_t [m^3/(s Pa)], cross-port
    bulk_modulus: BulkModulus | float
    relief_setting: Expr | None = None   # p_r [Pa], None: no port reliefs
    cavitation_pressure: float = 0.0
    cavitation_band: float = 1.0e5

    def __post_init__(self):
        object.__setattr__(self, "bulk_modulus", as_bulk_modulus(self.bulk_modulus))

    @property
    def swallow(self) -> Expr:
        """a = i D / (2π) [m^3/rad]: oil per radian of slew."""
        return self.gear_ratio * self.displacement / (2 * math.pi)

    def relief_flow(self, p1: Expr, p2: Expr) -> Expr:
        """q_r [m^3/s] through the port reliefs from A to B (negative: B to A)."""
        if self.relief_setting is None:
            return 0
        dp = p1 - p2
        over = smooth_ramp(ca.fabs(dp) - self.relief_setting, RELIEF_BAND)
        return RELIEF_GAIN * over * ca.sign(dp)

    def pressure_rates(self, d: Expr, ddot: Expr, p1: Expr, p2: Expr, q_a: Expr,
                       q_b: Expr) -> tuple[Expr, Expr]:
        """(p_A', p_B') [Pa/s]; q_a, q_b the valve flows INTO the ports."""
        cross = self.leakage * (p1 - p2) + self.relief_flow(p1, p2)
        q1 = q_a - self.swallow * ddot - cross
        q2 = q_b + self.swallow * ddot + cross
        fl, band = self.cavitation_pressure, self.cavitation_band
        return (self.bulk_modulus(p1) / self.dead_volume_cap * stretchable(q1, p1, fl, band),
                self.bulk_modulus(p2) / self.dead_volume_rod * stretchable(q2, p2, fl, band))

    def pressure_force(self, p1: Expr, p2: Expr, d: Expr | None = None) -> Expr:
        """τ = η a (p_A − p_B) [N m] at the slew axis, towards +ψ when positive; d unused."""
        return self.efficiency * self.swallow * (p1 - p2)

    def end_stop_force(self, d: Expr, ddot: Expr) -> Expr:
        """0: a slewing base turns without end stops."""
        return 0 * d

    def hydraulic_stiffness(self, d: Expr, p1: Expr | None = None,
                            p2: Expr | None = None) -> Expr:
        """k_h = β_e a² (1/V_A + 1/V_B) [N m/rad] of the blocked motor."""
        a = self.swallow
        return (self.bulk_modulus(p1) * a**2 / self.dead_volume_cap
                + self.bulk_modulus(p2) * a**2 / self.dead_volume_rod)


@dataclass(frozen=True)
class SwingBrake:
    """The holding brake (module docstring): rated holding torque T_b [N m] (also its
    sliding torque), applied with the spool within ``release`` x_r of centre (fraction of
    its travel), released over ``band`` w; ω_b [rad/s] the velocity scale of its sliding
    tanh; ``engage_speed`` ω_e [rad/s] the slew speed below which it locks."""

    torque: Expr
    release: Expr = 0.05
    band: float = 0.03
    velocity: float = 0.01
    engage_speed: Expr = 2.0e-3

    def applied(self, x_v: Expr) -> Expr:
        """s(x_v) in [0, 1]: 1 with the spool centred, 0 with the swing commanded."""
        return 1 - smooth_step(ca.fabs(x_v) - self.release, self.band)

    def torque_on(self, ddot: Expr, x_v: Expr) -> Expr:
        """The sliding brake's friction torque [N m] opposing ψ̇ (subtracted like
        friction); engaged, the lock's reaction replaces it (``plant/brake.py``)."""
        return self.torque * self.applied(x_v) * ca.tanh(ddot / self.velocity)
