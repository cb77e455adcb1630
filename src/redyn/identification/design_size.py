"""The sizes a designed experiment may have, checked before anything is built or compiled.

A design plans ``duration / segment`` segments; for each it screens the candidate levels
of a coordinate search (``rounds`` sweeps over the cylinders, per cylinder 0 V and
``levels`` openings each way) on their states and integrates those within the limits with
their sensitivities: n_z (1 + n_w) numbers for n_z states and n_w unknowns (the fitted
parameters, per cylinder an initial offset and rod pressure). The planner's work is
bounded by segments × candidates × that size; a design beyond ``MAX_PLAN_WORK`` (about
ten minutes on two shared cores) is refused before it starts, naming the options that
reduce it (docs/limits.md).
"""

from __future__ import annotations

import math

import numpy as np

from redyn.errors import InputError
from redyn.identification.design_limits import DesignLimits
from redyn.identification.excitation import whole_samples
from redyn.identification.seeds import check_seed

CRITERIA = ("D", "E", "A")

#: Sizes a design may have: segments of the plan, samples of the record, valve openings
#: per direction, parameter sets, level combinations tried when the coordinate search
#: finds none within the limits.
MAX_SEGMENTS = 400
MAX_SAMPLES = 200_000
MAX_LEVELS = 10
MAX_SETS = 50
MAX_COMBINATIONS = 2000

#: Coordinate-search sweeps per segment.
ROUNDS = 2

#: Most planner work: segments × candidates per segment × n_z (1 + n_w) (the sensitivity
#: system integrated per candidate). The slewing excavator at its defaults (32 segments,
#: 4 cylinders × 7 candidates, 16 × 29) is 8.3e5.
MAX_PLAN_WORK = 4.0e6


def check_arguments(duration, sample_period, segment, criterion, levels, sets,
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
    check_seed(seed)
    for name, v, lo, hi in (("levels (--levels)", levels, 1, MAX_LEVELS),
                            ("sets (--sets)", sets, 0, MAX_SETS)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise InputError(f"{name} must be a whole number in [{lo}, {hi}], got {v!r}")
    if isinstance(perturbation, bool) or not isinstance(perturbation, (int, float)) or not (
            0 <= perturbation < 1):
        raise InputError(f"the perturbation must lie in [0, 1), got {perturbation!r}")
    if not isinstance(limits, DesignLimits):
        raise InputError(f"limits must be a redyn.DesignLimits, got {limits!r}")
    return int(n_seg)


def plan_work(n_segments: int, n_cylinders: int, levels: int, n_z: int, n_w: int) -> float:
    """The planner's work bound: segments × candidates per segment (``ROUNDS`` sweeps of
    2 levels + 1 per cylinder) × the sensitivity system's size n_z (1 + n_w)."""
    return float(n_segments * ROUNDS * n_cylinders * (2 * levels + 1) * n_z * (1 + n_w))


def check_work(n_segments: int, n_cylinders: int, levels: int):
    """A check ``(n_z, n_w) -> None`` for ``PlanModel(limit=...)``: InputError before
    anything is compiled when ``plan_work`` exceeds ``MAX_PLAN_WORK``, naming the work
    and the options that reduce it."""
    def check(n_z: int, n_w: int) -> None:
        work = plan_work(n_segments, n_cylinders, levels, n_z, n_w)
        if work > MAX_PLAN_WORK:
            raise InputError(
                f"the design is too large to plan: {n_segments} segments × "
                f"{ROUNDS * n_cylinders * (2 * levels + 1)} candidates per segment "
                f"({n_cylinders} cylinders, --levels {levels}) × {n_z * (1 + n_w)} "
                f"sensitivity states ({n_z} states, {n_w} unknowns: the parameters, per "
                f"cylinder an initial offset and rod pressure) is {work:.3g}, above the limit "
                f"{MAX_PLAN_WORK:.3g} (about ten minutes); shorten it (--duration, longer "
                "--segment), use fewer --levels or fit fewer parameters (--param)")
    return check
