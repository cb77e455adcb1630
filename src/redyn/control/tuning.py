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

In motion the PI is a proportional loop, and the oil column's damping there is what
bounds its gain, not the mode at rest (issue 27: on the forging manipulator retracting,
damping 0.015-0.06 and a valve gain 2-3x the probe's, the loop tuned at rest grew at
+5..+10 1/s and limit-cycled between the valve limits). Given the reference's velocity
range, each k_p,i is capped at its critical gain in the steady motions the reference
visits (``motion_margin.check_motions``: its fastest speed each way and half of it)
divided by GAIN_MARGIN; a capped cylinder's crossover is k_p,i K_v,i, and its k_i keeps
the PI zero at half of that crossover. The rest point is one of those checks (the mean of
creeps at ±4 mm/s, the friction sliding: motion_margin's notes; the double-rod crane's PI
hunted at rest, 9 Hz, with the linearization at standstill stable), and the caps are
applied in turn until none changes (a cylinder's critical gain depends on the others').

The PI's gain follows the reference's direction of motion (issue 22: extending, an
asymmetric cylinder's loop allows ~2.7x the retracting gain): ``kp_extending`` /
``kp_retracting`` are each the gain from the mode capped at the critical gain in that
direction's own checked motions (the other cylinders at their rest gains) / GAIN_MARGIN,
never below kp; kp (and k_i, which integrates at rest only) is the rest gain above.

A slewing machine's swing drive (a hydraulic motor turning the carriage, its d the slew
angle) has its own oil-column mode, far below the front's (1.1 Hz on the slewing excavator
against the cylinders' several Hz) and coupled to it only weakly (M_ψθ ~ 1 % of M_ψψ):
the swing's crossover is a tenth of the lowest mode led by the swing's velocity, the
cylinders' a tenth of the lowest mode led by a cylinder's (one ω_h on planar machines).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redyn.control.circuit import valve_numbers
from redyn.control.linearize import linearize
from redyn.control.motion_margin import cap_gains, check_motions, critical_gain
from redyn.control.trim import trim
from redyn.errors import InputError

BANDWIDTH_FRACTION = 0.15    # ω_c / ω_h
SWAY_FRACTION = 0.1          # ... on a machine with a hanging load (joint coordinates)
FEEDFORWARD_FRACTION = 0.1 / 3
INTEGRAL_RATIO = 2.0         # ω_c / (k_i / k_p)
PROBE_VELOCITY = 0.01        # m/s, the steady motions that measure K_v
GAIN_MARGIN = 2.0            # critical gain in the reference's motions / k_p (6 dB)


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
    # a swing drive's own (ω_h, ω_c) rad/s (None: no swing drive; see the module notes)
    swing: tuple[float, float] | None = None
    # the steady motions checked (motion_margin.MotionCheck; () without a velocity range)
    motions: tuple = ()
    # (m,) V/m: kp while the reference extends / retracts each cylinder, capped on that
    # direction's own motions (None: kp in both; see the module notes)
    kp_extending: np.ndarray | None = None
    kp_retracting: np.ndarray | None = None
    # the rotary drives among the actuators (a swing motor: its kp in V/rad, ḋ in rad/s)
    rotary: tuple[str, ...] = ()

    def gains_in(self, c) -> np.ndarray:
        """(m,) the gains the PI applies in the checked motion c: the moving cylinder's by
        its direction, the others' at rest."""
        k = np.array(self.kp, float)
        if not c.at_rest and self.kp_extending is not None:
            k[c.i] = (self.kp_extending if c.velocity > 0 else self.kp_retracting)[c.i]
        return k

    def margins(self) -> np.ndarray:
        """(m,) each cylinder's least critical gain in the checked motions over its kp
        (inf: no checked motion bounds it)."""
        out = np.full(len(self.kp), np.inf)
        for c in self.motions:
            crit = c.criticals if c.criticals is not None else np.where(
                np.arange(len(self.kp)) == c.i, c.critical_kp, np.inf)
            out = np.minimum(out, crit / self.kp)
        return out

    def growth_in_motion(self) -> float:
        """The largest real part (1/s) of the oil columns' eigenvalues of the loop closed by
        kp over the checked motions (-inf: none checked)."""
        return max((c.oscillatory_growth(self.gains_in(c)) for c in self.motions),
                   default=-np.inf)

    def describe(self) -> str:
        swing = ("" if self.swing is None else
                 f"; the swing drive's mode {self.swing[0] / (2 * np.pi):.3g} Hz, crossover "
                 f"{self.swing[1] / (2 * np.pi):.3g} Hz (kp, ki in V/rad, V/(rad s))")
        capped = [c for c in self.motions if np.isfinite(c.critical_kp)]
        motion = ""
        if self.motions:
            worst = {}
            for c in capped:
                if c.actuator not in worst or c.critical_kp < worst[c.actuator].critical_kp:
                    worst[c.actuator] = c
            bounds = ", ".join(
                f"{a} {c.critical_kp:.4g} V/{'rad' if a in self.rotary else 'm'} at "
                f"{c.velocity * 1e3:+.3g} {'mrad' if a in self.rotary else 'mm'}/s"
                for a, c in worst.items())
            by_direction = ("" if self.kp_extending is None else
                            f", kp extending {np.round(self.kp_extending, 4).tolist()}, "
                            f"retracting {np.round(self.kp_retracting, 4).tolist()} V/m")
            motion = (f"{by_direction}; in the reference's motions and at rest "
                      f"({len(self.motions)} checked) the "
                      f"critical kp {bounds or 'not reached'}, gain margin >= "
                      f"{min(self.margins().min(), 1e9):.3g}, the oil columns' growth "
                      f"<= {self.growth_in_motion():+.3g} 1/s")
        return (f"tuned from the linearized plant: lowest hydraulic mode "
                f"{self.hydraulic_mode / (2 * np.pi):.3g} Hz ({self.mode_state}), crossover "
                f"{self.crossover / (2 * np.pi):.3g} Hz = {self.fraction:.3g} of it{swing}; "
                f"kp = {np.round(self.kp, 4).tolist()} V/m, "
                f"ki = {np.round(self.ki, 4).tolist()} V/(m s){motion}")


