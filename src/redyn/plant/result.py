"""The result of a simulation: time series of one run (arrays and metadata only)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from redyn.io.files import atomic_write

UNITS = {"t": "s", "d": "m", "ddot": "m/s", "dddot": "m/s^2", "p_cap": "Pa", "p_rod": "Pa",
         "q_a": "m^3/s", "q_b": "m^3/s", "force": "N", "pressure_force": "N", "friction": "N",
         "end_stop": "N", "u": "V", "x_v": "-", "q": "rad", "qdot": "rad/s", "qddot": "rad/s^2",
         "p_supply": "Pa", "q_pump": "m^3/s", "q_relief": "m^3/s", "q_supply": "m^3/s",
         "p_ls": "Pa"}
# A swing drive's d is the slew angle and its force a torque:
ROTARY_UNITS = {"d": "rad", "ddot": "rad/s", "dddot": "rad/s^2", "force": "N m",
                "pressure_force": "N m", "friction": "N m", "end_stop": "N m"}
ACTUATOR_SERIES = ("u", "d", "ddot", "dddot", "p_cap", "p_rod", "q_a", "q_b", "force",
                   "pressure_force", "friction", "end_stop", "x_v")
JOINT_SERIES = ("q", "qdot", "qddot")
DERIVED_SERIES = ACTUATOR_SERIES[1:] + JOINT_SERIES     # from the system's output function
# Of a supply whose pressure is a state (pump_relief, load_sensing; p_ls of the latter):
# (N,) each, but q_supply, the flow each valve draws from the supply line, (N, m).
SUPPLY_SERIES = ("p_supply", "q_pump", "q_relief", "q_supply", "p_ls")


def supply_series(series: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The supply's series of the system's outputs (each (N, k)): (N,), q_supply (N, m)."""
    return {k: (series[k] if k == "q_supply" else np.ravel(series[k]))
            for k in SUPPLY_SERIES if k in series}


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time series of one run, one row per sample; units in ``UNITS``. Plain data: arrays,
    names and numbers, picklable, holding nothing of the model or the simulator.

    t (N,) s; per cylinder (N, m): u (V), d (m), ddot (m/s), dddot (m/s²), p_cap, p_rod (Pa),
    q_a, q_b (m³/s into cap and rod chamber), force (N, net on the mechanism),
    pressure_force, friction, end_stop (N), x_v (-); per coordinate (N, n): q, qdot, qddot
    (rad, or m for a slider: ``coordinate_units``).
    supply: of a supply whose pressure is a state, {"p_supply", "q_pump", "q_relief",
    "p_ls" (load sensing): (N,), "q_supply": (N, m) drawn by each valve} (Pa, m³/s),
    else empty.
    z (N, n_z) is the raw state. status is "ok" or "failed" (then t ends where it failed).
    warnings: what in the run deserves a look (``events.py``), earliest first.
    stats: the integrator ("method"), its tolerances ("rtol", "atol"), "fallbacks": (t
    failed, why, t CVODES took over) for each stretch the native BDF could not integrate,
    and wall times in s (wall_seconds: integration, compile_seconds, prepare_seconds:
    building the Simulator).
    """

    t: np.ndarray
    u: np.ndarray
    z: np.ndarray
    d: np.ndarray
    ddot: np.ndarray
    dddot: np.ndarray
    p_cap: np.ndarray
    p_rod: np.ndarray
    q_a: np.ndarray
    q_b: np.ndarray
    force: np.ndarray
    pressure_force: np.ndarray
    friction: np.ndarray
    end_stop: np.ndarray
    x_v: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    actuators: tuple[str, ...]
    coordinates: tuple[str, ...]
    state_names: tuple[str, ...]
    status: str = "ok"
    message: str = ""
    stats: Mapping[str, object] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    supply: Mapping[str, np.ndarray] = field(default_factory=dict)
    # the SI unit of each coordinate ("rad", or "m" for a slider); () reads as all "rad"
    coordinate_units: tuple[str, ...] = ()
    rotary: tuple[str, ...] = ()      # the actuators that are swing drives (rad, N m)
    # a swing brake's (plant/brake_events.py): "state" (N,) codes into "states" (released,
    # engaged, slipping), "torque" (N,) N m its torque on the swing, "needed" (N,) N m the
    # torque that would hold it, "events" ((t s, state, why), ...), "drive"; else empty
    brake: Mapping[str, object] = field(default_factory=dict)

    def unit(self, key: str, actuator: str) -> str:
        """The unit of series ``key`` of ``actuator`` ("m" or, for a swing drive, "rad")."""
        return ROTARY_UNITS.get(key, UNITS[key]) if actuator in self.rotary else UNITS[key]

    def series(self) -> dict[str, np.ndarray]:
        """The series computed from the states, by name: d, ddot, ..., q, qdot, qddot."""
        return {k: getattr(self, k) for k in DERIVED_SERIES}

    def columns(self) -> list[tuple[str, str, np.ndarray]]:
        """(column name, unit, values (N,)) of every series, e.g. ("d_lift", "m", ...)."""
        cols = [("t", "s", self.t)]
        for key in ACTUATOR_SERIES:
            arr = getattr(self, key)
            cols += [(f"{key}_{a}", self.unit(key, a), arr[:, i])
                     for i, a in enumerate(self.actuators)]
        units = self.coordinate_units or ("rad",) * len(self.coordinates)
        for key, rate in zip(JOINT_SERIES, ("", "/s", "/s^2")):
            arr = getattr(self, key)
            cols += [(f"{key}_{c}", units[i] + rate, arr[:, i])
                     for i, c in enumerate(self.coordinates)]
        for key, arr in self.supply.items():
            if arr.ndim == 2:
                cols += [(f"{key}_{a}", UNITS[key], arr[:, i])
                         for i, a in enumerate(self.actuators)]
            else:
                cols.append((key, UNITS[key], arr))
        if self.brake:
            a = self.brake["drive"]
            cols += [(f"brake_state_{a}", "-", self.brake["state"]),
                     (f"brake_torque_{a}", "N m", self.brake["torque"]),
                     (f"brake_needed_{a}", "N m", self.brake["needed"])]
        return cols

    def to_csv(self, path, overwrite: bool = False) -> Path:
        """Write every series with units in the header ("d_lift [m]"); never overwrites
        an existing file unless asked."""
        path = Path(path)
        cols = self.columns()
        header = ", ".join(f"{name} [{unit}]" for name, unit, _ in cols)
        data = np.column_stack([c[2] for c in cols])
        with atomic_write(path, overwrite) as fh:
            fh.write(f"# redyn simulation, status: {self.status}\n")
            fh.write(header + "\n")
            np.savetxt(fh, data, delimiter=", ", fmt="%.10g")
        return path
