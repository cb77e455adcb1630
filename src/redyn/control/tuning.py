"""Gains of the built-in controllers tuned from the linearized plant at the start of a run.

A valve-driven cylinder under position feedback is, to first order, an integrator of gain
K_v (m/s per effective volt, the deadband removed) behind its lightly damped hydraulic
mode ω_h (the oil columns against the load's mass). The loop gain K = k_p K_v is its
crossover; with hydraulic damping ζ_h the loop is stable only for K < 2 ζ_h ω_h, and
ζ_h is 0.05-0.2 on these machines. So, per cylinder i:

    ω_c   = BANDWIDTH_FRACTION · ω_h        (ω_h: the lowest hydraulic mode of A at z0)
    k_p,i = ω_c / K_v,i                     (V/m)
    k_i,i = k_p,i · ω_c / INTEGRAL_RATIO    (V/(m s); the PI zero at half of ω_c)

BANDWIDTH_FRACTION is 0.15 (0.1 before issue 22: the knuckle crane, 4 Hz mode, and the
loader crane, 2.2 Hz, were still 2.2 mm off or creeping 1.6 mm 0.9 s after a 10 mm
move), kept at 0.1 (SWAY_FRACTION) in joint coordinates, where a faster loop pumps a
hanging load's swing (the luffing boom: 4 mm off). The PI integrates only while the
reference rests (controllers.py, HOLD_SPEED): on the integrating valve-cylinder plant
the ramp's following error integrated during a move comes back as an overshoot.

ω_h is the lowest oil-column mode at the start (``hydraulic_mode``: the chambers'
springs on the mechanism, from ``linearize``; a pendulum's sway is not one: the loop is
kept below the hydraulics, not below the load's swing). K_v,i comes from operating
points, not from the linearization at rest (whose smoothed Coulomb friction adds an
artificial F_c/v_s of damping): ``trim`` at ḋ_i = ±PROBE_VELOCITY, K_v,i = Δḋ /
Δ(effective u). The crossover is also kept a tenth below the control rate (ω_c ≤ 0.1 /
T). With a feedforward (``ModelBasedController``) the feedback only corrects the
inverse model's error: its crossover is a third of that (``FEEDFORWARD_FRACTION``), as
higher feedback gains there excite the oil columns in motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redyn.control.circuit import valve_numbers
from redyn.control.linearize import linearize
from redyn.control.trim import trim
from redyn.errors import InputError

BANDWIDTH_FRACTION = 0.15    # ω_c / ω_h
SWAY_FRACTION = 0.1          # ... on a machine with a hanging load (joint coordinates)
FEEDFORWARD_FRACTION = 0.1 / 3
INTEGRAL_RATIO = 2.0         # ω_c / (k_i / k_p)
PROBE_VELOCITY = 0.01        # m/s, the steady motions that measure K_v


@dataclass(frozen=True)
class Tuning:
    """kp (m,) V/m, ki (m,) V/(m s), the crossover ω_c (rad/s), the lowest hydraulic mode
    ω_h (rad/s) and its state, and K_v (m,) m/(V s)."""

    kp: np.ndarray
    ki: np.ndarray
    crossover: float
    hydraulic_mode: float
    mode_state: str
    velocity_gain: np.ndarray
    fraction: float = BANDWIDTH_FRACTION

    def describe(self) -> str:
        return (f"tuned from the linearized plant: lowest hydraulic mode "
                f"{self.hydraulic_mode / (2 * np.pi):.3g} Hz ({self.mode_state}), crossover "
                f"{self.crossover / (2 * np.pi):.3g} Hz = {self.fraction:.3g} of it; kp = "
                f"{np.round(self.kp, 4).tolist()} V/m, "
                f"ki = {np.round(self.ki, 4).tolist()} V/(m s)")


def tune(system, z0, u0, p, period: float, fraction: float = BANDWIDTH_FRACTION) -> Tuning:
    """The gains for ``system`` (HydraulicSystem) started at z0 (n_z,) with inputs u0 (m,) V
    on parameters p (n_p,), sampled every ``period`` s, the crossover ``fraction`` of the
    lowest hydraulic mode (see the module docstring)."""
    w_h, state = hydraulic_mode(linearize(system, z0, u0, p))
    if system.coordinates == "joint":       # a faster loop pumps the hanging load's swing
        fraction = min(fraction, SWAY_FRACTION)
    w_c = min(fraction * w_h, 0.1 / period)
    k_v = velocity_gains(system, z0, u0, p)
    kp = w_c / k_v
    return Tuning(kp, kp * w_c / INTEGRAL_RATIO, w_c, w_h, state, k_v, fraction)


def hydraulic_mode(lin) -> tuple[float, str]:
    """(ω_h rad/s, its cylinder's velocity state): the lowest oil-column mode at a
    linearization, from the springs the chambers put on the mechanism,
    K = −(∂accelerations/∂pressures)(∂pressure rates/∂velocities) — M⁻¹Jᵀ K_h J in joint
    space, D_d⁻¹ K_h in actuator space, K_h = diag β (A1²/V1 + A2²/V2) — whose m nonzero
    eigenvalues are ω². Friction, its smoothing and gravity's stiffness do not enter (the
    blocked-valve oil columns: 8.6 and 14.3 Hz on the forging manipulator at rest)."""
    names = lin.state_names
    vel = [k for k, n in enumerate(names) if n.startswith("ddot") or n.endswith("_dot")]
    pre = [k for k, n in enumerate(names) if n.startswith(("p_cap", "p_rod"))]
    K = -lin.A[np.ix_(vel, pre)] @ lin.A[np.ix_(pre, vel)]
    lam, vec = np.linalg.eig(K)
    order = np.argsort(-lam.real)[:len(pre) // 2]          # the m oil columns
    k = order[int(np.argmin(lam.real[order]))]
    if not (np.isfinite(lam[k].real) and lam[k].real > 0):
        raise InputError("the built-in controller cannot tune itself: the chambers put no "
                         "stiffness on the mechanism at the start; give the gains (kp, ki)")
    return float(np.sqrt(lam[k].real)), names[vel[int(np.argmax(np.abs(vec[:, k])))]]


def velocity_gains(system, z0, u0, p) -> np.ndarray:
    """K_v (m,) m/s per effective volt of each cylinder at the lengths of z0 (see the module
    docstring)."""
    m = system.n_act
    nums = valve_numbers(system, p)
    u_db = np.array([nums[f"{a}.deadband"] / nums[f"{a}.valve_gain"]
                     for a in system.actuator_names])
    d = np.asarray(system.output_function(0, z0, u0, p)[0]).ravel()
    eff = lambda u, i: np.sign(u) * max(abs(u) - u_db[i], 0.0)
    out, failed = np.zeros(m), []
    for i, a in enumerate(system.actuator_names):
        points = [(0.0, eff(u0[i], i))]
        for v in (PROBE_VELOCITY, -PROBE_VELOCITY):
            if system.coordinates == "joint":
                break
            ddot = np.zeros(m)
            ddot[i] = v
            try:
                points.append((v, eff(trim(system, d, ddot, p).u[i], i)))
            except InputError:
                continue
        if len(points) < 2:      # joint coordinates: the flow gain at the start
            out[i] = _flow_gain(system, z0, u0, p, i)
        else:
            v, e = np.array(points).T
            slope = np.polyfit(e, v, 1)[0] if np.ptp(e) > 0 else 0.0
            out[i] = slope
        if not (np.isfinite(out[i]) and out[i] > 0):
            failed.append(a)
    if failed:
        raise InputError(f"the built-in controller cannot tune itself: no velocity gain of "
                         f"{', '.join(failed)} at the start (the valve does not move the "
                         "cylinder there); give the gains (kp, ki)")
    return out


def _flow_gain(system, z0, u0, p, i) -> float:
    """K_v of cylinder i from the valve's flow gain into the cap, ∂Ṗ1/∂u over the cap
    chamber's stiffness −∂Ṗ1/∂ḋ_i (joint coordinates, where trim holds still only)."""
    names, m, n = system.state_names(), system.n_act, system.model.n
    k1 = names.index(f"p_cap_{system.actuator_names[i]}")
    lin = linearize(system, z0, u0, p)
    J = np.asarray(system.output_function(0, z0, u0, p)[list(system.outputs).index("J")])
    J = J.ravel().reshape((m, n), order="F")
    dqdot = np.linalg.pinv(J)[:, i]            # the joint rates that move only cylinder i
    stiffness = -float(lin.A[k1, n:2 * n] @ dqdot)
    # the secant of the flow over a tenth of the valve's range away from the deadband
    nums = valve_numbers(system, p)
    a = system.actuator_names[i]
    u_max, u_db = 1 / nums[f"{a}.valve_gain"], nums[f"{a}.deadband"] / nums[f"{a}.valve_gain"]
    step = 0.1 * u_max * (1.0 if u0[i] >= 0 else -1.0)
    u1 = np.array(u0, float)
    u1[i] = np.sign(step) * max(abs(u0[i]), u_db) + step
    rate = lambda u: float(np.array(system.rhs(0, z0, u, p))[k1, 0])
    flow = (rate(u1) - rate(np.asarray(u0, float))) / (u1[i] - u0[i])
    return flow / stiffness if stiffness > 0 else float("nan")
