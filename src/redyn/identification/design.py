"""Designed identification experiments: the valve inputs that make ``identify`` succeed.

``design_experiment`` plans a multilevel input sequence (``excitation.py``) segment by
segment. For each segment it integrates every candidate pair of levels (per cylinder 0 V
and ``levels`` openings each way beyond the deadband up to the voltage limit) with the
model's own sensitivities (``plan.py``), keeps those whose simulated motion respects the
rig's limits, and takes the one that maximizes the criterion of the information gathered
so far (greedy sequential design; when no candidate of a segment is feasible it backtracks
to the previous segment's next best). The criterion is of the Fisher information of the
fitted parameters, normalized by their nominal values, with the nuisance unknowns
(initial position offsets, rod pressures) eliminated (Schur complement):

* "D": log det (all parameters together), "E": its smallest eigenvalue (the worst
  determined combination), "A": −trace of its inverse (the sum of relative variances).

A weak prior (±100 % on the parameters, ±10 mm and ±1 MPa on the nuisance unknowns) keeps
the criterion finite while the record is still short; the predicted standard errors
reported are of the data alone, sqrt(diag(F⁻¹)) — ``identify``'s for χ²/dof = 1.

The rig's limits (:class:`DesignLimits`) are checked on every simulated sample: cylinder
lengths inside each stroke with a margin, chamber pressures between a floor (no
cavitation) and the supply, |u| within the voltage range, and level changes ramped over
at least one period of the spool's bandwidth. The planner keeps a little more distance
(``PLAN_PRESSURE_MARGIN``, ``PLAN_STROKE_MARGIN``) on the nominal plan, so that the plan
still respects the limits with the parameters unknown: the design is finally simulated
over ``sets`` parameter sets sampled in ±``perturbation`` of the nominal values (Latin
hypercube), and reports the worst-case predicted standard errors and each set's limits.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from redyn.errors import InputError
from redyn.hydraulics.valve_numbers import valve_numbers
from redyn.identification.design_criteria import (  # noqa: F401  (re-exported)
    criterion_value,
    marginal_information,
    standard_errors,
)
from redyn.identification.design_size import (  # noqa: F401  (re-exported)
    CRITERIA,
    MAX_COMBINATIONS,
    MAX_LEVELS,
    MAX_SAMPLES,
    MAX_SEGMENTS,
    MAX_SETS,
    ROUNDS,
    check_arguments,
    check_work,
)
from redyn.identification.design_limits import (  # noqa: F401  (re-exported)
    DesignLimits,
    check_limits,
    resolve_limits,
    violation,
    within,
)
from redyn.identification.design_search import (  # noqa: F401  (re-exported)
    FIRST_BACKTRACKS,
    MAX_BACKTRACKS,
    PLAN_PRESSURE_MARGIN,
    PLAN_STROKE_MARGIN,
    PRIOR_NUISANCE,
    PRIOR_PARAMETER,
    _segment_options,
    plan_levels,
)
from redyn.identification.design_context import (
    check_voltage,
    circuit_description,
    model_reference,
    plan_start,
)
from redyn.identification.excitation import Excitation, whole_samples
from redyn.identification.identify import TOLERANCE
from redyn.identification.parameters import default_parameters, parameter_kind
from redyn.identification.plan import PlanModel
from redyn.io.load import as_model
from redyn.mechanics.model import Model
from redyn.plant.simulate import DEFAULT_RTOL
from redyn.plant.system import UNITS, SystemOptions

#: The planner integrates at this tolerance (its criterion then agrees to 1e-3 with 1e-6's);
#: the design is evaluated at ``rtol`` (default DEFAULT_RTOL, as identify).
PLAN_RTOL = 1e-5


@dataclass(frozen=True, eq=False)
class ExperimentDesign:
    """The outcome of :func:`design_experiment`; plain data, arrays follow ``names``.

    excitation: the planned inputs (``Excitation``: levels (S, m) V, segment, ramp s);
    t (N,) s and u (N, m) V their samples; d, p_cap, p_rod (N, m) m, Pa: the planned
    motion at the nominal values. nominal (k,) SI; std_errors (k,) SI and
    relative_std_errors (k,) predicted at the nominal values; set_values (n_sets, k) SI,
    set_relative_std_errors (n_sets, k) for the sampled sets (row 0 nominal);
    worst_relative_std_errors (k,) their maximum; set_motion: per set (d, p_cap, p_rod).
    criterion ("D", "E", "A") and criterion_value (of the data alone, normalized units);
    limits: the resolved ones as numbers (stroke bands (m, 2) m, floor, ceiling Pa,
    voltage (m,) V, bandwidth Hz); limit_report: one dict per set (d_min, d_max (m,) m,
    p_min, p_max Pa, u_max V, ok); limits_ok: every set within every limit; violations:
    one line each. noise: the weights per channel; spool (ω rad/s, ζ) or None;
    n_integrations (segment integrations with sensitivities), n_screened (without: the
    candidates and sets checked against the limits); wall_seconds. model_ref: the built-in name or
    the model file (what a command is given); circuit: the valves, spools and supply the
    design used, in words; start: the rest state the plan starts from, in words;
    rejected: candidate segments whose integration failed (outside the model's range).
    """

    model_name: str
    actuators: tuple[str, ...]
    names: tuple[str, ...]
    units: tuple[str, ...]
    excitation: Excitation
    t: np.ndarray
    u: np.ndarray
    d: np.ndarray
    p_cap: np.ndarray
    p_rod: np.ndarray
    nominal: np.ndarray
    std_errors: np.ndarray
    relative_std_errors: np.ndarray
    set_values: np.ndarray
    set_relative_std_errors: np.ndarray
    worst_relative_std_errors: np.ndarray
    set_motion: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]
    criterion: str
    criterion_value: float
    tolerance: float
    limits: Mapping[str, object]
    limit_report: tuple[Mapping[str, object], ...]
    limits_ok: bool
    violations: tuple[str, ...]
    noise: Mapping[str, float]
    spool: tuple[float, float] | None
    n_integrations: int
    wall_seconds: float
    model_ref: str = ""
    circuit: str = ""
    start: str = ""
    rejected: int = 0
    n_screened: int = 0

    def rows(self) -> list[dict[str, object]]:
        """One dict per parameter: the columns of the predicted-errors CSV."""
        out = []
        for i, n in enumerate(self.names):
            worst = float(self.worst_relative_std_errors[i])
            out.append({"parameter": n, "unit": self.units[i],
                        "nominal": float(self.nominal[i]),
                        "predicted_std_error": float(self.std_errors[i]),
                        "predicted_relative_percent": 100 * float(self.relative_std_errors[i]),
                        "worst_case_relative_percent": 100 * worst,
                        "certifiable_worst_case": bool(2 * worst <= self.tolerance)})
        return out


# -- planning --------------------------------------------------------------------------------
def candidate_levels(pm: PlanModel, voltage: np.ndarray, levels: int) -> list[np.ndarray]:
    """Per cylinder the candidate levels (V): 0 V and, each way, ``levels`` spool openings
    x0 + (1 − x0) i/levels (x0 the deadband) in volts, capped at the voltage limit."""
    pars = dict(zip(pm.system.parameter_names, pm.p_nominal))
    pars.update(valve_numbers(pm.model.mechanism, pars, pm.system.options))  # every kind
    per = []
    for j, a in enumerate(pm.model.actuator_names):
        x0, kv = pars[f"{a}.deadband"], pars[f"{a}.valve_gain"]
        mags = np.minimum((x0 + (1 - x0) * np.arange(1, levels + 1) / levels) / kv, voltage[j])
        mags = np.unique(mags[mags > 0])
        per.append(np.concatenate([[0.0], mags, -mags]))
    return per


def _stage(status: Callable[[str], None] | None, stage: str):
    """status prefixed by the stage's name (None without status)."""
    return None if status is None else (lambda text: status(f"{stage} {text}"))


def run_plan(pm: PlanModel, excitation: Excitation, p: np.ndarray):
    """The whole plan at parameters p (n_p,): (motion (d, p_cap, p_rod) (N, m) at every
    sample from t = 0, Fisher information (n_w, n_w)); InputError if it fails."""
    xa = pm.initial()
    X0 = xa[:, None]
    parts, F = [X0[:pm.system.n_z]], pm.fisher(X0)
    prev, rate = np.zeros(len(excitation.actuators)), 1.0 / excitation.ramp
    for s, level in enumerate(excitation.levels):
        out = pm.segment(xa, prev, level, rate, p)
        if out is None:
            raise InputError(f"the plan cannot be simulated beyond t = "
                             f"{s * excitation.segment:g} s at these parameters")
        X, G = out
        parts.append(X[:pm.system.n_z])
        F += G
        xa, prev = X[:, -1], level
    return pm.motion(np.hstack(parts)), F


def latin_hypercube(nominal: np.ndarray, n: int, perturbation: float, seed: int) -> np.ndarray:
    """n sets (n, k) of values in [1 − perturbation, 1 + perturbation] × nominal, one per
    stratum of every parameter (Latin hypercube), seeded."""
    rng = np.random.default_rng(seed)
    k = len(nominal)
    u = (np.argsort(rng.random((n, k)), axis=0) + rng.random((n, k))) / max(n, 1)
    return nominal * (1 - perturbation + 2 * perturbation * u)


def design_experiment(model: Model | str, duration: float = 16.0, sample_period: float = 0.01,
                      fit: Sequence[str] | None = None, criterion: str = "D", *,
                      parameters: Mapping[str, float] | None = None,
                      options: SystemOptions | None = None, limits: DesignLimits | None = None,
                      segment: float = 0.5, levels: int = 3,
                      noise: Mapping[str, float] | None = None, use_pressures: bool = True,
                      sets: int = 4, perturbation: float = 0.3, seed: int = 0,
                      rtol: float = DEFAULT_RTOL, initial_q=None, initial_rod_pressure=None,
                      progress: Callable[[float], None] | None = None,
                      status: Callable[[str], None] | None = None) -> ExperimentDesign:
    """Design valve inputs (duration s, sampled every sample_period s) that determine the
    parameters ``fit`` (default V01, V02, C_t, F_c, β of every cylinder) of ``model``.

    criterion: "D", "E" or "A" (see the module). parameters: {name: value} overriding the
    model file's (the nominal point); options: the model's SystemOptions (spool dynamics,
    as ``identify`` will use them); limits: :class:`DesignLimits`; segment (s): length of a
    level; levels: openings per direction; noise, use_pressures: as ``identify``; sets:
    parameter sets sampled in ±perturbation (seed) for the worst case; rtol: of the
    integration; initial_q (rad), initial_rod_pressure (Pa): the rest state at t = 0
    (default the experiment's); progress(fraction) as the work advances, status(text)
    at each stage (compiling, the segment being planned, checking the sets).
    """
    wall = time.perf_counter()
    limits = DesignLimits() if limits is None else limits
    criterion = criterion.upper() if isinstance(criterion, str) else criterion
    n_seg = check_arguments(duration, sample_period, segment, criterion, levels, sets,
                             perturbation, limits, seed)
    if options is not None and not isinstance(options, SystemOptions):
        raise InputError(f"options must be a redyn.SystemOptions, got {options!r}")
    if isinstance(fit, str):
        raise InputError(f"fit is the list of parameter names to determine, got {fit!r}")
    model = as_model(model)
    names = list(fit) if fit else default_parameters(model)
    samples = whole_samples(segment, sample_period, "the segment length")
    if status is not None:
        status("compiling the sensitivities (once per model and parameters)")
    pm = PlanModel(model, names, options=options, parameters=parameters, noise=noise,
                   use_pressures=use_pressures, sample_period=sample_period,
                   samples=samples, rtol=rtol, initial_q=initial_q,
                   initial_rod_pressure=initial_rod_pressure,
                   limit=check_work(n_seg, model.n_act, levels))
    planner = pm if rtol >= PLAN_RTOL else PlanModel(
        model, names, options=options, parameters=parameters, noise=noise,
        use_pressures=use_pressures, sample_period=sample_period, samples=samples,
        rtol=PLAN_RTOL, initial_q=initial_q, initial_rod_pressure=initial_rod_pressure)
    lim = resolve_limits(model, limits, pm, options)
    ramp = math.ceil(1.0 / lim["bandwidth"] / sample_period - 1e-9) * sample_period
    if ramp > segment + 1e-12:
        raise InputError(f"the segment ({segment:g} s) is shorter than the ramp the spool "
                         f"bandwidth needs ({ramp:g} s)")
    names, k = pm.names, len(pm.names)             # "base" expanded (unknowns.py)
    values = pm.start
    set_values = np.vstack([values[None, :],
                            latin_hypercube(values, sets, perturbation, seed)])
    check_voltage(pm, lim["voltage"], limits)
    start = plan_start(pm, planner, lim, PLAN_PRESSURE_MARGIN)
    per = candidate_levels(pm, lim["voltage"], levels)
    plan_sets = [pm.parameter_vector(v) for v in set_values[1:]]
    try:
        chosen = plan_levels(planner, per, n_seg, 1.0 / ramp, criterion, lim, plan_sets,
                             progress=progress, max_backtracks=FIRST_BACKTRACKS,
                             status=_stage(status, "planning"))
    except InputError:          # a dead end: again, never ending where holding breaks a limit
        chosen = plan_levels(planner, per, n_seg, 1.0 / ramp, criterion, lim, plan_sets,
                             progress=progress, hold_ahead=True,
                             status=_stage(status, "planning again (holding ahead)"))
    exc = Excitation(tuple(model.actuator_names), chosen, segment, ramp, sample_period)
    t, u = exc.times(), exc.evaluate(exc.times())
    motions, rel, reports, violations = [], [], [], []
    for i, v in enumerate(set_values):
        if status is not None:
            status(f"checking the plan at parameter set {i + 1} of {len(set_values)}")
        motion, F = run_plan(pm, exc, pm.parameter_vector(v))
        std = standard_errors(F, k) * pm.scales
        if i == 0:
            F_nominal, std_nominal = F, std
        rel.append(std / np.abs(np.where(v != 0, v, pm.scales)))
        report, bad = check_limits(t, u, motion, lim, model.actuator_names,
                                   "nominal" if i == 0 else f"set {i}")
        motions.append(motion)
        reports.append(report)
        violations += bad
        if progress is not None:
            progress(0.9 + 0.1 * (i + 1) / len(set_values))
    rel = np.array(rel)
    if not np.all(np.isfinite(std_nominal)):
        lost = [n for n, v in zip(names, std_nominal) if not np.isfinite(v)]
        raise InputError(f"the best plan within the limits does not determine "
                         f"{', '.join(lost)} (no information on them): leave them out of "
                         "--param, or widen the limits (--voltage, the pressures)")
    spool = None if options is None or options.spool is None else (
        options.spool.natural_frequency, options.spool.damping)
    return ExperimentDesign(
        model_name=model.name, actuators=tuple(model.actuator_names), names=tuple(names),
        units=tuple(UNITS.get(parameter_kind(n), "") for n in names), excitation=exc,
        t=t, u=u, d=motions[0][0], p_cap=motions[0][1], p_rod=motions[0][2],
        nominal=values, std_errors=std_nominal, relative_std_errors=rel[0],
        set_values=set_values, set_relative_std_errors=rel,
        worst_relative_std_errors=rel.max(axis=0), set_motion=tuple(motions),
        criterion=criterion,
        criterion_value=criterion_value(F_nominal, k, criterion) if np.all(
            np.isfinite(std_nominal)) else -math.inf,
        tolerance=TOLERANCE, limits=lim, limit_report=tuple(reports),
        limits_ok=not violations, violations=tuple(violations), noise=dict(pm.noise),
        spool=spool, n_integrations=pm.n_integrations + (
            planner.n_integrations if planner is not pm else 0),
        n_screened=planner.n_screened,
        wall_seconds=time.perf_counter() - wall, model_ref=model_reference(model),
        circuit=circuit_description(model, options), start=start,
        rejected=pm.n_failed + (planner.n_failed if planner is not pm else 0))
