"""The greedy sequential search of a designed experiment (``design.py``): per segment the
candidate levels of a coordinate search, screened on their states alone and integrated
with their sensitivities where they keep within the limits (``_segment_options``), and
the plan segment by segment with backtracking (``plan_levels``)."""

from __future__ import annotations

import itertools
import math
from typing import Callable, Mapping, Sequence

import numpy as np

from redyn.errors import InputError
from redyn.identification.design_criteria import criterion_value
from redyn.identification.design_limits import violation, within
from redyn.identification.design_size import MAX_COMBINATIONS, ROUNDS
from redyn.identification.plan import PlanModel

#: Extra distance the planner keeps from the pressure limits [Pa] and the stroke ends [m]
#: on the nominal plan, for the parameter sets it does not simulate while planning.
PLAN_PRESSURE_MARGIN = 0.02e6
PLAN_STROKE_MARGIN = 0.01

#: Prior standard deviations in normalized units: parameters (±100 %), nuisance (±10 mm,
#: ±1 MPa).
PRIOR_PARAMETER, PRIOR_NUISANCE = 1.0, 10.0

MAX_BACKTRACKS = 200
FIRST_BACKTRACKS = 20          # before planning again with hold_ahead (``plan_levels``)


def _prior(pm: PlanModel) -> np.ndarray:
    k = len(pm.names)
    return np.diag(np.concatenate([np.full(k, PRIOR_PARAMETER**-2.0),
                                   np.full(pm.n_nuisance, PRIOR_NUISANCE**-2.0)]))


def _segment_options(pm, per, xa, F, prev, rate, criterion, lim, rounds, closest,
                     status=None, grid=True, hold=False, sets=None):
    """The evaluated feasible levels of one segment, best first: (criterion, level,
    augmented end state, information); ``closest`` [amount, text] is lowered to the
    infeasible candidate that came closest to the limits (``violation``). Coordinate
    search: from the previous levels, each cylinder's level in turn is set to its best
    candidate with the others held, for ``rounds`` sweeps; with ``grid``, every combination
    of the grid (up to ``MAX_COMBINATIONS``) when that finds none feasible. Each candidate is
    screened on its states alone (``PlanModel.states``), with ``hold`` also on holding its
    valves closed for a segment after it, and with ``sets`` [(state (n_z,), p (n_p,))] at
    each of those too (an option then ends with the sets' end states); only those within the
    limits are integrated with their sensitivities."""
    k, p, seen = len(pm.names), pm.p_nominal, {}

    def breaks_limit(X, level, after=""):
        motion = pm.motion(X)
        if within(motion, lim, PLAN_PRESSURE_MARGIN, PLAN_STROKE_MARGIN):
            return False
        amount, text = violation(motion, lim, PLAN_PRESSURE_MARGIN, PLAN_STROKE_MARGIN,
                                 pm.model.actuator_names)
        if amount < closest[0]:
            closest[:] = [amount, f"{text}{after} at levels "
                          + ", ".join(f"{v:.3g}" for v in level) + " V"]
        return True

    def try_level(level):
        key = tuple(level)
        if key not in seen:
            seen[key] = None
            X = pm.states(xa, prev, level, rate, p)
            if X is None or breaks_limit(X, level):
                return None
            if hold:
                X = pm.states(X[:, -1], level, np.zeros_like(level), rate, p)
                if X is None or breaks_limit(X, level, " holding the valves closed after"):
                    return None
            ends = []
            for i, (x, p_set) in enumerate(sets or ()):
                X = pm.states(x, prev, level, rate, p_set)
                if X is None or breaks_limit(X, level, f" at parameter set {i + 1}"):
                    return None
                ends.append(X[:, -1].copy())
                if hold:          # then holding is an option of the next segment at every set
                    X = pm.states(ends[-1], level, np.zeros_like(level), rate, p_set)
                    if X is None or breaks_limit(X, level, " holding the valves closed "
                                                 f"after, at parameter set {i + 1}"):
                        return None
            out = pm.segment(xa, prev, level, rate, p)
            if out is None or breaks_limit(out[0], level):
                return None
            seen[key] = (criterion_value(F + out[1], k, criterion), level.copy(),
                         out[0][:, -1].copy(), F + out[1]) + ((ends,) if sets else ())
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
    if hold and not any(seen.values()):     # holding, which the previous segment checked
        try_level(np.zeros(len(per)))
    if grid and not any(seen.values()):
        if status is not None:
            status(f"no candidate of the coordinate search within the limits: trying "
                   f"up to {MAX_COMBINATIONS} combinations")
        for combo in itertools.islice(itertools.product(*per), MAX_COMBINATIONS):
            try_level(np.array(combo))
    return sorted((o for o in seen.values() if o is not None), key=lambda o: -o[0])


