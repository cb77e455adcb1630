"""The electro-hydraulic machine as a state-space model (paper eq. 33), for any number of
cylinders.

In actuator coordinates (fully actuated machines; the paper's form) the state is, per
cylinder i, [d_i, ḋ_i, P1_i, P2_i] — for the forging manipulator
z = [d1, ḋ1, P11, P21, d2, ḋ2, P12, P22] — and the mechanics is D_d d̈ + C_d ḋ + G_d = f
(eq. 15). In joint coordinates (any machine, also underactuated ones) the state is
[q, q̇, P11, P21, P12, P22, ...] and the mechanics M q̈ + C q̇ + G = Jᵀ f (eq. 12). Either
way, for each cylinder:

    q_a, q_b   = valve.flows(u, P1, P2, P_s, P_T)                  (eq. 27-29, 32)
    Ṗ1, Ṗ2     = cylinder.pressure_rates(d, ḋ, P1, P2, q_a, q_b)    (eq. 30)
    f          = A1 P1 − A2 P2 − F_friction(ḋ) + F_endstop(d, ḋ)     (eq. 31)

The parts are those the model file chose (``hydraulics/build.py``: the valve kind, the
fluid's bulk-modulus law, the cylinder and friction kinds, the supply). The output is
y = d. Hydraulic parameters enter as a symbolic vector p (named in ``parameter_names``)
so that identification can differentiate with respect to them; inputs u (V) enter as a
vector. After the chamber pressures come the spool states, [x_v] (first order) or
[x_v, v_v] (second order) per cylinder whose valve has spool dynamics (every cylinder,
second order, with ``SystemOptions.spool``), and last the supply pressure p_supply of a
pump whose pressure is a state (pump with relief valve, load sensing), whose valves are
then fed by it:

    ṗ_s        = supply.rate(p_s, Σ q_P, β_e(p_s), p_LS)               (pump_relief.py, ...)
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from redyn.errors import InputError, SingularConfigurationError
from redyn.hydraulics import SpoolDynamics, build, rules
from redyn.hydraulics.names import (  # noqa: F401  (the names of p, re-exported)
    ACTUATOR_PARAMETERS,
    CIRCUIT_PARAMETERS,
    COUNTERBALANCE_PARAMETERS,
    hydraulic_parameters,
)
from redyn.hydraulics.load_sensing import ls_pressure
from redyn.mechanics.inertial import build_arguments, inertial_parameters, is_inertial
from redyn.mechanics.inertial import check_values as check_inertial
from redyn.mechanics.mechanism import admissible_parameter, shown
from redyn.mechanics.model import Model
from redyn.mechanics.screw import quadratic
from redyn.mechanics.symbolic import build as build_symbolic
from redyn.plant import brake as swing_brake
from redyn.plant.rest import check_lengths, levers, static_forces_at
from redyn.plant.strokes import check_dead_volumes

UNITS = {"dead_volume_cap": "m^3", "dead_volume_rod": "m^3", "leakage": "m^3/(s Pa)",
         "coulomb_friction": "N", "viscous_friction": "N s/m", "gmax_cap": "m^2",
         "gmax_rod": "m^2", "valve_gain": "1/V", "deadband": "-", "bulk_modulus": "Pa",
         "supply_pressure": "Pa", "tank_pressure": "Pa", "compensator_dp": "Pa",
         "density": "kg/m^3", "setting": "Pa", "pilot_ratio": "-", "area": "m^2",
         "opening_band": "Pa", "static_friction": "N", "stribeck_velocity": "m/s",
         "discharge_coefficient": "-", "overlap": "-", "flow_gain": "m^3/(s Pa^0.5)",
         "rated_flow": "m^3/s", "rated_flow_b": "m^3/s", "rated_pressure_drop": "Pa",
         "spool_bandwidth": "Hz", "spool_damping": "-", "air_fraction": "-",
         "polytropic_exponent": "-", "pressure": "Pa", "pump_flow": "m^3/s",
         "relief_setting": "Pa", "relief_override": "Pa", "line_volume": "m^3",
         "margin": "Pa", "flow_limit": "m^3/s", "max_pressure": "Pa", "regulator_band": "Pa",
         "unloading_flow": "m^3/s", "displacement": "m^3/rev", "gear_ratio": "-",
         "efficiency": "-", "brake_torque": "N m", "relief_setting": "Pa",
         "brake_release": "-", "brake_engage_speed": "rad/s", "brake_locked": "-",
         # inertial parameters (mechanics/inertial.py)
         "mass": "kg", "com": "m", "com_x": "m", "com_y": "m", "inertia": "kg m^2",
         "com_z": "m", "inertia_axial": "kg m^2",
         **{f"inertia_{k}": "kg m^2" for k in ("xx", "yy", "xy", "xz", "yz")}}


def nominal_parameters(model: Model) -> dict[str, float]:
    """The parameters of the model file, by name: the hydraulic ones ("lift.leakage",
    "bulk_modulus", "lift.counterbalance.setting", "lift.valve.PA.area",
    "fluid.air_fraction": the dotted path of the field in the file, without [actuators]
    and [hydraulics]), then the inertial ones ("links.boom.mass", "lift.rod.com",
    "payload.mass": ``mechanics.inertial``)."""
    return {**hydraulic_parameters(model.mechanism), **inertial_parameters(model.mechanism)}


@dataclass(frozen=True)
class SystemOptions:
    """Choices beyond the paper, with their scales (see the hydraulics modules); hashable
    and equal by value, so that it can key caches.

    valve_overrides: {cylinder: Valve} (or (cylinder, Valve) pairs) replacing the file's
    valve, kept as (cylinder, Valve) pairs sorted by name; each valve must be hashable (a
    frozen dataclass, as redyn's valves are).
    """

    coulomb_smoothing: float = 1e-3       # m/s, tanh scale of the Coulomb term
    dp_laminar: float = 1e5               # Pa, laminar core of the orifice roots
    cavitation_pressure: float = 0.0      # Pa (absolute), floor of the chamber pressures
    spool: SpoolDynamics | None = None    # second-order spool dynamics, or none (paper)
    valve_overrides: tuple[tuple[str, object], ...] = ()   # (cylinder, Valve), by name

    def __post_init__(self):
        for name in ("coulomb_smoothing", "dp_laminar", "cavitation_pressure"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise InputError(f"SystemOptions.{name} must be a number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.spool is not None and not isinstance(self.spool, SpoolDynamics):
            raise InputError(f"SystemOptions.spool must be SpoolDynamics or None, got "
                             f"{self.spool!r}")
        given = self.valve_overrides or ()
        pairs = list(given.items() if isinstance(given, Mapping) else given)
        names = [name for name, _ in pairs]
        if not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
            raise InputError(f"SystemOptions.valve_overrides must name each cylinder once, "
                             f"got {names!r}")
        for name, valve in pairs:
            try:
                hash(valve)
            except TypeError:
                raise InputError(f"the valve override of '{name}' must be hashable (a frozen "
                                 f"dataclass, as redyn's valves are), got {valve!r}") from None
        object.__setattr__(self, "valve_overrides", tuple(sorted(pairs, key=lambda kv: kv[0])))

    def valve_override(self, cylinder: str):
        """The Valve replacing the file's for ``cylinder``, or None."""
        return dict(self.valve_overrides).get(cylinder)


class HydraulicSystem:
    """ż = F(t, z, u, p) of the whole machine, with its exact Jacobian ∂F/∂z.

    coordinates: "actuator" (the paper's eq. 33; needs a fully actuated machine) or "joint".
    Shapes: z (n_z,), u (m,) volts, p (n_p,) in the order of ``parameter_names``.
    """

    def __init__(self, model: Model, coordinates: str | None = None,
                 options: SystemOptions | None = None):
        if options is not None and not isinstance(options, SystemOptions):
            raise InputError(f"options must be a redyn.SystemOptions, got {options!r}")
        self.model, self.options = model, options or SystemOptions()
        mech, s = model.mechanism, model.symbolic
        if coordinates is None:
            coordinates = "actuator" if model.fully_actuated else "joint"
        if coordinates not in ("actuator", "joint"):
            raise InputError(f"coordinates must be 'actuator' or 'joint', not '{coordinates}'")
        if coordinates == "actuator" and not model.fully_actuated:
            raise InputError(f"model '{mech.name}' has no actuator-space form "
                             f"({s.inverse_reason}); use coordinates='joint'")
        self.coordinates = coordinates
        self.nominal = nominal_parameters(model)
        self.parameter_names = list(self.nominal)
        self.actuator_names = list(mech.actuators)
        n, m = model.n, model.n_act
        self.n_act = m

        self.p = ca.SX.sym("p", len(self.parameter_names))
        par = {k: self.p[i] for i, k in enumerate(self.parameter_names)}   # symbols by name
        # The mechanics on the inertial parameters of p (masses, coms, inertias, payload):
        # the same construction as the model's, with symbols for its numbers.
        bodies, payload = build_arguments(mech, {k: v for k, v in par.items() if is_inertial(k)})
        self.symbolic = s = build_symbolic(mech, bodies, payload=payload)
        self.u = ca.SX.sym("u", m)
        self.t = ca.SX.sym("t")
        opt = self.options
        oil = build.fluid(mech.supply, par)
        supply = build.supply(mech.supply, par, opt)
        drives = [build.drive(name, act, mech.supply, par, oil, opt)
                  for name, act in mech.actuators.items()]
        self._spool_orders = [d.spool.order if d.spool else 0 for d in drives]
        self._supply_states = supply.n_states
        n_mech = 2 * m if coordinates == "actuator" else 2 * n
        self.n_z = n_mech + 2 * m + sum(self._spool_orders) + supply.n_states
        self.z = ca.SX.sym("z", self.n_z)
        z = self.z

        # Unpack the state; the mechanics gives d, ḋ and a map from forces to accelerations.
        if coordinates == "actuator":
            d, ddot, p1, p2 = (z[k:4 * m:4] for k in range(4))   # [d, ḋ, P1, P2] per cylinder
            q = ca.substitute(s.q_of_d, s.d_sym, d)
            J = ca.substitute(s.J, s.q, q)
            qdot = ca.solve(J, ddot)
        else:
            q, qdot = z[:n], z[n:2 * n]
            p1, p2 = z[2 * n:2 * n + 2 * m:2], z[2 * n + 1:2 * n + 2 * m:2]
            d = ca.substitute(s.d, s.q, q)
            J = ca.substitute(s.J, s.q, q)
            ddot = ca.mtimes(J, qdot)
        qHq = quadratic([ca.substitute(h, s.q, q) for h in s.H], qdot)   # q̇ᵀ H q̇ (m,)

        # Spool positions (commanded, or the spool's state) and their rates.
        spool_rates, x_vs, k = [], [], n_mech + 2 * m
        for i, dr in enumerate(drives):
            command = dr.valve.valve_gain * self.u[i]
            if dr.spool is None:
                x_vs.append(command)
                continue
            states = [z[k + j] for j in range(dr.spool.order)]
            spool_rates += dr.spool.state_rates(states, command)
            x_vs.append(states[0])
            k += dr.spool.order
        p_s = z[self.n_z - 1] if supply.n_states else supply.p_supply
        p_t = supply.p_tank
        p_ls = None
        if supply.load_sensing:
            p_ls = ls_pressure([_needs(dr.valve, "load_pressure")(
                x_vs[i], p1[i], p2[i], p_t) for i, dr in enumerate(drives)], p_t)

        ib, sliding = swing_brake.brake_drive(drives), 0     # the drive with a holding brake
        f, pdots, drawn, series = [], [], [], {k: [] for k in (
            "q_a", "q_b", "pressure_force", "friction", "end_stop", "x_v")}
        for i, dr in enumerate(drives):
            cyl, valve, x_v = dr.cylinder, dr.valve, x_vs[i]
            if supply.n_states:
                qa, qb, qp = _needs(valve, "port_flows")(
                    x_v, p1[i], p2[i], p_s, p_t, p_ls)
                drawn.append(qp)
            elif dr.spool is not None:
                qa, qb = valve.spool_flows(x_v, p1[i], p2[i], p_s, p_t)
            else:
                qa, qb = valve.flows(self.u[i], p1[i], p2[i], p_s, p_t)
            pdots.append(cyl.pressure_rates(d[i], ddot[i], p1[i], p2[i], qa, qb))
            fp, ff = cyl.pressure_force(p1[i], p2[i], d[i]), dr.friction.force(ddot[i])
            if i == ib:                      # a swing drive's holding brake, sliding
                sliding = dr.brake.torque_on(ddot[i], x_v)
                ff = ff + sliding
            fe = cyl.end_stop_force(d[i], ddot[i])
            f.append(fp - ff + fe)
            for key, v in zip(series, (qa, qb, fp, ff, fe, x_v)):
                series[key].append(v)
        f = ca.vertcat(*f)
        lam = ca.SX.sym("lam")               # the engaged brake's reaction (brake.py)
        if ib is not None:
            f = f + lam * ca.DM.eye(m)[:, ib]
        supply_rates, supply_series = [], {}
        if supply.n_states:
            q_drawn = ca.vertcat(*drawn)
            supply_rates = [supply.rate(p_s, ca.sum1(q_drawn), oil.bulk_modulus(p_s), p_ls)]
            q_pump = supply.pump_flow(p_s, p_ls) if supply.load_sensing else supply.pump_flow
            supply_series = {"p_supply": p_s, "q_pump": q_pump,
                             "q_relief": supply.relief_flow(p_s, p_ls), "q_supply": q_drawn}
            if p_ls is not None:
                supply_series["p_ls"] = p_ls

        if coordinates == "actuator":
            D_d, Cd_dd, G_d = (ca.substitute(ca.substitute(x, s.d_sym, d), s.ddot_sym, ddot)
                               for x in (s.D_d, s.Cd_dd, s.G_d))
            dddot = ca.solve(D_d, f - Cd_dd - G_d)
            rates = []
            for i in range(m):
                rates += [ddot[i], dddot[i], pdots[i][0], pdots[i][1]]
            qddot = ca.solve(J, dddot - qHq)
        else:
            qddot = ca.substitute(ca.substitute(ca.substitute(s.qddot, s.q, q), s.qdot, qdot),
                                  s.f, f)
            dddot = ca.mtimes(J, qddot) + qHq
            rates = [qdot, qddot] + [ca.vertcat(*pd) for pd in pdots]
        zdot = ca.vertcat(*rates, *spool_rates, *supply_rates)

        # Every series of a run, each (k,) per sample; "J" is J = ∂d/∂q (m, n) in m/rad,
        # column-major (m n,), for the toggle warnings (plant/events.py). A supply with a
        # state adds p_supply, q_pump, q_relief (1,), q_supply (m,) drawn per valve, p_ls;
        # a swing brake its BRAKE_OUTPUTS (brake.py).
        outputs = {"d": d, "ddot": ddot, "dddot": dddot, "p_cap": p1, "p_rod": p2,
                   "force": f, "q": q, "qdot": qdot, "qddot": qddot,
                   **{k: ca.vertcat(*v) for k, v in series.items()}, "J": ca.vec(J),
                   **supply_series}
        self.brake_drive = ib
        if ib is not None:
            k = mech.slew.coordinate
            rows = (4 * ib, 4 * ib + 1) if coordinates == "actuator" else (k, n + k)
            zdot, outputs = swing_brake.lock(zdot, outputs, lam, dddot[ib],
                                             par[f"{self.actuator_names[ib]}.brake_locked"],
                                             rows, sliding)
        # Common subexpressions left by the substitutions above (q = q(d), q̇ = J⁻¹ḋ) are
        # merged once here: about half the operations of the actuator-space form.
        self.zdot = ca.cse(zdot)
        self.outputs = outputs
        args = [self.t, self.z, self.u, self.p]
        self.rhs = ca.Function("rhs", args, [self.zdot], ["t", "z", "u", "p"], ["zdot"])
        self.jacobian = ca.Function("jac_rhs", args, [ca.cse(ca.jacobian(self.zdot, self.z))],
                                    ["t", "z", "u", "p"], ["dzdot_dz"])
        self.output_function = ca.Function("outputs", args, ca.cse(list(self.outputs.values())),
                                           ["t", "z", "u", "p"], list(self.outputs))
        self._statics = ca.Function("statics", [s.q, self.p], [s.d, s.J, s.G])   # equilibrium

    # -- parameters and states -----------------------------------------------------------
    def parameter_vector(self, parameters: Mapping[str, float] | None = None) -> np.ndarray:
        """p (n_p,) from the model's nominal values with ``parameters`` overriding them by
        name (checked)."""
        values = dict(self.nominal)
        if parameters is not None and not isinstance(parameters, Mapping):
            raise InputError(f"parameters must be a mapping {{name: number}}, got "
                             f"{type(parameters).__name__}")
        for k, v in (parameters or {}).items():
            if k not in values:
                raise InputError(f"unknown parameter '{k}' (known: {', '.join(values)})")
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.ndarray)) \
                    or np.ndim(v) != 0:
                raise InputError(f"parameter '{k}' must be a number (SI), got {v!r}")
            values[k] = v = float(v)
            ok, need = admissible_parameter(k)
            if not (np.isfinite(v) and ok(v)):
                raise InputError(f"parameter '{k}' must be finite and {need}, got {v!r}")
        rules.check_values(self.model.mechanism, values)
        check_inertial(self.model.mechanism, values)
        check_dead_volumes(self.model, values)
        return np.array([values[k] for k in self.parameter_names])

    def _supply(self, p: np.ndarray | None):
        """The supply built on the numbers of p (default nominal)."""
        pv = self.parameter_vector() if p is None else p
        return build.supply(self.model.mechanism.supply, dict(zip(self.parameter_names, pv)),
                            self.options)

    def state_names(self) -> list[str]:
        """Names of z's entries, e.g. ['d_lift', 'ddot_lift', 'p_cap_lift', ...]."""
        if self.coordinates == "actuator":
            names = [f"{k}_{a}" for a in self.actuator_names for k in ("d", "ddot", "p_cap", "p_rod")]
        else:
            c = self.model.coordinate_names
            names = c + [f"{x}_dot" for x in c] + [
                f"{k}_{a}" for a in self.actuator_names for k in ("p_cap", "p_rod")]
        for a, order in zip(self.actuator_names, self._spool_orders):
            names += [f"{k}_{a}" for k in ("x_v", "v_v")[:order]]
        if self._supply_states:
            names.append("p_supply")
        return names

    def state(self, q, qdot, p_cap, p_rod, spool=None, supply=None) -> np.ndarray:
        """z (n_z,) from q (n,) rad, q̇ (n,) rad/s, chamber pressures p_cap, p_rod (Pa,
        scalar or (m,)), with spool dynamics their states (x_v [, v_v] per such cylinder,
        default closed and at rest) and, for a supply with a state, its pressure (Pa,
        default its pressure with every valve closed)."""
        if self.coordinates == "actuator":
            return self._pack(self.model.to_actuator(q, qdot), p_cap, p_rod, spool, supply)
        return self._pack((q, qdot), p_cap, p_rod, spool, supply)

    def _pack(self, mechanics, p_cap, p_rod, spool=None, supply=None, p=None) -> np.ndarray:
        """z from its mechanical part ((d, ḋ) or (q, q̇)), the pressures, spools and supply."""
        m = self.n_act
        p_cap, p_rod = np.broadcast_to(p_cap, (m,)), np.broadcast_to(p_rod, (m,))
        if self.coordinates == "actuator":
            z = np.ravel(np.column_stack([*mechanics, p_cap, p_rod]))
        else:
            z = np.concatenate([*mechanics, np.ravel(np.column_stack([p_cap, p_rod]))])
        n_spool = sum(self._spool_orders)
        if n_spool:
            sp = np.zeros(n_spool) if spool is None else np.ravel(spool)
            if sp.shape != (n_spool,):
                raise InputError(f"spool must hold {n_spool} numbers (x_v [, v_v] per "
                                 f"cylinder with spool dynamics), got {sp.shape}")
            z = np.concatenate([z, sp])
        if self._supply_states:
            ps = self._supply(p).rest_pressure() if supply is None else float(supply)
            z = np.append(z, ps)
        return z

    def values(self, p: np.ndarray | None = None) -> dict[str, float]:
        """{parameter name: value} of the parameter vector p (n_p,; default nominal)."""
        return dict(zip(self.parameter_names, self.parameter_vector() if p is None else p))

    def static_forces(self, q, p: np.ndarray | None = None, strict: bool = True):
        """(d (m,), f (m,)) at rest at q (n,) rad: the lengths and the actuator forces of
        Jᵀ f = G on the masses of p (``rest.static_forces_at``; N, a swing drive's N m)."""
        q = np.asarray(q, float)
        pv = self.parameter_vector() if p is None else np.asarray(p, float)
        d, J, G = (np.array(x, float) for x in self._statics(q, pv))
        f = static_forces_at(self.model.mechanism, q, d, J, G, strict,
                             "the initial configuration")
        return d.ravel(), f

    def equilibrium(self, q, p_rod, p: np.ndarray | None = None) -> np.ndarray:
        """z (n_z,) at rest at q (n,) rad with rod pressures p_rod (Pa) and cap pressures
        from the static force balance A1 P1 − A2 P2 = f, Jᵀ f = G, for the parameter
        vector p (n_p,; default nominal); a supply with a state at its pressure with every
        valve closed. Raises InputError if impossible."""
        model = self.model
        q = np.asarray(q, float)
        if p_rod is None:
            raise InputError("the rest state needs the rod pressures (the experiment gives "
                             "both chamber pressures: HydraulicSystem.experiment_state)")
        pv = self.parameter_vector() if p is None else p
        d, f = self.static_forces(q, pv)
        p_rod = np.broadcast_to(np.asarray(p_rod, float), (model.n_act,))
        p_cap = np.empty(model.n_act)
        hi = self._supply(p).highest_pressure()
        values = self.values(pv)
        for i, (name, act) in enumerate(model.mechanism.actuators.items()):
            if not (np.isfinite(p_rod[i]) and 0 < p_rod[i] <= hi):
                raise InputError(f"inconsistent initial state: the rod pressure of '{name}', "
                                 f"{p_rod[i] / 1e6:.4g} MPa, must lie in (0, P_s = {hi / 1e6:.4g} MPa]")
            a1, a2 = levers(name, act, float(d[i]), values)    # f = a1 P1 − a2 P2 at d
            p_cap[i] = (f[i] + a2 * p_rod[i]) / a1
            if not 0 < p_cap[i] <= hi:
                raise InputError(f"inconsistent initial state: holding cylinder '{name}' at rest "
                                 f"needs a cap pressure of {p_cap[i] / 1e6:.4g} MPa, outside "
                                 f"(0, P_s = {hi / 1e6:.4g} MPa]")
        check_lengths(model.mechanism, d, values)
        rest = np.zeros(model.n_act if self.coordinates == "actuator" else model.n)
        return self._pack((d, rest) if self.coordinates == "actuator" else (q, rest),
                          p_cap, p_rod, p=p)

    def experiment_state(self, p: np.ndarray | None = None, q=None) -> np.ndarray:
        """z (n_z,) of the model file's experiment for the parameter vector p (default
        nominal), at its initial q or at q (n,) rad: rest with its rod pressures
        (``equilibrium``), or its chamber pressures at rest or with its initial
        velocities; its supply pressure, if given."""
        exp = self.model.mechanism.experiment
        if exp is None:
            raise InputError(f"model '{self.model.name}' has no [experiment]: give the "
                             "initial state")
        q = np.asarray(exp.initial_q if q is None else q, float)
        if q.shape != (self.model.n,) or not np.all(np.isfinite(q)):
            raise InputError(f"initial_q must be {self.model.n} finite angles in rad "
                             f"({', '.join(self.model.coordinate_names)}), got {q}")
        if exp.initial_pressures is None:
            z = self.equilibrium(q, exp.initial_rod_pressure, p)
        else:
            qdot = np.zeros(self.model.n) if exp.initial_velocity is None else exp.initial_velocity
            d = np.ravel(np.array(self._statics(q, self.parameter_vector() if p is None
                                                  else p)[0]))
            if not np.all(np.isfinite(d)):
                raise SingularConfigurationError(
                    f"the initial configuration q = "
                    f"{shown(self.model.mechanism.coordinates, q)} is "
                    "singular or unreachable: its kinematics is not finite")
            check_lengths(self.model.mechanism, d, self.values(p))
            z = self._pack(self.model.to_actuator(q, qdot) if self.coordinates == "actuator"
                           else (q, qdot), *exp.initial_pressures, p=p)
        if exp.initial_supply_pressure is not None:
            z[-1] = exp.initial_supply_pressure
        return z


def _needs(valve, method: str):
    """valve.<method>, or InputError: a supply with a state needs the valves' supply flows
    (port_flows) and load sensing their load pressures (load_pressure)."""
    if not hasattr(valve, method):
        raise InputError(f"the valve {valve!r} has no {method}(): this circuit's supply needs "
                         "it (redyn's valves have it)")
    return getattr(valve, method)
