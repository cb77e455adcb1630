"""A swing driven by two cylinders pushing a crank on the slew post, cross-connected to one
valve (backhoe loaders, knuckle and timber cranes): one extends while the other retracts.

The drive's coordinate is the slew angle ψ [rad], as for the motor and the rack. Cylinder k
(k = 1, 2, identical: areas A1, A2, stroke, s_min, dead volumes) has the length d_k(ψ),
J_k = ∂d_k/∂ψ and H_k = ∂J_k/∂ψ of its crank (``mechanics/crank.py``, closed form by screw
theory). The valve's port A feeds the cap of cylinder 1 and the rod of cylinder 2, port B the
rod of 1 and the cap of 2 (the cross connection), so cylinder 1 extending turns +ψ.

Joined volumes: the two chambers on one port are one volume at one pressure (P_A: cap 1 +
rod 2, P_B: rod 1 + cap 2). That is right when the cross lines are short and wide (their
pressure drop and the oil's travel time between the chambers are small against the
valve's); the state keeps two pressures like the rack's, so every capability (FMU,
identification, control) sees the drive as a two-port actuator. With V1(d), V2(d) a
cylinder's cap and rod volumes (``chamber.Cylinder``, its volume guard):

    V_A = V1(d_1) + V2(d_2),   V_B = V2(d_1) + V1(d_2)                        [m^3]
    a_A = A1 J_1 − A2 J_2 = ∂V_A/∂ψ,    a_B = A2 J_1 − A1 J_2 = −∂V_B/∂ψ       [m^3/rad]
    P_A' = β_e/V_A (q_a − a_A ψ̇ − 2 C_t (P_A − P_B) − q_rA)
    P_B' = β_e/V_B (q_b + a_B ψ̇ + 2 C_t (P_A − P_B) − q_rB)                   [Pa/s]
    F_1 = A1 P_A − A2 P_B,   F_2 = A1 P_B − A2 P_A                             [N]
    τ = J_1 F_1 + J_2 F_2 = a_A P_A − a_B P_B                                  [N m]

(C_t each cylinder's internal leakage, cap to rod, so A → B twice; q_rA, q_rB port reliefs
to the tank, the rack's law, ``rack.port_relief_flow``; the cavitation floor on each port as
for a cylinder's chamber). Power: τ ψ̇ = P_A a_A ψ̇ − P_B a_B ψ̇, the oil's P V̇ of both ports.
The end stops act on each piston, τ_es = Σ J_k F_es,k(d_k, J_k ψ̇). The pair turns the slew
from both ports while a_A > 0 and a_B > 0 (``io/spatial.py`` refuses a range where either
vanishes); one cylinder may pass its dead centre (J_k = 0) on the way, the other then drives.
The cylinders' own masses are not modelled (they are small against the carriage's).
"""

from __future__ import annotations

from dataclasses import dataclass

from redyn.hydraulics.base import Expr
from redyn.hydraulics.chamber import Cylinder
from redyn.hydraulics.rack import port_relief_flow
from redyn.mechanics.crank import Crank, port_levers


