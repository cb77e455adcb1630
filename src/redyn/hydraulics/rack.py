"""A swing driven by a hydraulic cylinder through rack and pinion (issue 26 point 3).

The drive's coordinate is the slew angle ψ [rad], as for the swing motor
(``swing_motor.py``); the cylinder's rod carries a rack meshing with a pinion of radius r
[m] on the carriage, so its length is

    x = r ψ + x_0,      ẋ = r ψ̇,      J = ∂x/∂ψ = r (constant),  H = ∂²x/∂ψ² = 0   [m]

(x_0 the length at ψ = 0). The cylinder is the existing one (``chamber.Cylinder``: its
chambers, leakage, cavitation floor and end stops over its stroke), seen at the slew:

    τ = r (A1 P1 − A2 P2) + r F_endstop(x, ẋ)                               [N m]
    P1', P2' = the cylinder's rates at (x, ẋ), the valve's flows less q_r1, q_r2  [Pa/s]

with q_r1, q_r2 the flows of optional port relief valves, one on each chamber to the tank,
as on a cylinder's service ports:

    q_ri = g_r ramp(P_i − p_t − p_r)       [m^3/s], g_r = RELIEF_GAIN, the motor's law

so a chamber stays below p_t + p_r + q_i / g_r + band/2 (cracking pressure plus the
override at the flow q_i it passes), the missing oil of the other chamber drawn in through its
anti-cavitation floor. Crossport reliefs (chamber to chamber, the motor's) do not bound
the pressures of an unequal-area cylinder: braking a retraction, the cap chamber pushes
A1 ẋ through the relief into a rod chamber that takes A2 ẋ < A1 ẋ, and the difference
(A1 − A2) ẋ is trapped, raising both chambers (to 41 MPa on tests/data/slewing_rack.toml
with reliefs at 25 MPa) and keeping them there when the brake holds.

The drive's power τ ψ̇ is the cylinder's (A1 P1 − A2 P2) ẋ. Friction is the drive's (slew ring,
gear and cylinder referred to the slew axis, N m and N m s/rad, as for the motor).
"""

from __future__ import annotations

from dataclasses import dataclass

from redyn.hydraulics.base import Expr
from redyn.hydraulics.chamber import Cylinder
from redyn.hydraulics.smooth import smooth_ramp
from redyn.hydraulics.swing_motor import RELIEF_BAND, RELIEF_GAIN


def port_relief_flow(setting: Expr | None, p: Expr, p_tank: Expr) -> Expr:
    """q_r [m^3/s] from a chamber at p [Pa] to the tank at p_tank through a port relief set
    at p_r = setting above the tank (None: none), RELIEF_GAIN per Pa over the setting."""
    if setting is None:
        return 0
    return RELIEF_GAIN * smooth_ramp(p - p_tank - setting, RELIEF_BAND)


@dataclass(frozen=True)
class RackDrive:
    """Cylinder, pinion radius r [m] and the length x_0 [m] at ψ = 0 (module docstring);
    the interface of ``SwingMotor`` (pressure_rates, pressure_force, end_stop_force,
    hydraulic_stiffness), its d the slew angle [rad]."""

    cylinder: Cylinder
    radius: Expr
    offset: Expr
    relief_setting: Expr | None = None   # p_r [Pa] above the tank, None: no port reliefs
    tank_pressure: Expr = 0.0            # p_t [Pa], where the reliefs discharge

    def length(self, d: Expr) -> Expr:
        """x = r ψ + x_0 [m]: the cylinder's length at the slew angle d = ψ [rad]."""
        return self.radius * d + self.offset

    def pressure_rates(self, d: Expr, ddot: Expr, p1: Expr, p2: Expr, q_a: Expr,
                       q_b: Expr) -> tuple[Expr, Expr]:
        """(P1', P2') [Pa/s] of the cylinder at x, ẋ = r ψ̇; q_a, q_b the valve flows in."""
        q_r1, q_r2 = self.relief_flows(p1, p2)
        return self.cylinder.pressure_rates(self.length(d), self.radius * ddot, p1, p2,
                                            q_a - q_r1, q_b - q_r2)

    def relief_flows(self, p1: Expr, p2: Expr) -> tuple[Expr, Expr]:
        """(q_r1, q_r2) [m^3/s] out of the cap and rod chambers through their port reliefs."""
        return (port_relief_flow(self.relief_setting, p1, self.tank_pressure),
                port_relief_flow(self.relief_setting, p2, self.tank_pressure))

    def pressure_force(self, p1: Expr, p2: Expr, d: Expr | None = None) -> Expr:
        """τ = r (A1 P1 − A2 P2) [N m] at the slew axis, towards +ψ when positive; d unused."""
        return self.radius * self.cylinder.pressure_force(p1, p2)

    def end_stop_force(self, d: Expr, ddot: Expr) -> Expr:
        """The cylinder's end stops at the slew axis [N m]: r F_endstop(x, r ψ̇)."""
        return self.radius * self.cylinder.end_stop_force(self.length(d), self.radius * ddot)

    def hydraulic_stiffness(self, d: Expr, p1: Expr | None = None,
                            p2: Expr | None = None) -> Expr:
        """r² k_h(x) [N m/rad] of the blocked cylinder."""
        return self.radius**2 * self.cylinder.hydraulic_stiffness(self.length(d), p1, p2)
