"""The swing brake's lock in the state-space model (``system.HydraulicSystem``).

The holding brake of a swing drive (``hydraulics/swing_motor.py``) has a discrete state,
the parameter ``<drive>.brake_locked`` b of p (0: released or slipping, 1: engaged), that
``brake_events.py`` switches between the integrator's calls. Engaged, the swing is locked
and the brake's torque λ is the reaction that keeps the slew angle's acceleration at zero.
The machine's accelerations are affine in λ (λ adds to the swing drive's torque f_i), so

    λ* = −ψ̈(λ = 0) / g,      g = ∂ψ̈/∂λ = (D_d⁻¹)_ii  (= J_i M⁻¹ J_iᵀ in joint form)  [N m]

is the torque the brake must hold (``brake_needed``, computed in either state), and with
b = 1 the rates of ψ and ψ̇ are set to zero exactly, every other rate taken at λ = λ*: the
front moves on the locked carriage, its centrifugal and inertial coupling held by λ*.
``brake_impulse`` = ∂ż/∂λ is the direction of the velocity jump of a plastic lock: at
engagement ż_vel += Λ ∂ż/∂λ with Λ = −ψ̇/g brings ψ̇ to zero and leaves the other
velocities as momentum requires (kinetic energy lost: ½ ψ̇²/g).
"""

from __future__ import annotations

import casadi as ca

#: The outputs a system with a brake adds to its series (each (1,), the impulse (n_z,)).
BRAKE_OUTPUTS = ("brake_torque", "brake_needed", "brake_gain", "brake_impulse")


def brake_drive(drives) -> int | None:
    """The index of the one drive with a holding brake, or None."""
    found = [i for i, dr in enumerate(drives) if dr.brake is not None]
    return found[0] if found else None


def lock(zdot, outputs: dict, lam, acceleration, locked, rows, sliding) -> tuple:
    """(ż, outputs) with the brake's lock built in (module docstring).

    zdot (n_z,) and outputs: the free system's, with the symbol lam (the brake's reaction,
    added to the swing drive's torque); acceleration: ψ̈ (the swing drive's d̈) in lam;
    locked: the symbol b; rows: the indices of ψ and ψ̇ in z; sliding: the sliding brake's
    torque as subtracted from the drive's torque (``SwingBrake.torque_on``)."""
    g = ca.jacobian(acceleration, lam)
    needed = -ca.substitute(acceleration, lam, ca.SX(0)) / g
    impulse = ca.densify(ca.jacobian(zdot, lam))
    reaction = locked * needed
    keep = [1 - locked if k in rows else 1 for k in range(zdot.numel())]
    zdot = ca.vertcat(*keep) * ca.substitute(zdot, lam, reaction)
    out = {k: ca.substitute(v, lam, reaction) for k, v in outputs.items()}
    out.update(brake_torque=reaction - (1 - locked) * sliding, brake_needed=needed,
               brake_gain=g, brake_impulse=impulse)
    return zdot, out
