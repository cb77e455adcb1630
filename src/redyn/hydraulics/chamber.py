"""Hydraulic cylinder: chamber volumes, pressure dynamics (eq. 30), force (eq. 31), end stops.

Chamber 1 = cap side, 2 = rod side; d is the pin-to-pin length [m], x = d - s_min the
piston displacement (0 = fully retracted), and

    V1 = V01 + A1 x,   V2 = V02dead + A2 (stroke - x)          [m^3]
    P1' = beta_e/V1 (q_a - A1 d' - C_t (P1 - P2))
    P2' = beta_e/V2 (q_b + A2 d' + C_t (P1 - P2))              [Pa/s]

with q_a, q_b the valve flows INTO the chambers (q_b = -Q2 of the paper).

Beyond the paper:

- Volume guard: past an end stop V could reach zero; each volume is bounded below by a
  quarter of its dead volume through smooth_max over half the dead volume, which is exact
  for V >= 3/4 V0, so inside the stroke the volumes are the paper's. A dead volume may be
  zero where the chamber never empties (the model file checks that along the stroke the
  machine can reach): with volume_floor > 0 the guard works on max(V0, volume_floor).
- Cavitation floor p_floor (``cavitation.py``): near vapour pressure the oil cannot be
  stretched, gas and vapour fill the extra volume. The bulk modulus seen by a net OUTflow
  q < 0 is scaled by phi(s), s = (p - p_floor)/cavitation_band:

      phi = 1 for s >= 1,  1 - (1 - s)^2 on [0, 1],  2 s for s < 0     (C1)
      P' = beta_e/V (max(q, 0) + phi min(q, 0))

  A chamber drained hard approaches p_floor exponentially and never crosses it; below the
  floor (only from an initial state) outflow pushes the pressure back up; inflow always
  compresses with the full beta_e. Above p_floor + cavitation_band this is exactly eq. 30
  (the kink of max/min at q = 0 exists only inside the band). The default p_floor = 0
  suits absolute pressures (the vapour pressure of oil is a few kPa); with gauge
  pressures use about -1e5 Pa.
- End stops outside [s_min, s_min + stroke]: a spring-damper on the penetration delta,
  F = max(0, k ramp(delta) + c step(delta) delta'), with ramp and step C1 over
  end_stop_width, pushing the piston back inside. Defaults k = 1e9 N/m, c = 1e7 N s/m
  (about critical for 2e4 kg), width 0.1 mm: a 4e5 N cylinder force (the lift cylinder at
  16 MPa) rests 0.4 mm deep, and a 2e4 kg load arriving at 0.1 m/s stops within 1 mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.errors import InputError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import BulkModulus, Expr
from redyn.hydraulics.bulk_modulus import ConstantBulkModulus, as_bulk_modulus
from redyn.hydraulics.cavitation import stretchable
from redyn.hydraulics.smooth import smooth_max, smooth_ramp, smooth_step


@dataclass(frozen=True)
class Cylinder:
    """Single-rod cylinder (A2 <= A1) or double-rod one (double_rod: any A1, A2, equal for a
    symmetric cylinder); lengths [m], pressures [Pa].

    area_cap A1, area_rod A2 [m^2]; stroke [m]; s_min [m] pin-to-pin length fully retracted;
    dead_volume_cap V01, dead_volume_rod V02dead [m^3] (> 0, or >= 0 with volume_floor
    [m^3] > 0; at the respective end of stroke); leakage C_t [m^3/(s Pa)] internal; bulk_modulus beta_e [Pa] or a BulkModulus;
    cavitation_pressure p_floor [Pa] and cavitation_band [Pa]; end_stop_stiffness [N/m],
    end_stop_damping [N s/m], end_stop_width [m].
    """

    area_cap: float  # A1 [m^2]
    area_rod: float  # A2 [m^2]
    stroke: float  # [m]
    s_min: float  # [m]
    dead_volume_cap: float  # V01 [m^3]
    dead_volume_rod: float  # V02dead [m^3]
    leakage: float  # C_t [m^3/(s Pa)]
    bulk_modulus: BulkModulus | float  # beta_e [Pa]; a float becomes ConstantBulkModulus
    cavitation_pressure: float = 0.0  # p_floor [Pa]
    cavitation_band: float = 1.0e5  # [Pa]
    end_stop_stiffness: float = 1.0e9  # k [N/m]
    end_stop_damping: float = 1.0e7  # c [N s/m]
    end_stop_width: float = 1.0e-4  # [m]
    volume_floor: float = 0.0  # [m^3], > 0 allows zero dead volumes
    double_rod: bool = False

    def __post_init__(self):
        for name in ("area_cap", "area_rod", "stroke", "cavitation_band", "end_stop_width"):
            _validate.positive(name, getattr(self, name))
        _validate.nonnegative("volume_floor", self.volume_floor)
        dead = _validate.nonnegative if self.volume_floor else _validate.positive
        for name in ("dead_volume_cap", "dead_volume_rod"):
            dead(name, getattr(self, name))
        for name in ("leakage", "end_stop_stiffness", "end_stop_damping"):
            _validate.nonnegative(name, getattr(self, name))
        _validate.finite("s_min", self.s_min)
        _validate.finite("cavitation_pressure", self.cavitation_pressure)
        a1 = _validate.number("area_cap", self.area_cap)
        if not self.double_rod:
            _validate.require("area_rod", self.area_rod, lambda a2: a1 is None or a2 <= a1,
                              f"at most area_cap = {self.area_cap!r} (equal: symmetric)")
        object.__setattr__(self, "bulk_modulus", as_bulk_modulus(self.bulk_modulus))

    def volumes(self, d: Expr) -> tuple[Expr, Expr]:
        """(V1, V2) [m^3] at length d [m], guarded to stay positive past the end stops."""
        x = d - self.s_min
        v01, v02 = self.dead_volume_cap, self.dead_volume_rod
        g1, g2 = self._guard(v01), self._guard(v02)
        v1 = smooth_max(v01 + self.area_cap * x, g1 / 4, g1 / 2)
        v2 = smooth_max(v02 + self.area_rod * (self.stroke - x), g2 / 4, g2 / 2)
        return v1, v2

    def _guard(self, v0: Expr) -> Expr:
        """The volume the guard scales with: V0, or max(V0, volume_floor) with a floor."""
        return ca.fmax(v0, self.volume_floor) if self.volume_floor else v0

    def pressure_rates(self, d: Expr, ddot: Expr, p1: Expr, p2: Expr, q_a: Expr,
                       q_b: Expr) -> tuple[Expr, Expr]:
        """(P1', P2') [Pa/s], eq. (30) with the cavitation floor; flows q_a, q_b INTO chambers."""
        v1, v2 = self.volumes(d)
        leak = self.leakage * (p1 - p2)
        q1 = q_a - self.area_cap * ddot - leak
        q2 = q_b + self.area_rod * ddot + leak
        return (self.bulk_modulus(p1) / v1 * self._stretchable(q1, p1),
                self.bulk_modulus(p2) / v2 * self._stretchable(q2, p2))

    def _stretchable(self, q: Expr, p: Expr) -> Expr:
        """Net inflow q [m^3/s] with its outflow part faded out towards the cavitation floor."""
        return stretchable(q, p, self.cavitation_pressure, self.cavitation_band)

    def pressure_force(self, p1: Expr, p2: Expr, d: Expr | None = None) -> Expr:
        """A1 P1 - A2 P2 [N], extending the cylinder when positive (eq. 31); d unused."""
        return self.area_cap * p1 - self.area_rod * p2

    def end_stop_force(self, d: Expr, ddot: Expr) -> Expr:
        """Force of the end stops on the piston along +d [N] at length d [m], rate ddot [m/s].

        > 0 below s_min, < 0 past s_min + stroke, zero inside; it only ever pushes.
        """
        k, c, w = self.end_stop_stiffness, self.end_stop_damping, self.end_stop_width
        below = self.s_min - d  # penetration of the retracted-end stop
        beyond = d - (self.s_min + self.stroke)  # of the extended-end stop
        push_up = ca.fmax(0, k * smooth_ramp(below, w) - c * smooth_step(below, w) * ddot)
        push_down = ca.fmax(0, k * smooth_ramp(beyond, w) + c * smooth_step(beyond, w) * ddot)
        return push_up - push_down

    def hydraulic_stiffness(self, d: Expr, p1: Expr | None = None,
                            p2: Expr | None = None) -> Expr:
        """k_h = beta_e(P1) A1^2/V1 + beta_e(P2) A2^2/V2 [N/m] of the blocked cylinder.

        The pressures are needed only for a pressure-dependent bulk modulus; valid above
        the cavitation band.
        """
        if (p1 is None or p2 is None) and not isinstance(self.bulk_modulus,
                                                         ConstantBulkModulus):
            raise InputError("hydraulic_stiffness needs p1 and p2 for a pressure-dependent "
                             f"bulk modulus, got {self.bulk_modulus!r}")
        v1, v2 = self.volumes(d)
        return (self.bulk_modulus(p1) * self.area_cap**2 / v1
                + self.bulk_modulus(p2) * self.area_rod**2 / v2)
