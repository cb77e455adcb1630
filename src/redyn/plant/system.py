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

The output is y = d. Hydraulic parameters enter as a symbolic vector p (named in
``parameter_names``) so that identification can differentiate with respect to them;
inputs u (V) enter as a vector. Optional second-order spool dynamics add [x_v, v_v] per
cylinder at the end of the state.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from redyn.errors import InputError, SingularConfigurationError
from redyn.hydraulics import (
    ConstantPressureSupply,
    Cylinder,
    FlowGain,
    Friction,
    PressureCompensatedValve,
    SpoolDynamics,
)
from redyn.hydraulics.counterbalance import CounterbalancedValve, CounterbalanceValve
from redyn.mechanics.mechanism import admissible
from redyn.mechanics.model import Model
from redyn.mechanics.screw import quadratic

ACTUATOR_PARAMETERS = ("dead_volume_cap", "dead_volume_rod", "leakage", "coulomb_friction",
                       "viscous_friction", "gmax_cap", "gmax_rod", "valve_gain", "deadband")
CIRCUIT_PARAMETERS = ("bulk_modulus", "supply_pressure", "tank_pressure", "compensator_dp",
                      "density")
# Named "<cylinder>.counterbalance.<field>" for a cylinder with a counterbalance valve.
COUNTERBALANCE_PARAMETERS = ("setting", "pilot_ratio", "area", "opening_band")
UNITS = {"dead_volume_cap": "m^3", "dead_volume_rod": "m^3", "leakage": "m^3/(s Pa)",
         "coulomb_friction": "N", "viscous_friction": "N s/m", "gmax_cap": "m^2",
         "gmax_rod": "m^2", "valve_gain": "1/V", "deadband": "-", "bulk_modulus": "Pa",
         "supply_pressure": "Pa", "tank_pressure": "Pa", "compensator_dp": "Pa",
         "density": "kg/m^3", "setting": "Pa", "pilot_ratio": "-", "area": "m^2",
         "opening_band": "Pa"}


def nominal_parameters(model: Model) -> dict[str, float]:
    """The hydraulic parameters of the model file, by name ("lift.leakage", "bulk_modulus",
    "lift.counterbalance.setting": the dotted path of the field in the file)."""
    return hydraulic_parameters(model.mechanism)


