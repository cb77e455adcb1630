"""Model-based feedforward: the inverse model along a desired cylinder motion d(t).

1. Forces (eq. 15): f = D_d(d) d̈ + C_d(d, ḋ) ḋ + G_d(d), exactly, from the symbolic model.
2. The pressure force that delivers them, F = f + F_friction(ḋ) (eq. 31, the smoothed
   Coulomb term as in the simulator), shared between the chambers by the valve.
3. The chamber flows (eq. 30) q_a* = A1 ḋ + C_t (P1 − P2) + V1/β Ṗ1 and
   q_b* = −A2 ḋ − C_t (P1 − P2) + V2/β Ṗ2, and the valve input that passes them
   (``valve_inverse``: the pressure-compensated valve's flow-gain polynomial and deadband
   inverted, or the 4/3 valve's edges). The compressibility terms V/β Ṗ need the pressures
   themselves: a few passes, each with Ṗ from the previous one (np.gradient on the grid),
   converge to the inverse of the full eq. 33 (the remaining error is the grid's).
   A swing motor (τ = η a Δp, flows a ψ̇) is the ideal motor a on τ / η.

Where the demand exceeds the valve (beyond full opening) or the supply (the meter-in
chamber above P_s − ΔP: the compensator saturates), or a chamber would cavitate, the
result flags the samples and ``warnings`` names the first time and the extent.

The circuit is the model file's (control/circuit.py): its oil, friction kind and valve
(pressure-compensated, or 4/3: quasi-static, but where the valve crosses a closed centre
from rest or at a reversal of the motion a march in the pressures with the compression
flows, the crossing spread over one spool period, control/march_43.py; the compression flows from
beta_e(P) of the fluid's law; a servo valve and a valve behind a counterbalance valve by
the same edge inversion on the valve's own flow law, control/valve_inverse.py); spool dynamics are
inverted as a lead (``spool_lead``). A supply with a pressure state (pump with relief
valve, load sensing) is taken quasi-static: p_s at every sample is the steady pressure of
its own law for the flow the valves draw (control/supply_inverse.py), found by a few
passes of a fixed point; where the pump cannot deliver, "supply" is flagged. On an
underactuated machine (a hanging load) the forces of step 1 come from the constrained
joint-space motion, the hanging coordinates swinging freely (control/hanging.py).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import casadi as ca
import numpy as np

from redyn.control.circuit import control_circuit
from redyn.control.hanging import hanging_forces
from redyn.control.march_43 import cross_centre, march_43, spool_period
from redyn.control.prepared import remembered
from redyn.control.supply_inverse import drawn_flows, steady_supply_pressure
from redyn.control.trajectory import Trajectory, check_trajectory, trajectory
from redyn.control.trim import trim
from redyn.control.valve_inverse import invert_43, invert_edges, march_compensated
from redyn.errors import InputError
from redyn.hydraulics import PressureCompensatedValve
from redyn.hydraulics.valve_4_3 import ProportionalValve43
from redyn.io.files import atomic_write
from redyn.mechanics.model import Model
from redyn.native.function import NativeFunction
from redyn.plant.rest import levers
from redyn.plant.simulate import MAX_SAMPLES
from redyn.plant.system import HydraulicSystem


@dataclass(frozen=True, eq=False)
class FeedforwardResult:
    """The inverse model on times t (N,) s; per cylinder (N, m): d (m), ddot (m/s),
    dddot (m/s²), force f (N, eq. 15), p_cap, p_rod (Pa), q_a, q_b (m³/s into the
    chambers), u (V); limited: {"valve" | "supply" | "cavitation": (N, m) bool}."""

    t: np.ndarray
    d: np.ndarray
    ddot: np.ndarray
    dddot: np.ndarray
    force: np.ndarray
    p_cap: np.ndarray
    p_rod: np.ndarray
    q_a: np.ndarray
    q_b: np.ndarray
    u: np.ndarray
    limited: Mapping[str, np.ndarray]
    actuators: tuple[str, ...]
    warnings: tuple[str, ...] = ()

    def initial_state(self) -> np.ndarray:
        """z (4m,) of the actuator-space system at t[0]: [d, ḋ, P1, P2] per cylinder."""
        return np.ravel(np.column_stack([self.d[0], self.ddot[0], self.p_cap[0], self.p_rod[0]]))

    def columns(self) -> list[tuple[str, str, np.ndarray]]:
        units = {"d": "m", "ddot": "m/s", "dddot": "m/s^2", "force": "N", "p_cap": "Pa",
                 "p_rod": "Pa", "q_a": "m^3/s", "q_b": "m^3/s", "u": "V"}
        cols = [("t", "s", self.t)]
        for key, unit in units.items():
            arr = getattr(self, key)
            cols += [(f"{key}_{a}", unit, arr[:, i]) for i, a in enumerate(self.actuators)]
        for key, arr in self.limited.items():
            cols += [(f"limited_{key}_{a}", "-", arr[:, i].astype(float))
                     for i, a in enumerate(self.actuators)]
        return cols

    def to_csv(self, path, overwrite: bool = False) -> Path:
        """Every series with units in the header; never overwrites unless asked."""
        path = Path(path)
        cols = self.columns()
        with atomic_write(path, overwrite) as fh:
            fh.write("# redyn feedforward (inverse model)\n")
            for w in self.warnings:
                fh.write(f"# warning: {w}\n")
            fh.write(", ".join(f"{n} [{u}]" for n, u, _ in cols) + "\n")
            np.savetxt(fh, np.column_stack([c[2] for c in cols]), delimiter=", ", fmt="%.10g")
        return path


_INVERSE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # system -> compiled


def _inverse_dynamics(system: HydraulicSystem):
    """(f(d, ḋ, d̈, p) -> D_d d̈ + C_d ḋ + G_d, its compiled NativeFunction or None),
    once per system."""
    if system not in _INVERSE:
        s = system.symbolic
        a = ca.SX.sym("a", system.n_act)
        f = ca.Function("inverse_dynamics", [s.d_sym, s.ddot_sym, a, system.p],
                        [ca.mtimes(s.D_d, a) + s.Cd_dd + s.G_d])
        try:
            native = NativeFunction(f)
        except RuntimeError:            # no compiler: CasADi's virtual machine
            native = None
        _INVERSE[system] = (f, native)
    return _INVERSE[system]


_STARTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()   # system -> {key: z}


def _trimmed(system: HydraulicSystem, d, dd, p) -> np.ndarray:
    """``trim(system, d, dd, p).z``, remembered per system for a repeated run (the trim
    is tens of ms; a refusal is not remembered: ``prepared.remembered``)."""
    key = b"".join(np.asarray(a, float).tobytes() for a in (d, dd, p))
    # (owner None: the cache is already the system's; the system itself in its values
    # would keep the weak key alive)
    return remembered(_STARTS.setdefault(system, {}), key, None,
                      lambda: trim(system, d, dd, p).z).copy()


def _forces(system: HydraulicSystem, p, d, dd, ddd) -> np.ndarray:
    """f (N, m) = D_d d̈ + C_d ḋ + G_d along the samples (eq. 15), with the inertial
    parameters of p (n_p,): looped in C (compiled once per system), else the virtual
    machine's map."""
    f, native = _inverse_dynamics(system)
    if native is not None:
        return native.batch(d, dd, ddd, np.broadcast_to(np.asarray(p, float),
                                                        (len(d), len(p))))
    mapped = f.map("inverse_dynamics_map", "serial", len(d), [3], [])
    return np.array(mapped(d.T, dd.T, ddd.T, ca.DM(p))).T


