"""The designer's work (issue 26 point 5): candidates screened on their states alone, the
planner's size refused before anything is compiled, and the stage named while it works."""

from __future__ import annotations

import numpy as np
import pytest
from commands import run_cli

import redyn
from redyn.errors import InputError
from redyn.identification.design import PLAN_RTOL, design_experiment
from redyn.identification.design_size import MAX_PLAN_WORK, plan_work
from redyn.identification.parameters import default_parameters
from redyn.identification.plan import PlanModel
from redyn.plant.compile import Plant


@pytest.fixture(scope="module")
def slewing():
    return redyn.load_model("slewing_excavator")


def test_the_state_screen_is_the_sensitivity_integrations_state(forging, shared_cache):
    """``states`` (no sensitivities) and ``segment`` integrate the same equations: their
    states agree to the integration tolerance, at every sample, through a ramp."""
    pm = PlanModel(forging, default_parameters(forging), options=None, parameters=None,
                   noise=None, use_pressures=True, sample_period=0.01, samples=20,
                   rtol=1e-8)
    xa, level = pm.initial(), np.array([6.0, -5.0])
    X, _ = pm.segment(xa, np.zeros(2), level, 10.0, pm.p_nominal)
    Xs = pm.states(xa, np.zeros(2), level, 10.0, pm.p_nominal)
    nz = pm.system.n_z
    assert Xs.shape == (nz, 20)
    assert np.max(np.abs(Xs - X[:nz])) < 1e-5 * max(1.0, np.max(np.abs(X[:nz])))
    assert np.ptp(X[:nz], axis=1).max() > 1e-2                 # it did move
    assert pm.n_screened == 1 and pm.n_integrations == 1


def test_the_planner_screens_and_names_its_stage(forging, shared_cache):
    stages = []
    design = design_experiment(forging, 1.0, 0.01, sets=1, status=stages.append)
    assert design.limits_ok
    # every candidate and set is screened; only those within the limits get sensitivities
    assert design.n_screened >= design.n_integrations - 3 > 0
    assert stages[0].startswith("compiling")
    assert "planning segment 1 of 2" in stages and "planning segment 2 of 2" in stages
    assert stages[-1] == "checking the plan at parameter set 2 of 2"


def test_a_design_too_large_to_plan_is_refused_before_compiling(slewing, monkeypatch,
                                                                 tmp_path):
    def never(*args, **kwargs):
        raise AssertionError("compiled before the size check")
    monkeypatch.setattr(Plant, "sensitivities", never)
    with pytest.raises(InputError, match=r"too large to plan: 400 segments × 56 candidates.*"
                       r"464 sensitivity states.*--levels.*--param"):
        design_experiment(slewing, 200.0, 0.01)
    r = run_cli("design-experiment", "slewing_excavator", "--duration", "200", "--out", "o",
                cwd=tmp_path)
    assert r.returncode == 2 and "too large to plan" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not list(tmp_path.glob("o/*"))


def test_the_defaults_are_within_the_work_limit():
    """The slewing excavator's defaults (32 segments, 4 cylinders, 3 levels, 16 states,
    20 parameters + 8 initial unknowns) plan; four times as long a record does not."""
    assert plan_work(32, 4, 3, 16, 28) == 32 * 2 * 28 * 16 * 29 < MAX_PLAN_WORK
    assert plan_work(4 * 32 + 32, 4, 3, 16, 28) > MAX_PLAN_WORK
    assert PLAN_RTOL == 1e-5


class _Wall:
    """A stand-in PlanModel whose first segment may do anything and whose second breaks
    the stroke limit whatever the levels: a dead end met on every backtrack."""

    names, n_nuisance, p_nominal = ["x"], 0, np.zeros(1)

    class model:
        actuator_names = ["a", "b", "c"]

    class system:
        n_z = 2

    def __init__(self):
        self.n_screened = 0

    def initial(self):
        return np.array([0.5, 0.0])                     # position, segments done

    def states(self, x, prev, level, rate, p):
        self.n_screened += 1
        d = 0.5 if x[1] < 1 else 5.0                    # the band ends at 1.6
        return np.array([[d, d], [x[1] + 1, x[1] + 1]])

    def segment(self, xa, prev, level, rate, p):
        return self.states(xa, prev, level, rate, p), np.array([[1.0 + level @ level]])

    def fisher(self, X):
        return np.zeros((1, 1))

    def motion(self, X):
        m = len(self.model.actuator_names)
        d = np.repeat(X[:1].T, m, axis=1)
        return d, np.full_like(d, 1e6), np.full_like(d, 1e6)


def test_a_dead_end_tries_the_whole_grid_once_not_on_every_backtrack():
    """The old planner integrated up to MAX_COMBINATIONS candidates every time it came
    back to a dead segment (20 backtracks × 2000 sensitivity integrations on the slewing
    excavator); now once per segment and pass."""
    from redyn.identification.design import plan_levels

    lim = {"stroke_bands": np.array([[0.0, 1.6]] * 3), "pressure_floor": 0.0,
           "pressure_ceiling": 1e7}
    per = [np.linspace(-1.0, 1.0, 5)] * 3               # a grid of 125
    pm = _Wall()
    with pytest.raises(InputError, match="beyond segment 1 of 2"):
        plan_levels(pm, per, 2, 10.0, "D", lim, max_backtracks=20)
    # the first segment's search and grid-free revisits, and one whole grid of 125
    assert 125 < pm.n_screened < 2 * 125 + 21 * 30, pm.n_screened
