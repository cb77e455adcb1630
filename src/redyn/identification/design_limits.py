"""The rig's limits a designed experiment keeps: strokes, pressures, voltage, bandwidth.

:class:`DesignLimits` states them; :func:`resolve_limits` turns them into numbers for a model;
the planner checks every simulated sample against them (:func:`within`, with its extra
margins) and the final plan is reported against them set by set (:func:`check_limits`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from redyn.errors import InputError
from redyn.hydraulics.names import valve_gain_name
from redyn.hydraulics.rules import highest_supply_pressure
from redyn.identification.plan import PlanModel
from redyn.mechanics.model import Model
from redyn.plant.system import SystemOptions

#: The spool bandwidth assumed when the model has no spool dynamics [Hz] (the synthetic
#: rig's valve, ``synth.DEFAULT_SPOOL``).
DEFAULT_BANDWIDTH = 8.0


@dataclass(frozen=True)
class DesignLimits:
    """The rig's limits. stroke_margin [m] kept free at both ends of every stroke;
    pressure_floor [Pa absolute] every chamber stays above (cavitation); pressure_ceiling
    [Pa] below (None: the supply pressure); voltage [V]: |u| ≤ it (None: per cylinder the
    full spool opening 1/valve_gain); bandwidth [Hz] of the spool (None: its natural
    frequency when modelled — the options' spool, else the slowest of the model file's
    valve spools — else ``DEFAULT_BANDWIDTH``): each level change ramps over at
    least 1/bandwidth."""

    stroke_margin: float = 0.03
    pressure_floor: float = 0.2e6
    pressure_ceiling: float | None = None
    voltage: float | None = None
    bandwidth: float | None = None

    def __post_init__(self):
        for name in ("stroke_margin", "pressure_floor", "pressure_ceiling", "voltage",
                     "bandwidth"):
            v = getattr(self, name)
            if v is None and name in ("pressure_ceiling", "voltage", "bandwidth"):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and (v >= 0 if name != "voltage" and name != "bandwidth"
                                          else v > 0)):
                raise InputError(f"limits: {name} must be a "
                                 f"{'positive' if name in ('voltage', 'bandwidth') else 'non-negative'}"
                                 f" number, got {v!r}")


def resolve_limits(model: Model, limits: DesignLimits, pm: PlanModel,
                   options: SystemOptions | None) -> dict[str, object]:
    """The limits as numbers for this model: stroke bands (m, 2) m, floor and ceiling
    Pa, voltage (m,) V, bandwidth Hz."""
    acts = list(model.mechanism.actuators.values())
    bands = np.array([[a.s_min + limits.stroke_margin,
                       a.s_min + a.stroke - limits.stroke_margin] for a in acts])
    if np.any(bands[:, 1] <= bands[:, 0]):
        raise InputError(f"limits: a stroke margin of {limits.stroke_margin:g} m leaves no "
                         "stroke to move in")
    pars = dict(zip(pm.system.parameter_names, pm.p_nominal))
    mech = model.mechanism
    ceiling = (highest_supply_pressure(mech.supply, pars) if limits.pressure_ceiling is None
               else limits.pressure_ceiling)      # P_s, the relief's, the LS cut-off
    if not ceiling > limits.pressure_floor:
        raise InputError(f"limits: the pressure ceiling ({ceiling:g} Pa) must exceed the "
                         f"floor ({limits.pressure_floor:g} Pa)")
    full = np.array([1.0 / pars[valve_gain_name(mech, a)] for a in model.actuator_names])
    voltage = full if limits.voltage is None else np.full(len(acts), float(limits.voltage))
    spool = options.spool if options is not None else None
    own = [pars[f"{n}.valve.spool_bandwidth"] for n, a in mech.actuators.items()
           if a.hydraulics is not None and a.hydraulics.spool_order]   # the file's spools, Hz
    bandwidth = (limits.bandwidth if limits.bandwidth is not None else
                 spool.natural_frequency / (2 * math.pi) if spool is not None else
                 min(own) if own else DEFAULT_BANDWIDTH)
    return {"stroke_bands": bands, "pressure_floor": float(limits.pressure_floor),
            "pressure_ceiling": float(ceiling), "voltage": voltage,
            "bandwidth": float(bandwidth)}


def within(motion, lim: Mapping[str, object], pressure_margin: float,
           stroke_margin: float) -> bool:
    """Whether the motion (d, p_cap, p_rod) (n, m) keeps ``pressure_margin`` Pa and
    ``stroke_margin`` m inside the limits at every sample."""
    d, pc, pr = motion
    bands = lim["stroke_bands"]
    if np.any(d < bands[:, 0] + stroke_margin) or np.any(d > bands[:, 1] - stroke_margin):
        return False
    lo, hi = lim["pressure_floor"] + pressure_margin, lim["pressure_ceiling"] - pressure_margin
    return bool(np.all(pc >= lo) and np.all(pr >= lo) and np.all(pc <= hi)
                and np.all(pr <= hi))


def check_limits(t, u, motion, lim, actuators, label: str) -> tuple[dict, list[str]]:
    """(report, violations) of one simulated plan against the limits: per cylinder the
    extreme lengths, the extreme pressures, |u|; one line per violated limit naming the
    set, cylinder, value and time."""
    d, pc, pr = motion
    bands, out = lim["stroke_bands"], []
    for j, a in enumerate(actuators):
        for arr, what in ((pc, "cap"), (pr, "rod")):
            i = int(np.argmin(arr[:, j]))
            if arr[i, j] < lim["pressure_floor"]:
                out.append(f"{label}: {a} {what} pressure {arr[i, j] / 1e6:.3f} MPa below the "
                           f"floor {lim['pressure_floor'] / 1e6:.3g} MPa at t = {t[i]:.2f} s")
            i = int(np.argmax(arr[:, j]))
            if arr[i, j] > lim["pressure_ceiling"]:
                out.append(f"{label}: {a} {what} pressure {arr[i, j] / 1e6:.3f} MPa above "
                           f"{lim['pressure_ceiling'] / 1e6:.3g} MPa at t = {t[i]:.2f} s")
        for i, side, bad in ((int(np.argmin(d[:, j])), "below", d[:, j].min() < bands[j, 0]),
                             (int(np.argmax(d[:, j])), "above", d[:, j].max() > bands[j, 1])):
            if bad:
                out.append(f"{label}: {a} length {d[i, j]:.4f} m {side} its stroke band "
                           f"[{bands[j, 0]:.4f}, {bands[j, 1]:.4f}] m at t = {t[i]:.2f} s")
        if np.max(np.abs(u[:, j])) > lim["voltage"][j] * (1 + 1e-12):
            out.append(f"{label}: {a} input beyond ±{lim['voltage'][j]:g} V")
    report = {"d_min": d.min(axis=0), "d_max": d.max(axis=0),
              "p_min": float(min(pc.min(), pr.min())), "p_max": float(max(pc.max(), pr.max())),
              "u_max": np.max(np.abs(u), axis=0), "ok": not out}
    return report, out


def violation(motion, lim: Mapping[str, object], pressure_margin: float,
              stroke_margin: float, actuators) -> tuple[float, str]:
    """(amount, description) of the limit the motion (d, p_cap, p_rod) (n, m) breaks the
    most, the amount relative to its scale (stroke band widths, pressure range), ≤ 0 when
    every limit holds with its margins."""
    d, pc, pr = motion
    bands = lim["stroke_bands"]
    lo, hi = lim["pressure_floor"] + pressure_margin, lim["pressure_ceiling"] - pressure_margin
    span = hi - lo
    worst = (-math.inf, "")
    for j, a in enumerate(actuators):
        width = bands[j, 1] - bands[j, 0]
        for amount, text in (
                ((bands[j, 0] + stroke_margin - d[:, j].min()) / width,
                 f"{a} length {d[:, j].min():.4f} m below {bands[j, 0] + stroke_margin:.4f} m "
                 "(stroke margin)"),
                ((d[:, j].max() - bands[j, 1] + stroke_margin) / width,
                 f"{a} length {d[:, j].max():.4f} m above {bands[j, 1] - stroke_margin:.4f} m "
                 "(stroke margin)")):
            worst = max(worst, (amount, text))
        for arr, side in ((pc, "cap"), (pr, "rod")):
            low, high = float(arr[:, j].min()), float(arr[:, j].max())
            worst = max(worst, ((lo - low) / span, f"{a} {side} pressure {low / 1e6:.3f} MPa "
                                f"below the floor {lo / 1e6:.3g} MPa (pressure floor)"),
                        ((high - hi) / span, f"{a} {side} pressure {high / 1e6:.3f} MPa above "
                         f"{hi / 1e6:.3g} MPa (pressure ceiling)"))
    return worst