def hydraulic_parameters(mech) -> dict[str, float]:
    """``nominal_parameters`` of a Mechanism (as read from a model file)."""
    if mech.supply is None or any(a.hydraulics is None for a in mech.actuators.values()):
        raise InputError(f"model '{mech.name}' has no [hydraulics] section: it can be "
                         "analysed but not simulated with its drives")
    out = {k: float(getattr(mech.supply, k)) for k in CIRCUIT_PARAMETERS}
    for name, act in mech.actuators.items():
        for k in ACTUATOR_PARAMETERS:
            out[f"{name}.{k}"] = float(getattr(act.hydraulics, k))
        cb = act.hydraulics.counterbalance
        for k in COUNTERBALANCE_PARAMETERS if cb is not None else ():
            out[f"{name}.counterbalance.{k}"] = float(getattr(cb, k))
    return out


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
        self.u = ca.SX.sym("u", m)
        self.t = ca.SX.sym("t")
        spool = self.options.spool
        n_mech = 2 * m if coordinates == "actuator" else 2 * n
        self.n_z = n_mech + 2 * m + (2 * m if spool else 0)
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
        spool_x = z[n_mech + 2 * m::2] if spool else None
        spool_v = z[n_mech + 2 * m + 1::2] if spool else None

        supply = ConstantPressureSupply(par["supply_pressure"], par["tank_pressure"])
        f, pdots, spool_rates, series = [], [], [], {k: [] for k in (
            "q_a", "q_b", "pressure_force", "friction", "end_stop", "x_v")}
        for i, (name, act) in enumerate(mech.actuators.items()):
            cyl = Cylinder(act.hydraulics.area_cap, act.hydraulics.area_rod, act.stroke,
                           act.s_min, par[f"{name}.dead_volume_cap"],
                           par[f"{name}.dead_volume_rod"], par[f"{name}.leakage"],
                           par["bulk_modulus"],
                           cavitation_pressure=self.options.cavitation_pressure)
            valve = self.options.valve_override(name) or PressureCompensatedValve(
                FlowGain(par[f"{name}.gmax_cap"], par[f"{name}.deadband"],
                         mech.supply.flow_gain_polynomial),
                FlowGain(par[f"{name}.gmax_rod"], par[f"{name}.deadband"],
                         mech.supply.flow_gain_polynomial),
                par[f"{name}.valve_gain"], par["compensator_dp"], par["density"],
                dp_laminar=self.options.dp_laminar)
            cb = act.hydraulics.counterbalance
            if cb is not None:      # in the circuit of the file, whichever valve drives it
                valve = CounterbalancedValve(valve, CounterbalanceValve(
                    cb.side, density=par["density"], dp_laminar=self.options.dp_laminar,
                    **{k: par[f"{name}.counterbalance.{k}"] for k in COUNTERBALANCE_PARAMETERS}))
            friction = Friction(par[f"{name}.coulomb_friction"], par[f"{name}.viscous_friction"],
                                smoothing_velocity=self.options.coulomb_smoothing)
            if spool:
                x_v = spool_x[i]
                spool_rates += list(spool.rates(spool_x[i], spool_v[i],
                                                valve.valve_gain * self.u[i]))
                qa, qb = valve.spool_flows(x_v, p1[i], p2[i], supply.p_supply, supply.p_tank)
            else:
                x_v = valve.valve_gain * self.u[i]
                qa, qb = valve.flows(self.u[i], p1[i], p2[i], supply.p_supply, supply.p_tank)
            pdots.append(cyl.pressure_rates(d[i], ddot[i], p1[i], p2[i], qa, qb))
            fp, ff = cyl.pressure_force(p1[i], p2[i]), friction.force(ddot[i])
            fe = cyl.end_stop_force(d[i], ddot[i])
            f.append(fp - ff + fe)
            for k, v in zip(series, (qa, qb, fp, ff, fe, x_v)):
                series[k].append(v)
        f = ca.vertcat(*f)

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
        # Common subexpressions left by the substitutions above (q = q(d), q̇ = J⁻¹ḋ) are
        # merged once here: about half the operations of the actuator-space form.
        self.zdot = ca.cse(ca.vertcat(*rates, *spool_rates))

        # Every series of a run, each (k,) per sample; "J" is J = ∂d/∂q (m, n) in m/rad,
        # column-major (m n,), for the toggle warnings (plant/events.py).
        self.outputs = {"d": d, "ddot": ddot, "dddot": dddot, "p_cap": p1, "p_rod": p2,
                        "force": f, "q": q, "qdot": qdot, "qddot": qddot,
                        **{k: ca.vertcat(*v) for k, v in series.items()}, "J": ca.vec(J)}
        args = [self.t, self.z, self.u, self.p]
        self.rhs = ca.Function("rhs", args, [self.zdot], ["t", "z", "u", "p"], ["zdot"])
        self.jacobian = ca.Function("jac_rhs", args, [ca.cse(ca.jacobian(self.zdot, self.z))],
                                    ["t", "z", "u", "p"], ["dzdot_dz"])
        self.output_function = ca.Function("outputs", args, ca.cse(list(self.outputs.values())),
                                           ["t", "z", "u", "p"], list(self.outputs))
        self._statics = ca.Function("statics", [s.q], [s.d, s.J, s.G])   # for equilibrium

    # -- parameters and states -----------------------------------------------------------
    def parameter_vector(self, parameters: Mapping[str, float] | None = None) -> np.ndarray:
        """p (n_p,) from the model's nominal values with ``parameters`` overriding them by
        name (checked)."""
        values = dict(self.nominal)
        for k, v in (parameters or {}).items():
            if k not in values:
                raise InputError(f"unknown parameter '{k}' (known: {', '.join(values)})")
            values[k] = float(v)
            ok, need = admissible(k.rsplit(".", 1)[-1])
            if not (np.isfinite(v) and ok(v)):
                raise InputError(f"parameter '{k}' must be finite and {need}, got {v!r}")
        if values["supply_pressure"] <= values["tank_pressure"] + values["compensator_dp"]:
            raise InputError("supply_pressure must exceed tank_pressure + compensator_dp, got "
                             f"{values['supply_pressure']:.6g} Pa <= {values['tank_pressure']:.6g}"
                             f" + {values['compensator_dp']:.6g} Pa")
        return np.array([values[k] for k in self.parameter_names])

    def state_names(self) -> list[str]:
        """Names of z's entries, e.g. ['d_lift', 'ddot_lift', 'p_cap_lift', ...]."""
        if self.coordinates == "actuator":
            names = [f"{k}_{a}" for a in self.actuator_names for k in ("d", "ddot", "p_cap", "p_rod")]
        else:
            c = self.model.coordinate_names
            names = c + [f"{x}_dot" for x in c] + [
                f"{k}_{a}" for a in self.actuator_names for k in ("p_cap", "p_rod")]
        if self.options.spool:
            names += [f"{k}_{a}" for a in self.actuator_names for k in ("x_v", "v_v")]
        return names

    def state(self, q, qdot, p_cap, p_rod, spool=None) -> np.ndarray:
        """z (n_z,) from q (n,) rad, q̇ (n,) rad/s, chamber pressures p_cap, p_rod (Pa,
        scalar or (m,)) and, with spool dynamics, spool states [x_v, v_v] per cylinder
        (2m,), default closed and at rest."""
        if self.coordinates == "actuator":
            return self._pack(self.model.to_actuator(q, qdot), p_cap, p_rod, spool)
        return self._pack((q, qdot), p_cap, p_rod, spool)

    def _pack(self, mechanics, p_cap, p_rod, spool=None) -> np.ndarray:
        """z from its mechanical part ((d, ḋ) or (q, q̇)), the pressures and the spools."""
        m = self.n_act
        p_cap, p_rod = np.broadcast_to(p_cap, (m,)), np.broadcast_to(p_rod, (m,))
        if self.coordinates == "actuator":
            z = np.ravel(np.column_stack([*mechanics, p_cap, p_rod]))
        else:
            z = np.concatenate([*mechanics, np.ravel(np.column_stack([p_cap, p_rod]))])
        if self.options.spool:
            sp = np.zeros(2 * m) if spool is None else np.ravel(spool)
            z = np.concatenate([z, sp])
        return z

    def equilibrium(self, q, p_rod, p: np.ndarray | None = None) -> np.ndarray:
        """z (n_z,) at rest at q (n,) rad with rod pressures p_rod (Pa) and cap pressures
        from the static force balance A1 P1 − A2 P2 = f, Jᵀ f = G, for the parameter
        vector p (n_p,; default nominal). Raises InputError if impossible."""
        model, mech = self.model, self.model.mechanism
        q = np.asarray(q, float)
        d, J, G = (np.array(x) for x in self._statics(q))
        if not all(np.all(np.isfinite(x)) for x in (d, J, G)):
            raise SingularConfigurationError(
                f"the initial configuration q = {np.round(np.degrees(q), 4)} deg is "
                "singular or unreachable: its kinematics is not finite")
        d, G = d.ravel(), G.ravel()
        f, *_ = np.linalg.lstsq(J.T, G, rcond=None)
        residual = np.linalg.norm(J.T @ f - G)
        if residual > 1e-6 * max(1.0, np.linalg.norm(G)):
            raise InputError(f"the initial configuration q = {np.round(np.degrees(q), 4)} deg is "
                             f"not a static equilibrium: the cylinders cannot hold the "
                             f"unactuated coordinates (residual {residual:.3g} N m)")
        p_rod = np.broadcast_to(np.asarray(p_rod, float), (model.n_act,))
        p_cap = np.empty(model.n_act)
        pv = self.parameter_vector() if p is None else p
        pars = dict(zip(self.parameter_names, pv))
        hi = pars["supply_pressure"]
        for i, (name, act) in enumerate(mech.actuators.items()):
            h = act.hydraulics
            if not (np.isfinite(p_rod[i]) and 0 < p_rod[i] <= hi):
                raise InputError(f"inconsistent initial state: the rod pressure of '{name}', "
                                 f"{p_rod[i] / 1e6:.4g} MPa, must lie in (0, P_s = {hi / 1e6:.4g} MPa]")
            p_cap[i] = (f[i] + h.area_rod * p_rod[i]) / h.area_cap
            if not 0 < p_cap[i] <= hi:
                raise InputError(f"inconsistent initial state: holding cylinder '{name}' at rest "
                                 f"needs a cap pressure of {p_cap[i] / 1e6:.4g} MPa, outside "
                                 f"(0, P_s = {hi / 1e6:.4g} MPa]")
            if not (act.s_min <= d[i] <= act.s_min + act.stroke):
                raise InputError(f"inconsistent initial state: cylinder '{name}' length "
                                 f"{d[i]:.6g} m lies outside its stroke")
        rest = np.zeros(model.n_act if self.coordinates == "actuator" else model.n)
        return self._pack((d, rest) if self.coordinates == "actuator" else (q, rest),
                          p_cap, p_rod)
