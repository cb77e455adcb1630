"""The paper's claim, tested: on a demanding motion of both cylinders, model-based control
(the inverse-model feedforward plus feedback) against PI position control alone.

``compare_controllers`` runs both at the same control period from the same trimmed start
and returns the maximum and RMS tracking errors per cylinder; ``write_comparison`` writes
them as a table (CSV and Markdown) and a figure of the errors over time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from redyn.control.closed_loop import simulate_closed_loop
from redyn.control.controllers import ModelBasedController, PIController
from redyn.control.result import ClosedLoopResult
from redyn.errors import refuse_existing
from redyn.io.files import atomic_write, write_text
from redyn.mechanics.model import Model
from redyn.plant.compile import Plant
from redyn.plant.system import HydraulicSystem

#: Both cylinders at once, fast enough that the dynamics matter: the lift cylinder lowers
#: and raises 40 mm in 4 s (peak 31 mm/s, three quarters of its valve's extension flow),
#: the horizontal one strokes 60 mm in 3 s (peak 63 mm/s), from the experiment's start.
DEMANDING = {"lift": "1.30213126 - 0.02*(1-cos(pi*t/2))",
             "horizontal": "1.48235376 + 0.03*(1-cos(pi*t/1.5))"}


def demanding_reference(model: Model) -> dict[str, str]:
    """The demo's motion (m, expressions of t) for ``model``: ``DEMANDING`` on the paper's
    machine (its cylinders, from its experiment's start); on any other, every cylinder
    from the experiment's start (the reference configuration without one) strokes
    2a = 40 mm (a quarter of its room, if less) towards the end with more room and back,
    a (1 − cos(πt/T)) with T = 2 s, 1.5 s, 2 s, ... by the drive's place among all drives
    (peaks πa/T: 31 and 42 mm/s); other drives (a slew) are held, and take their turn of T."""
    mech = model.mechanism
    exp = mech.experiment
    q0 = np.asarray(exp.initial_q if exp is not None else mech.q_reference, float)
    d0 = np.asarray(model.kinematics(q0)[0], float)
    names = list(model.actuator_names)
    start = {a: f"{float(d0[names.index(a)]):.8f}" for a in DEMANDING if a in names}
    if set(names) == set(DEMANDING) and all(DEMANDING[a].startswith(v)
                                            for a, v in start.items()):
        return dict(DEMANDING)
    ref: dict[str, str] = {}
    for name, act, d in zip(names, mech.actuators.values(), d0.tolist()):
        if name not in mech.cylinders:
            ref[name] = repr(d)
            continue
        up, down = act.s_min + act.stroke - d, d - act.s_min
        a = min(0.02, max(up, down) / 8.0)
        sign = "+" if up >= down else "-"
        period = (2.0, 1.5)[len(ref) % 2]
        ref[name] = f"{d!r} {sign} {a:.6g}*(1-cos(pi*t/{period}))"
    return ref


@dataclass(frozen=True, eq=False)
class Comparison:
    """runs: {controller name: ClosedLoopResult}; rows: (controller, cylinder, max |e| mm,
    RMS e mm)."""

    runs: dict[str, ClosedLoopResult]
    rows: list[tuple[str, str, float, float]]

    def markdown(self) -> str:
        lines = ["| controller | cylinder | max error (mm) | RMS error (mm) |",
                 "|---|---|---|---|"]
        lines += [f"| {c} | {a} | {mx:.3f} | {rms:.3f} |" for c, a, mx, rms in self.rows]
        return "\n".join(lines)


def compare_controllers(model: Model, reference=None, duration: float = 12.0,
                        control_period: float = 1e-3, controllers=None) -> Comparison:
    """PI alone against model-based control on ``reference`` ({cylinder: expression of t,
    m}; default ``demanding_reference(model)``)."""
    plant = Plant(HydraulicSystem(model))
    controllers = controllers or {"pi": PIController(), "model-based": ModelBasedController()}
    reference = reference or demanding_reference(model)
    runs, rows = {}, []
    for name, c in controllers.items():
        r = simulate_closed_loop(model, c, control_period, reference, duration=duration,
                                 plant=plant)
        runs[name] = r
        for a, e in r.tracking().items():
            rows.append((name, a, e["max"] * 1e3, e["rms"] * 1e3))
    return Comparison(runs, rows)


def write_comparison(cmp: Comparison, out: Path, overwrite: bool = False) -> list[Path]:
    """tracking.csv, tracking.md and tracking.png/.svg in ``out``; the paths."""
    from redyn.plots import plt, save

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csv, md = out / "tracking.csv", out / "tracking.md"
    refuse_existing([csv, md], overwrite)
    with atomic_write(csv, overwrite) as fh:
        fh.write("controller, cylinder, max_error [mm], rms_error [mm]\n")
        for c, a, mx, rms in cmp.rows:
            fh.write(f"{c}, {a}, {mx:.6g}, {rms:.6g}\n")
    write_text(md, cmp.markdown() + "\n", overwrite)
    first = next(iter(cmp.runs.values()))
    fig, axes = plt.subplots(len(first.actuators), 1, figsize=(8, 5), sharex=True)
    for i, (ax, a) in enumerate(zip(np.atleast_1d(axes), first.actuators)):
        for name, r in cmp.runs.items():
            ax.plot(r.t, r.error[:, i] * 1e3, label=name)
        ax.set_ylabel(f"error {a} [mm]")
        ax.grid(True, alpha=0.3)
        ax.legend()
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.suptitle("tracking error: PI alone against model-based control")
    return [csv, md] + save(fig, out / "tracking", overwrite)