def plan_levels(pm: PlanModel, per: list[np.ndarray], n_segments: int, rate: float,
                criterion: str, lim: Mapping[str, object], sets: Sequence[np.ndarray] = (),
                rounds: int = ROUNDS, progress: Callable[[float], None] | None = None,
                hold_ahead: bool = False, max_backtracks: int = MAX_BACKTRACKS,
                status: Callable[[str], None] | None = None) -> np.ndarray:
    """The greedy sequential design: levels (n_segments, m) V. Each segment takes the
    candidate of largest criterion (``_segment_options``, at the nominal values) whose
    segment also keeps within the limits at every parameter vector of ``sets`` (n_p,),
    simulated alongside (and with ``hold_ahead``, from whose end the machine can also hold
    its valves closed for a segment within the limits: no drift into a stroke end the
    next segment cannot leave); where a segment has none it backtracks to the previous
    segment's next best. The sets and the hold are checked on states alone
    (``PlanModel.states``); with ``hold_ahead`` on every candidate of the coordinate search
    (``_segment_options``), so that it searches among robust levels only. status(text)
    names the segment being planned."""
    stack: list[list] = []      # per planned segment: [options, chosen index, set states]
    xa, prev = pm.initial(), np.zeros(len(per))
    F = _prior(pm) + pm.fisher(xa[:, None])          # the sample at t = 0 counts too
    backtracks = 0

    def robust(option, states):
        """The sets' states after ``option``'s segment, or None if one breaks a limit."""
        if len(option) > 4:              # screened with the option
            return option[4]
        out = []
        for x, p in zip(states, sets):
            X = pm.states(x, prev, option[1], rate, p)
            if X is None or not within(pm.motion(X), lim, PLAN_PRESSURE_MARGIN,
                                       PLAN_STROKE_MARGIN):
                return None
            out.append(X[:, -1].copy())
        return out

    gridded: set[int] = set()     # segments whose whole grid was tried (once: a dead end
    #                               is met again and again while backtracking)

    def options_of(xa, F, prev, states):
        depth = len(stack)
        if status is not None:
            status(f"segment {depth + 1} of {n_segments}"
                   + (f", {backtracks} backtracks" if backtracks else ""))
        options = _segment_options(pm, per, xa, F, prev, rate, criterion, lim, rounds,
                                   closest, status, grid=depth not in gridded,
                                   hold=hold_ahead and depth + 1 < n_segments,
                                   sets=list(zip(states, sets)) if hold_ahead and sets else None)
        if not options:
            gridded.add(depth)
        return options

    closest = [math.inf, ""]      # per segment: the infeasible candidate nearest the limits
    deepest = [0, ""]             # the furthest segment reached and its closest candidate
    stack.append([options_of(xa, F, prev, [xa[:pm.system.n_z]] * len(sets)), -1, None])
    while True:
        top = stack[-1]
        base = stack[-2][2] if len(stack) > 1 else [pm.initial()[:pm.system.n_z]] * len(sets)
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
        stack.append([options_of(xa, F, prev, top[2]), -1, None])