@dataclass(frozen=True)
class TwinCylinderDrive:
    """Two identical cylinders (``cylinder``: areas, stroke, s_min, dead volumes, leakage,
    oil) on their cranks (Crank, Crank), cross-connected (module docstring); the interface of
    ``SwingMotor`` and ``RackDrive``, its d the slew angle [rad]."""

    cylinder: Cylinder
    cranks: tuple[Crank, Crank]
    relief_setting: Expr | None = None   # p_r [Pa] above the tank, None: no port reliefs
    tank_pressure: Expr = 0.0            # p_t [Pa], where the reliefs discharge

    def kinematics(self, d: Expr) -> tuple[tuple, tuple, tuple]:
        """((d_1, d_2) [m], (J_1, J_2) [m/rad], (H_1, H_2) [m/rad²]) at ψ = d [rad]."""
        k1, k2 = (c.kinematics(d) for c in self.cranks)
        return (k1[0], k2[0]), (k1[1], k2[1]), (k1[2], k2[2])

    def swallows(self, d: Expr) -> tuple[Expr, Expr]:
        """(a_A, a_B) [m^3/rad]: ∂V_A/∂ψ and −∂V_B/∂ψ at ψ = d."""
        _, (j1, j2), _ = self.kinematics(d)
        return port_levers(j1, j2, self.cylinder.area_cap, self.cylinder.area_rod)

    def volumes(self, d: Expr) -> tuple[Expr, Expr]:
        """(V_A, V_B) [m^3]: cap 1 + rod 2, rod 1 + cap 2 at ψ = d."""
        (d1, d2), _, _ = self.kinematics(d)
        (c1, r1), (c2, r2) = self.cylinder.volumes(d1), self.cylinder.volumes(d2)
        return c1 + r2, r1 + c2

    def relief_flows(self, p1: Expr, p2: Expr) -> tuple[Expr, Expr]:
        """(q_rA, q_rB) [m^3/s] out of ports A and B through their port reliefs."""
        return (port_relief_flow(self.relief_setting, p1, self.tank_pressure),
                port_relief_flow(self.relief_setting, p2, self.tank_pressure))

    def pressure_rates(self, d: Expr, ddot: Expr, p1: Expr, p2: Expr, q_a: Expr,
                       q_b: Expr) -> tuple[Expr, Expr]:
        """(P_A', P_B') [Pa/s] at ψ = d, ψ̇ = ddot; q_a, q_b the valve flows into A, B."""
        c = self.cylinder
        v_a, v_b = self.volumes(d)
        s_a, s_b = self.swallows(d)
        q_r1, q_r2 = self.relief_flows(p1, p2)
        leak = 2 * c.leakage * (p1 - p2)
        qa = q_a - s_a * ddot - leak - q_r1
        qb = q_b + s_b * ddot + leak - q_r2
        return (c.bulk_modulus(p1) / v_a * c._stretchable(qa, p1),
                c.bulk_modulus(p2) / v_b * c._stretchable(qb, p2))

    def forces(self, p1: Expr, p2: Expr) -> tuple[Expr, Expr]:
        """(F_1, F_2) [N] of the two pistons, extending when positive."""
        return (self.cylinder.pressure_force(p1, p2), self.cylinder.pressure_force(p2, p1))

    def pressure_force(self, p1: Expr, p2: Expr, d: Expr | None = None) -> Expr:
        """τ = J_1 F_1 + J_2 F_2 [N m] at the slew axis at ψ = d (needed: the levers change
        with ψ), towards +ψ when positive."""
        if d is None:
            raise TypeError("TwinCylinderDrive.pressure_force needs the slew angle d")
        _, (j1, j2), _ = self.kinematics(d)
        f1, f2 = self.forces(p1, p2)
        return j1 * f1 + j2 * f2

    def end_stop_force(self, d: Expr, ddot: Expr) -> Expr:
        """Σ J_k F_es,k(d_k, J_k ψ̇) [N m]: both pistons' end stops at the slew axis."""
        (d1, d2), (j1, j2), _ = self.kinematics(d)
        es = self.cylinder.end_stop_force
        return j1 * es(d1, j1 * ddot) + j2 * es(d2, j2 * ddot)

    def hydraulic_stiffness(self, d: Expr, p1: Expr | None = None,
                            p2: Expr | None = None) -> Expr:
        """k_h = β_e(P_A) a_A²/V_A + β_e(P_B) a_B²/V_B [N m/rad] of the blocked pair."""
        c = self.cylinder
        if p1 is None or p2 is None:     # the cylinder's check of a pressure-dependent β_e
            c.hydraulic_stiffness(c.s_min, p1, p2)
        v_a, v_b = self.volumes(d)
        s_a, s_b = self.swallows(d)
        return c.bulk_modulus(p1) * s_a**2 / v_a + c.bulk_modulus(p2) * s_b**2 / v_b