def feedforward(model: Model, reference: Mapping[str, object] | Trajectory, t=None, *,
                duration: float | None = None, sample_period: float = 1e-3,
                parameters: Mapping[str, float] | None = None,
                system: HydraulicSystem | None = None) -> FeedforwardResult:
    """The feedforward valve inputs along ``reference`` ({cylinder: expression of t |
    number | Input}, or a Trajectory) at times t (s; default every sample_period over
    duration, default the model's experiment). See the module docstring."""
    traj = trajectory(model, reference)
    if t is None:
        exp = model.mechanism.experiment
        T = duration if duration is not None else (exp.duration if exp else None)
        if T is None or not T > 0 or not np.isfinite(T):
            raise InputError(f"give the times t or a positive duration (--duration), got {T}")
        if isinstance(sample_period, bool) or not isinstance(sample_period, (int, float)) \
                or not (np.isfinite(sample_period) and sample_period > 0):
            raise InputError("the sample period (--sample-period) must be a positive number "
                             f"of seconds, got {sample_period!r}")
        if T / sample_period > MAX_SAMPLES:
            raise InputError(f"{T:g} s sampled every {sample_period:g} s is "
                             f"{T / sample_period:.3g} samples (--duration, --sample-period), "
                             f"more than {MAX_SAMPLES:.0e}")
        t = np.linspace(0, T, int(round(T / sample_period)) + 1)
    t = np.asarray(t, float)
    if t.ndim != 1 or len(t) < 3 or np.any(np.diff(t) <= 0):
        raise InputError("feedforward needs at least 3 increasing times")
    d, dd, ddd, _ = traj.evaluate(t)
    check_trajectory(model, t, d, every=max(1, len(t) // 1000))
    if system is None:             # (the inputs checked first: building it takes seconds)
        system = HydraulicSystem(model, "actuator" if model.fully_actuated else None)
    pv = system.parameter_vector(parameters)
    pars = dict(zip(system.parameter_names, pv))
    mech = model.mechanism
    circuit = control_circuit(system, pv)
    if model.fully_actuated:
        f = _forces(system, pv, d, dd, ddd)
    else:                        # the hanging coordinates swing: the constrained motion
        exp = mech.experiment
        q0 = np.asarray(exp.initial_q if exp else mech.q_reference, float)
        f, _ = hanging_forces(system, pv, traj, t, q0)
    z_start = None               # the steady state at t[0] (at rest: the trimmed hold)
    if model.fully_actuated:
        try:
            z_start = _trimmed(system, d[0], dd[0], pv)
        except InputError:       # beyond the valve already (or a supply trim refuses)
            pass
    if z_start is None:          # (or joint space): rod pressures of 2 MPa
        lv = [levers(a, x, float(d[0, i]), pars)                      # f = a1 P1 − a2 P2
              for i, (a, x) in enumerate(mech.actuators.items())]
        z_start = np.ravel([[0, 0, (f[0, i] + a2 * 2e6) / a1, 2e6]
                            for i, (a1, a2) in enumerate(lv)])
    N, m = d.shape
    sup = circuit.supply
    ps = circuit.p_supply
    p_ls = None
    drop = None
    passes = 1 if sup.n_states == 0 else 4     # the supply's steady pressure: a fixed point
    for k in range(passes):      # (a 4/3 valve's march on the last pass only: the supply's
        out = [_invert_cylinder(system, circuit, pars, i, name, act, t, d, f, dd, ps, z_start,
                                p_ls, drop, k == passes - 1)   # fixed point on the others)
               for i, (name, act) in enumerate(mech.actuators.items())]
        if sup.n_states == 0:
            break
        q_p, signal = np.zeros(N), np.full(N, circuit.p_tank)
        for i, name in enumerate(mech.actuators):
            valve = circuit.drives[name].valve
            q, g = drawn_flows(valve, out[i]["xv"], out[i]["p1"], out[i]["p2"], ps,
                               circuit.p_tank, p_ls)
            q_p, signal = q_p + q, np.maximum(signal, g)
        p_ls = signal if sup.load_sensing else None
        ps, short = steady_supply_pressure(sup, q_p, p_ls)
        drop = np.maximum(ps - p_ls, 1e5) if sup.load_sensing else None
    P1, P2, U, QA, QB = (np.column_stack([o[k] for o in out])
                         for k in ("p1", "p2", "u", "qa", "qb"))
    limited = {k: np.column_stack([o["flags"][k] for o in out])
               for k in ("valve", "supply", "cavitation")}
    if sup.n_states:           # the pump cannot deliver what the valves draw
        limited["supply"] |= short[:, None]
    return FeedforwardResult(t, d, dd, ddd, f, P1, P2, QA, QB, U, limited,
                             tuple(model.actuator_names), _warnings(t, limited, U, mech))


def _invert_cylinder(system, circuit, pars, i, name, act, t, d, f, dd, ps, z_start, p_ls,
                     drop, march=True):
    """One cylinder's inverse at supply pressures ps (N,) Pa (``march``: a 4/3 valve's
    march, else its quasi-static inverse only): {"u" (V, the spool lead included), "xv"
    (the steady spool position), "p1", "p2" (Pa), "qa", "qb" (m³/s), "flags"}."""
    h = act.hydraulics
    A1, A2 = h.area_cap, h.area_rod
    drive = circuit.drives[name]
    valve = drive.valve
    pt, N = circuit.p_tank, len(t)
    F = drive.with_friction(f[:, i], dd[:, i], pars.get(f"{name}.coulomb_friction", 0.0),
                            pars[f"{name}.viscous_friction"], system.options.coulomb_smoothing)
    x, xdot, stroke = d[:, i] - act.s_min, dd[:, i], act.stroke
    motor = h.cylinder == "motor"                     # a swing motor: constant volumes
    if h.cylinder == "rack":     # x = r ψ + x_0 (hydraulics/rack.py): the planar cylinder's
        r = pars[f"{name}.pinion_radius"]             # inverse on the constant J = r
        x, xdot, F = r * d[:, i] + pars[f"{name}.rack_offset"], r * dd[:, i], F / r
        stroke = pars[f"{name}.rack_stroke"]
    if motor:    # τ = η a Δp, the motor's flows a ψ̇ (hydraulics/swing_motor.py; η is
        # mechanical only, C_t the volumetric losses): an ideal motor a on the torque τ / η
        eta = pars[f"{name}.efficiency"]
        A1 = A2 = levers(name, act, d[0, i], pars)[0] / eta    # a = i D / 2π (run time)
        F = F / eta
    V1 = pars[f"{name}.dead_volume_cap"] + (0 * x if motor else A1 * x)
    V2 = pars[f"{name}.dead_volume_rod"] + (0 * x if motor else A2 * (stroke - x))
    ct = pars[f"{name}.leakage"]
    if h.cylinder == "twin":     # two cylinders on a crank (hydraulics/twin_cylinders.py):
        # ports A, B as a cylinder whose areas are the levers a_A(ψ), a_B(ψ) (m³/rad), its
        # chambers the joined volumes, F the torque, both cylinders leaking A -> B
        A1, A2, V1, V2 = h.cranks.ports(d[:, i], A1, A2, pars[f"{name}.dead_volume_cap"],
                                        pars[f"{name}.dead_volume_rod"])
        x, xdot, ct = d[:, i], dd[:, i], 2 * ct
    compensated = isinstance(valve, PressureCompensatedValve)
    if compensated:
        beta = circuit.constant_bulk_modulus     # a number: the march in C
        if beta is None:         # the fluid's law beta_e(P), at the previous sample
            beta = _beta_of(circuit)
        u, p1, p2, flags = march_compensated(valve, t, F, xdot, V1, V2, A1, A2, ct,
                                             beta, ps, pt, z_start[4 * i + 2:4 * i + 4], drop)
    else:                # quasi-static: the edge inverses neglect the compression flows
        p2 = np.full(N, 2e6)
        p1 = (F + A2 * p2) / A1
        for _ in range(3):
            leak = ct * (p1 - p2)
            qa_, qb_ = A1 * xdot + leak, -A2 * xdot - leak
            if isinstance(valve, ProportionalValve43):
                u, p1, p2, flags = invert_43(valve, qa_, qb_, F, A1, A2, ps, pt)
            else:
                u, p1, p2, flags = invert_edges(valve, qa_, qb_, F, A1, A2, ps, pt, p_ls)
        if march and isinstance(valve, ProportionalValve43):   # the pressures a state
            u, p1, p2, flags = march_43(valve, t, F, xdot, V1, V2, A1, A2, ct,
                                        _beta_of(circuit), ps, pt, (u, p1, p2, flags),
                                        spool_period(drive.spool))
            u = cross_centre(valve, drive.spool, t, u, xdot)
    dp1, dp2 = np.gradient(p1, t), np.gradient(p2, t)
    b1, b2 = circuit.beta(p1), circuit.beta(p2)
    qa = A1 * xdot + ct * (p1 - p2) + V1 / b1 * dp1
    qb = -A2 * xdot - ct * (p1 - p2) + V2 / b2 * dp2
    floor = system.options.cavitation_pressure
    flags = {"valve": flags["valve"], "supply": flags["supply"],
             "cavitation": (p1 < floor + 1e5) | (p2 < floor + 1e5)}
    xv = u * valve.valve_gain
    u_cmd = spool_lead(drive.spool, t, u)
    full = 1.0 / abs(valve.valve_gain)
    flags["valve"] = flags["valve"] | (np.abs(u_cmd) > full)
    return {"u": np.clip(u_cmd, -full, full), "xv": xv, "p1": p1, "p2": p2, "qa": qa,
            "qb": qb, "flags": flags}


def _beta_of(circuit):
    """β_e(P) (Pa) of one pressure (Pa): the circuit's constant, else its law compiled
    once."""
    beta = circuit.constant_bulk_modulus
    if beta is not None:
        return lambda p: beta
    p_sym = ca.SX.sym("p")
    law = ca.Function("beta", [p_sym], [circuit.bulk_modulus(p_sym)])
    return lambda p: float(law(p))


def spool_lead(spool, t, u):
    """The command (V) whose spool settles on the steady inputs u (N,) V at times t (N,) s:
    the spool's inverse, a lead from the trajectory's derivatives (np.gradient): first
    order x' = ω (x_c − x): u_c = u + u'/ω; second order x'' = ω² (x_c − x) − 2ζω x':
    u_c = u + 2ζ u'/ω + u''/ω²; no spool (None): u."""
    if spool is None:
        return u
    du = np.gradient(u, t)
    if spool.order == 1:
        return u + du / spool.bandwidth
    w, z = spool.natural_frequency, spool.damping
    return u + 2 * z * du / w + np.gradient(du, t) / w ** 2


def _warnings(t, limited, U, mech) -> tuple[str, ...]:
    what = {"valve": "the demanded flow exceeds the fully open valve",
            "supply": "the meter-in chamber needs more than P_s − ΔP: the compensator "
                      "saturates (the supply cannot deliver the flow at full ΔP)",
            "cavitation": "a chamber pressure falls within 0.1 MPa of the cavitation floor"}
    out = []
    for key, flags in limited.items():
        for i, name in enumerate(mech.actuators):
            if flags[:, i].any():
                k = int(np.argmax(flags[:, i]))
                share = 100 * flags[:, i].mean()
                out.append((t[k], f"{name}: {what[key]} from t = {t[k]:.4g} s "
                                  f"({share:.3g} % of the samples)"))
    return tuple(m for _, m in sorted(out))