def tune(system, z0, u0, p, period: float, fraction: float = BANDWIDTH_FRACTION,
         velocity_range=None) -> Tuning:
    """The gains for ``system`` (HydraulicSystem) started at z0 (n_z,) with inputs u0 (m,) V
    on parameters p (n_p,), sampled every ``period`` s, the crossover ``fraction`` of the
    lowest hydraulic mode; velocity_range (2, m): the reference's least and largest ḋ_ref
    (m/s), whose steady motions cap kp (None: not checked; joint coordinates: trim holds
    still only, not checked). See the module docstring."""
    lin = linearize(system, z0, u0, p)
    cylinders = system.model.mechanism.cylinders
    swing = [i for i, a in enumerate(system.actuator_names) if a not in cylinders]
    modes = hydraulic_modes(lin)
    if swing:
        swing_states = _velocity_states(system, [system.actuator_names[i] for i in swing])
        led = [x for x in modes if x[1] not in swing_states] or modes
        w_s = ([x for x in modes if x[1] in swing_states] or modes)[0][0]
    else:
        led = modes
    w_h, state = led[0]
    if system.coordinates == "joint":       # a faster loop pumps the hanging load's swing
        fraction = min(fraction, SWAY_FRACTION)
    w_c = min(fraction * w_h, 0.1 / period)
    w = np.full(system.n_act, w_c)
    extra = None
    if swing:
        extra = (w_s, min(fraction * w_s, 0.1 / period))
        w[swing] = extra[1]
    k_v = velocity_gains(system, z0, u0, p)
    kp = w / k_v
    motions = ()
    if velocity_range is not None and system.coordinates == "actuator":
        d0 = np.asarray(system.output_function(0, z0, u0, p)[0]).ravel()
        kp, motions = cap_gains(check_motions(system, d0, p, kp, velocity_range,
                                              GAIN_MARGIN), kp, GAIN_MARGIN)
        motions = tuple(motions)
        by_direction = [_by_direction(motions, kp, w / k_v, sign) for sign in (1, -1)]
        w = kp * k_v                   # (the capped cylinders' crossovers)
    else:
        by_direction = [None, None]
    return Tuning(kp, kp * w / INTEGRAL_RATIO, w_c, w_h, state, k_v, fraction, extra,
                  motions, *by_direction, tuple(system.actuator_names[i] for i in swing))


def _by_direction(motions, kp, kp_mode, sign: int) -> np.ndarray:
    """(m,) V/m each cylinder's gain in its motions of one direction (sign +1: extending):
    the gain from the mode, capped at the least critical gain in those motions (the
    others at rest; searched up to GAIN_MARGIN x the mode's gain) / GAIN_MARGIN; kp where
    the reference does not move it that way."""
    out = np.array(kp, float)
    for i in range(len(out)):
        upper = GAIN_MARGIN * max(kp_mode[i] / kp[i], 1.0)
        crit = [critical_gain(c, kp, i, upper) for c in motions
                if c.i == i and not c.at_rest and np.sign(c.velocity) == sign]
        if crit:
            out[i] = max(kp[i], min(kp_mode[i], min(crit) / GAIN_MARGIN))
    return out


def _velocity_states(system, actuators) -> set[str]:
    """The velocity state names of the swing drives ``actuators``: ḋ in actuator space,
    the slew angle's rate in joint space."""
    mech = system.model.mechanism
    out = {f"ddot_{a}" for a in actuators}
    if mech.slew is not None:
        out.add(f"{mech.coordinates[mech.slew.coordinate].name}_dot")
    return out


def hydraulic_mode(lin) -> tuple[float, str]:
    """(ω_h rad/s, its cylinder's velocity state): the lowest oil-column mode at a
    linearization (``hydraulic_modes``)."""
    return hydraulic_modes(lin)[0]


def hydraulic_modes(lin) -> list[tuple[float, str]]:
    """[(ω_h rad/s, the velocity state that leads it)] of the m oil-column modes at a
    linearization, lowest first, from the springs the chambers put on the mechanism,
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
    order = order[np.argsort(lam.real[order])]
    k = order[0]
    if not (np.isfinite(lam[k].real) and lam[k].real > 0):
        raise InputError("the built-in controller cannot tune itself: the chambers put no "
                         "stiffness on the mechanism at the start; give the gains (kp, ki)")
    return [(float(np.sqrt(lam[j].real)), names[vel[int(np.argmax(np.abs(vec[:, j])))]])
            for j in order if np.isfinite(lam[j].real) and lam[j].real > 0]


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
