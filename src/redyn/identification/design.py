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

import itertools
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
from redyn.identification.design_limits import (
    DesignLimits,
    check_limits,
    resolve_limits,
    violation,
    within,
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

CRITERIA = ("D", "E", "A")

#: Extra distance the planner keeps from the pressure limits [Pa] and the stroke ends [m]
#: on the nominal plan, for the parameter sets it does not simulate while planning.
PLAN_PRESSURE_MARGIN = 0.02e6
PLAN_STROKE_MARGIN = 0.01

#: Prior standard deviations in normalized units: parameters (±100 %), nuisance (±10 mm,
#: ±1 MPa).
PRIOR_PARAMETER, PRIOR_NUISANCE = 1.0, 10.0

MAX_BACKTRACKS = 200
FIRST_BACKTRACKS = 20          # before planning again with hold_ahead (``plan_levels``)

#: Sizes a design may have, checked before anything is built: segments of the plan,
#: samples of the record, valve openings per direction, parameter sets.
MAX_SEGMENTS = 400
MAX_COMBINATIONS = 2000        # level combinations tried when coordinate search finds none
MAX_SAMPLES = 200_000
MAX_LEVELS = 10
MAX_SETS = 50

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
    n_integrations (segment integrations); wall_seconds. model_ref: the built-in name or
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


def _prior(pm: PlanModel) -> np.ndarray:
    k = len(pm.names)
    return np.diag(np.concatenate([np.full(k, PRIOR_PARAMETER**-2.0),
                                   np.full(pm.n_nuisance, PRIOR_NUISANCE**-2.0)]))


def _segment_options(pm, per, xa, F, prev, rate, criterion, lim, rounds, closest):
    """The evaluated feasible levels of one segment, best first: (criterion, level,
    augmented end state, information); ``closest`` [amount, text] is lowered to the
    infeasible candidate that came closest to the limits (``violation``). Coordinate search: from the previous levels, each
    cylinder's level in turn is set to its best candidate with the others held, for
    ``rounds`` sweeps; every combination of the grid only when that finds none feasible."""
    k, p, seen = len(pm.names), pm.p_nominal, {}

    def try_level(level):
        key = tuple(level)
        if key not in seen:
            out = pm.segment(xa, prev, level, rate, p)
            ok = out is not None and within(pm.motion(out[0]), lim, PLAN_PRESSURE_MARGIN,
                                             PLAN_STROKE_MARGIN)
            if out is not None and not ok:
                amount, text = violation(pm.motion(out[0]), lim, PLAN_PRESSURE_MARGIN,
                                         PLAN_STROKE_MARGIN, pm.model.actuator_names)
                if amount < closest[0]:
                    closest[:] = [amount, f"{text} at levels "
                                  + ", ".join(f"{v:.3g}" for v in level) + " V"]
            seen[key] = ((criterion_value(F + out[1], k, criterion), level.copy(),
                          out[0][:, -1].copy(), F + out[1]) if ok else None)
        return seen[key]

    current = prev.copy()
    for _ in range(rounds):
        for j, values in enumerate(per):
            best = None
            for v in values:
                level = current.copy()
                level[j] = v
                opt = try_level(level)
                if opt is not None and (best is None or opt[0] > best[0]):
                    best = opt
            if best is not None:
                current = best[1].copy()
    if not any(seen.values()):
        for combo in itertools.islice(itertools.product(*per), MAX_COMBINATIONS):
            try_level(np.array(combo))
    return sorted((o for o in seen.values() if o is not None), key=lambda o: -o[0])


def plan_levels(pm: PlanModel, per: list[np.ndarray], n_segments: int, rate: float,
                criterion: str, lim: Mapping[str, object], sets: Sequence[np.ndarray] = (),
                rounds: int = 2, progress: Callable[[float], None] | None = None,
                hold_ahead: bool = False, max_backtracks: int = MAX_BACKTRACKS) -> np.ndarray:
    """The greedy sequential design: levels (n_segments, m) V. Each segment takes the
    candidate of largest criterion (``_segment_options``, at the nominal values) whose
    segment also keeps within the limits at every parameter vector of ``sets`` (n_p,),
    simulated alongside (and with ``hold_ahead``, from whose end the machine can also hold
    its valves closed for a segment within the limits: no drift into a stroke end the
    next segment cannot leave); where a segment has none it backtracks to the previous
    segment's next best."""
    stack: list[list] = []      # per planned segment: [options, chosen index, set states]
    xa, prev = pm.initial(), np.zeros(len(per))
    F = _prior(pm) + pm.fisher(xa[:, None])          # the sample at t = 0 counts too
    backtracks = 0

    def robust(option, states):
        """The sets' states after ``option``'s segment, or None if one breaks a limit."""
        out = []
        for x, p in zip(states, sets):
            seg = pm.segment(x, prev, option[1], rate, p)
            if seg is None or not within(pm.motion(seg[0]), lim, PLAN_PRESSURE_MARGIN,
                                          PLAN_STROKE_MARGIN):
                return None
            out.append(seg[0][:, -1].copy())
        if hold_ahead and len(stack) < n_segments:
            seg = pm.segment(option[2], option[1], np.zeros(len(per)), rate, pm.p_nominal)
            if seg is None or not within(pm.motion(seg[0]), lim, PLAN_PRESSURE_MARGIN,
                                         PLAN_STROKE_MARGIN):
                return None
        return out

    closest = [math.inf, ""]      # per segment: the infeasible candidate nearest the limits
    deepest = [0, ""]             # the furthest segment reached and its closest candidate
    options = _segment_options(pm, per, xa, F, prev, rate, criterion, lim, rounds, closest)
    stack.append([options, -1, None])
    while True:
        top = stack[-1]
        base = stack[-2][2] if len(stack) > 1 else [pm.initial()] * len(sets)
        prev = stack[-2][0][stack[-2][1]][1] if len(stack) > 1 else np.zeros(len(per))
        top[1] += 1
        while top[1] < len(top[0]):
            top[2] = robust(top[0][top[1]], base)
            if top[2] is not None:
                break
            top[1] += 1
        if top[1] >= len(top[0]):          # nothing feasible here: back to the segment before
            if len(stack) >= deepest[0]:
                deepest[:] = [len(stack), closest[1] or "every candidate's integration "
                              "failed (outside the model's range)"]
            backtracks += 1
            stack.pop()
            if not stack or backtracks > max_backtracks:
                raise InputError(
                    f"no plan stays within the limits beyond segment {deepest[0] - 1} of "
                    f"{n_segments}: at segment {deepest[0]} the candidate closest to the "
                    f"limits still breaks one: {deepest[1]}; relax that limit "
                    "(--pressure-floor, --pressure-ceiling, --stroke-margin, --voltage) or "
                    "shorten the segments")
            continue
        if progress is not None:
            progress(0.9 * len(stack) / n_segments)
        if len(stack) == n_segments:
            return np.array([st[0][st[1]][1] for st in stack])
        chosen = top[0][top[1]]
        prev, xa, F = chosen[1], chosen[2], chosen[3]
        closest[:] = [math.inf, ""]
        options = _segment_options(pm, per, xa, F, prev, rate, criterion, lim, rounds, closest)
        stack.append([options, -1, None])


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


def _check_arguments(duration, sample_period, segment, criterion, levels, sets,
                     perturbation, limits, seed=0) -> int:
    """The number of segments; InputError naming the argument (and its option) at fault;
    every size within its limit before anything is built."""
    for name, v in (("the duration (--duration)", duration),
                    ("the segment length (--segment)", segment),
                    ("the sample period (--sample-period)", sample_period)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number of seconds, got {v!r}")
    if duration / sample_period > MAX_SAMPLES:
        raise InputError(f"{duration:g} s sampled every {sample_period:g} s is "
                         f"{duration / sample_period:.3g} samples (--duration, "
                         f"--sample-period); a design records at most {MAX_SAMPLES}")
    if duration / segment > MAX_SEGMENTS + 0.5:
        raise InputError(f"{duration:g} s in segments of {segment:g} s is "
                         f"{duration / segment:.0f} segments (--duration, --segment); a "
                         f"design plans at most {MAX_SEGMENTS}")
    n_seg = round(duration / segment)
    if n_seg < 1 or abs(n_seg * segment - duration) > 1e-9 * duration:
        raise InputError(f"the duration ({duration:g} s) must be a whole multiple of the "
                         f"segment length ({segment:g} s)")
    whole_samples(segment, sample_period, "the segment length")
    if criterion not in CRITERIA:
        raise InputError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    for name, v, lo, hi in (("levels (--levels)", levels, 1, MAX_LEVELS),
                            ("sets (--sets)", sets, 0, MAX_SETS),
                            ("the seed (--seed)", seed, 0, 2**63 - 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise InputError(f"{name} must be a whole number in [{lo}, {hi}], got {v!r}")
    if isinstance(perturbation, bool) or not isinstance(perturbation, (int, float)) or not (
            0 <= perturbation < 1):
        raise InputError(f"the perturbation must lie in [0, 1), got {perturbation!r}")
    if not isinstance(limits, DesignLimits):
        raise InputError(f"limits must be a redyn.DesignLimits, got {limits!r}")
    return int(n_seg)


def design_experiment(model: Model | str, duration: float = 16.0, sample_period: float = 0.01,
                      fit: Sequence[str] | None = None, criterion: str = "D", *,
                      parameters: Mapping[str, float] | None = None,
                      options: SystemOptions | None = None, limits: DesignLimits | None = None,
                      segment: float = 0.5, levels: int = 3,
                      noise: Mapping[str, float] | None = None, use_pressures: bool = True,
                      sets: int = 4, perturbation: float = 0.3, seed: int = 0,
                      rtol: float = DEFAULT_RTOL, initial_q=None, initial_rod_pressure=None,
                      progress: Callable[[float], None] | None = None) -> ExperimentDesign:
    """Design valve inputs (duration s, sampled every sample_period s) that determine the
    parameters ``fit`` (default V01, V02, C_t, F_c, β of every cylinder) of ``model``.

    criterion: "D", "E" or "A" (see the module). parameters: {name: value} overriding the
    model file's (the nominal point); options: the model's SystemOptions (spool dynamics,
    as ``identify`` will use them); limits: :class:`DesignLimits`; segment (s): length of a
    level; levels: openings per direction; noise, use_pressures: as ``identify``; sets:
    parameter sets sampled in ±perturbation (seed) for the worst case; rtol: of the
    integration; initial_q (rad), initial_rod_pressure (Pa): the rest state at t = 0
    (default the experiment's); progress(fraction) as the work advances.
    """
    wall = time.perf_counter()
    limits = DesignLimits() if limits is None else limits
    criterion = criterion.upper() if isinstance(criterion, str) else criterion
    n_seg = _check_arguments(duration, sample_period, segment, criterion, levels, sets,
                             perturbation, limits, seed)
    model = as_model(model)
    names = list(fit) if fit else default_parameters(model)
    samples = whole_samples(segment, sample_period, "the segment length")
    pm = PlanModel(model, names, options=options, parameters=parameters, noise=noise,
                   use_pressures=use_pressures, sample_period=sample_period,
                   samples=samples, rtol=rtol, initial_q=initial_q,
                   initial_rod_pressure=initial_rod_pressure)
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
                             progress=progress, max_backtracks=FIRST_BACKTRACKS)
    except InputError:          # a dead end: again, never ending where holding breaks a limit
        chosen = plan_levels(planner, per, n_seg, 1.0 / ramp, criterion, lim, plan_sets,
                             progress=progress, hold_ahead=True)
    exc = Excitation(tuple(model.actuator_names), chosen, segment, ramp, sample_period)
    t, u = exc.times(), exc.evaluate(exc.times())
    motions, rel, reports, violations = [], [], [], []
    for i, v in enumerate(set_values):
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
        spool=spool, n_integrations=pm.n_integrations + (planner.n_integrations if planner is not pm else 0),
        wall_seconds=time.perf_counter() - wall, model_ref=model_reference(model),
        circuit=circuit_description(model, options), start=start,
        rejected=pm.n_failed + (planner.n_failed if planner is not pm else 0))
