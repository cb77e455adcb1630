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

Where the demand exceeds the valve (beyond full opening) or the supply (the meter-in
chamber above P_s − ΔP: the compensator saturates), or a chamber would cavitate, the
result flags the samples and ``warnings`` names the first time and the extent.

The circuit is the model file's (control/circuit.py): its oil, friction kind and valve
(pressure-compensated, or 4/3: quasi-static, its compression flows from beta_e(P) of the
fluid's law); a valve's spool dynamics are not inverted (the command is the spool's
steady position). A supply with a pressure state and a servo valve are refused by name.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import casadi as ca
import numpy as np

from redyn.control.circuit import control_circuit, refuse_valve
from redyn.control.trajectory import Trajectory, check_trajectory, trajectory
from redyn.control.trim import trim
from redyn.control.valve_inverse import invert_43, march_compensated
from redyn.errors import InputError
from redyn.hydraulics import PressureCompensatedValve
from redyn.hydraulics.valve_4_3 import ProportionalValve43
from redyn.io.files import atomic_write
from redyn.mechanics.model import Model
from redyn.native.function import NativeFunction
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
    is tens of ms; a refusal is not remembered)."""
    starts = _STARTS.setdefault(system, {})
    key = b"".join(np.asarray(a, float).tobytes() for a in (d, dd, p))
    if key not in starts:
        if len(starts) > 64:
            starts.clear()
        starts[key] = trim(system, d, dd, p).z
    return starts[key].copy()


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
    if system is None:
        system = HydraulicSystem(model, "actuator" if model.fully_actuated else None)
    if not model.fully_actuated:
        raise InputError(f"feedforward needs a fully actuated machine; '{model.name}' is not")
    traj = trajectory(model, reference)
    if t is None:
        exp = model.mechanism.experiment
        T = duration if duration is not None else (exp.duration if exp else None)
        if T is None or not T > 0:
            raise InputError("give the times t or a positive duration")
        t = np.linspace(0, T, int(round(T / sample_period)) + 1)
    t = np.asarray(t, float)
    if t.ndim != 1 or len(t) < 3 or np.any(np.diff(t) <= 0):
        raise InputError("feedforward needs at least 3 increasing times")
    d, dd, ddd, _ = traj.evaluate(t)
    check_trajectory(model, t, d, every=max(1, len(t) // 1000))
    pv = system.parameter_vector(parameters)
    pars = dict(zip(system.parameter_names, pv))
    mech = model.mechanism
    circuit = control_circuit(system, pv, "feedforward")
    valves = {}
    for name, act in mech.actuators.items():
        if act.hydraulics.counterbalance is not None:
            raise InputError(f"feedforward: cylinder '{name}' has a counterbalance valve, "
                             "which redyn cannot invert yet")
        valves[name] = circuit.drives[name].valve
        refuse_valve("feedforward", name, valves[name],
                     (PressureCompensatedValve, ProportionalValve43))
        if (isinstance(valves[name], PressureCompensatedValve)
                and circuit.constant_bulk_modulus is None):
            raise InputError(f"feedforward: the pressure-compensated valve of '{name}' is "
                             "inverted with a constant bulk modulus; this circuit's "
                             f"[hydraulics.fluid] kind = {mech.supply.fluid.kind!r} is not")
    f = _forces(system, pv, d, dd, ddd)
    try:                         # the steady state at t[0] (at rest: the trimmed hold)
        z_start = _trimmed(system, d[0], dd[0], pv)
    except InputError:           # beyond the valve already: rod pressures of 2 MPa
        h = [a.hydraulics for a in mech.actuators.values()]
        z_start = np.ravel([[0, 0, (f[0, i] + x.area_rod * 2e6) / x.area_cap, 2e6]
                            for i, x in enumerate(h)])
    N, m = d.shape
    P1, P2, U = (np.zeros((N, m)) for _ in range(3))
    QA, QB = np.zeros((N, m)), np.zeros((N, m))
    limited = {k: np.zeros((N, m), bool) for k in ("valve", "supply", "cavitation")}
    ps, pt = circuit.p_supply, circuit.p_tank
    v_s = system.options.coulomb_smoothing
    floor = system.options.cavitation_pressure
    for i, (name, act) in enumerate(mech.actuators.items()):
        h = act.hydraulics
        A1, A2 = h.area_cap, h.area_rod
        valve = valves[name]
        drive = circuit.drives[name]
        F = drive.with_friction(f[:, i], dd[:, i], pars.get(f"{name}.coulomb_friction", 0.0),
                                pars[f"{name}.viscous_friction"], v_s)
        x = d[:, i] - act.s_min
        motor = name not in mech.cylinders        # a swing motor: constant line volumes
        if motor and pars.get(f"{name}.efficiency", 1.0) != 1.0:
            raise InputError(f"feedforward: the swing motor '{name}' is inverted with an "
                             "ideal mechanical efficiency only (its torque is then A Δp); "
                             f"this one has {pars[f'{name}.efficiency']:g}")
        V1 = pars[f"{name}.dead_volume_cap"] + (0 * x if motor else A1 * x)
        V2 = pars[f"{name}.dead_volume_rod"] + (0 * x if motor else A2 * (act.stroke - x))
        ct = pars[f"{name}.leakage"]
        if isinstance(valve, PressureCompensatedValve):
            beta = circuit.constant_bulk_modulus
            u, p1, p2, flags = march_compensated(valve, t, F, dd[:, i], V1, V2, A1, A2, ct,
                                                 beta, ps, pt, z_start[4 * i + 2:4 * i + 4])
        else:                # quasi-static: the 4/3 inverse neglects the compression flows
            p2 = np.full(N, 2e6)
            p1 = (F + A2 * p2) / A1
            for _ in range(3):
                leak = ct * (p1 - p2)
                u, p1, p2, flags = invert_43(valve, A1 * dd[:, i] + leak, -A2 * dd[:, i] - leak,
                                             F, A1, A2, ps, pt)
        dp1, dp2 = np.gradient(p1, t), np.gradient(p2, t)
        b1, b2 = ((beta, beta) if isinstance(valve, PressureCompensatedValve)
                  else (circuit.beta(p1), circuit.beta(p2)))
        qa = A1 * dd[:, i] + ct * (p1 - p2) + V1 / b1 * dp1
        qb = -A2 * dd[:, i] - ct * (p1 - p2) + V2 / b2 * dp2
        P1[:, i], P2[:, i], U[:, i], QA[:, i], QB[:, i] = p1, p2, u, qa, qb
        limited["valve"][:, i], limited["supply"][:, i] = flags["valve"], flags["supply"]
        limited["cavitation"][:, i] = (p1 < floor + 1e5) | (p2 < floor + 1e5)
    return FeedforwardResult(t, d, dd, ddd, f, P1, P2, QA, QB, U, limited,
                             tuple(model.actuator_names), _warnings(t, limited, U, mech))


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
