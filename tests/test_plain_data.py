"""Plain, consistent data (issue 9, point 4): results are arrays and metadata (picklable,
small, holding nothing of the simulator), options hash by value, a run's tolerances are
never silently ignored, one default per concept (tolerance, sensors) and one singularity
criterion for the Model's errors and the simulation's warnings."""

from __future__ import annotations

import gc
import inspect
import pickle
import weakref
from dataclasses import dataclass, fields

import numpy as np
import pytest
from scipy.optimize import brentq

import redyn
from redyn import InputError, SimulationError, SingularConfigurationError
from redyn.cli.app import build_parser
from redyn.hydraulics import ProportionalValve43, SpoolDynamics
from redyn.identification.sensors import (
    FILTER_POSITION_NOISE,
    FILTER_QUANTIZATION,
    RIG_POSITION_NOISE,
    RIG_PRESSURE_NOISE,
    RIG_QUANTIZATION,
)
from redyn.mechanics.singularity import NEAR_TOGGLE, SINGULAR, lever_ratio
from redyn.plant.inputs import ExpressionInput
from redyn.plant.simulate import DEFAULT_RTOL, simulate, valve_inputs
from redyn.plant.simulator import Simulator
from redyn.plant.system import HydraulicSystem, SystemOptions

END_STOP = {"lift": "10*step(t-4)", "horizontal": "-10*step(t-0.2)"}


def simulator(model, inputs=None, rtol=DEFAULT_RTOL, method=None, max_steps=200000):
    ins = (valve_inputs(model, None) if inputs is None else
           [ExpressionInput.parse(inputs[a]) for a in model.actuator_names])
    return Simulator(HydraulicSystem(model), ins, rtol, None, max_steps=max_steps,
                     method=method)


def _array_bytes(result) -> int:
    return sum(getattr(result, f.name).nbytes for f in fields(result)
               if isinstance(getattr(result, f.name), np.ndarray))


def _assert_same(a, b):
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), f.name
        else:
            assert x == y, f.name


# ------------------------------------------------------------------ results are plain data
def test_a_result_pickles_small_and_holds_nothing_of_the_simulator(forging):
    sim = simulator(forging)
    r = simulate(forging, duration=3.0, simulator=sim)
    blob = pickle.dumps(r)
    _assert_same(pickle.loads(blob), r)
    assert len(blob) < _array_bytes(r) + 10_000        # the arrays and a little metadata
    alive = weakref.ref(sim)
    del sim
    gc.collect()
    assert alive() is None                              # the result did not keep it
    assert r.d.shape == (301, 2) and r.warnings == ()   # and still reads


def test_a_failed_run_pickles_with_its_partial_series(forging):
    """max_steps tiny: the valve step kills the integrator; its partial result is data."""
    with pytest.raises(SimulationError) as info:
        simulate(forging, duration=2.0, simulator=simulator(forging, END_STOP, max_steps=10))
    r = info.value.result
    assert r.status == "failed" and len(r.t) > 1 and r.d.shape == (len(r.t), 2)
    back = pickle.loads(pickle.dumps(r))
    _assert_same(back, r)
    assert back.message == str(info.value)
    assert len(pickle.dumps(r)) < _array_bytes(r) + 10_000


def test_series_beyond_reach_end_a_run_as_failed(forging, monkeypatch):
    """States whose series are not finite (here, as if the lift cylinder had left the
    workspace from 0.05 s on) cut the run there: SimulationError with the finite part."""
    sim = simulator(forging)
    real = sim.step

    def leaves_the_workspace(x0s, p, t0, grid, notes=None, **kw):
        X = real(x0s, p, t0, grid, notes, **kw)
        X[4:, 0] = 1.0           # from t = 0.05 s, d_lift = 1.0 m < 1.127 m: unreachable
        return X
    monkeypatch.setattr(sim, "step", leaves_the_workspace)
    with pytest.raises(SimulationError, match=r"not finite from t = 0.05 s") as info:
        simulate(forging, duration=0.1, simulator=sim)
    r = info.value.result
    assert r.status == "failed" and r.t[-1] == pytest.approx(0.04) and info.value.t == r.t[-1]
    assert np.isfinite(r.q).all()


# ------------------------------------------------------------------- options hash by value
def _valve():
    return ProportionalValve43.linear(0.1, 0.7, 870.0, 1.0e-5, 1.0e-5, overlap=0.05)


def test_system_options_are_hashable_and_equal_by_value():
    a = SystemOptions(spool=SpoolDynamics(50.0, 0.7), valve_overrides={"lift": _valve()})
    b = SystemOptions(spool=SpoolDynamics(50.0, 0.7), valve_overrides=[("lift", _valve())])
    assert a == b and hash(a) == hash(b)
    assert {a: "compiled"}[b] == "compiled"
    assert a.valve_overrides == (("lift", _valve()),) and a.valve_override("lift") == _valve()
    assert a.valve_override("horizontal") is None
    assert SystemOptions() == SystemOptions(dp_laminar=100000) != a
    assert len({SystemOptions(), SystemOptions(cavitation_pressure=0), a, b}) == 2
    two = {"lift": _valve(), "horizontal": _valve()}
    assert SystemOptions(valve_overrides=two) == SystemOptions(
        valve_overrides=dict(reversed(list(two.items()))))          # order does not matter


def test_system_options_refuse_what_cannot_be_hashed():
    @dataclass
    class MutableValve:                         # eq without frozen: unhashable
        gain: float = 1.0
    with pytest.raises(InputError, match="valve override of 'lift' must be hashable"):
        SystemOptions(valve_overrides={"lift": MutableValve()})
    with pytest.raises(InputError, match="each cylinder once"):
        SystemOptions(valve_overrides=[("lift", _valve()), ("lift", _valve())])
    with pytest.raises(InputError, match="dp_laminar must be a number"):
        SystemOptions(dp_laminar="1e5")


# --------------------------------------------------- tolerances with a reused Simulator
@pytest.mark.parametrize("method", ["bdf", "cvodes"])
def test_tolerances_given_with_a_simulator_apply_to_that_run(forging, method):
    """rtol (and atol) passed with a Simulator are this run's: the run equals, bit for bit,
    one on a Simulator built with them; the Simulator keeps its own for the next run."""
    sim = simulator(forging, method=method)
    kw = dict(duration=2.0, simulator=sim)
    own = simulate(forging, **kw)
    tight = simulate(forging, rtol=1e-9, **kw)
    assert (own.stats["rtol"], own.stats["atol"]) == (DEFAULT_RTOL, DEFAULT_RTOL)
    assert (tight.stats["rtol"], tight.stats["atol"]) == (1e-9, 1e-9)
    assert not np.array_equal(tight.z, own.z)
    ref = simulate(forging, duration=2.0, simulator=simulator(forging, rtol=1e-9, method=method))
    np.testing.assert_array_equal(tight.z, ref.z)
    np.testing.assert_array_equal(simulate(forging, **kw).z, own.z)
    tight_atol = simulate(forging, atol=1e-10, **kw)
    assert (tight_atol.stats["rtol"], tight_atol.stats["atol"]) == (DEFAULT_RTOL, 1e-10)
    assert not np.array_equal(tight_atol.z, own.z)


def test_what_belongs_to_the_simulator_is_refused(forging):
    sim = simulator(forging)
    for kw in (dict(inputs={"lift": "0"}), dict(coordinates="joint"),
               dict(options=SystemOptions()), dict(method="cvodes")):
        with pytest.raises(InputError, match="belong to the Simulator"):
            simulate(forging, duration=0.1, simulator=sim, **kw)
    for kw, what in ((dict(rtol=0.0), "rtol"), (dict(rtol=1.0), "rtol"),
                     (dict(atol=-1e-6), "atol"), (dict(rtol="1e-6"), "rtol")):
        with pytest.raises(InputError, match=what):
            simulate(forging, duration=0.1, simulator=sim, **kw)


def test_one_default_tolerance(forging):
    assert simulate(forging, duration=0.1).stats["rtol"] == DEFAULT_RTOL
    for f in (redyn.identify, redyn.validate):
        assert inspect.signature(f).parameters["rtol"].default == DEFAULT_RTOL
    assert build_parser().parse_args(["simulate"]).rtol == DEFAULT_RTOL


# --------------------------------------------------------------------- names and defaults
def test_identify_names_the_fit_and_the_overrides_apart():
    with pytest.raises(InputError, match="names to fit go in fit"):
        redyn.identify("forging_manipulator", "unused.csv", parameters=["lift.leakage"])
    with pytest.raises(InputError, match="values to hold go in parameters"):
        redyn.identify("forging_manipulator", "unused.csv", fit={"lift.leakage": 1e-13})


def test_one_set_of_sensor_defaults():
    """The rig records with its sensors (synthesize, `redyn synth`); the estimators'
    defaults are their prior for an unknown sensor, named apart."""
    synth = inspect.signature(redyn.synthesize).parameters
    assert (synth["position_noise"].default, synth["quantization"].default,
            synth["pressure_noise"].default) == (RIG_POSITION_NOISE, RIG_QUANTIZATION,
                                                 RIG_PRESSURE_NOISE)
    args = build_parser().parse_args(["synth", "--out", "x.csv"])
    assert (args.position_noise, args.quantization, args.pressure_noise) == (
        RIG_POSITION_NOISE, RIG_QUANTIZATION, RIG_PRESSURE_NOISE)
    for f in (redyn.kalman_filter, redyn.rts_smoother):
        p = inspect.signature(f).parameters
        assert (p["position_noise"].default, p["quantization"].default) == (
            FILTER_POSITION_NOISE, FILTER_QUANTIZATION)


# --------------------------------------------------------- one singularity criterion
def test_one_singularity_criterion(forging):
    """The Model raises where the lever ratio (mechanics/singularity.py) falls below
    SINGULAR, a run warns below NEAR_TOGGLE of the reference's: one measure, and the
    warning comes long before the error."""
    J_ref = forging.kinematics(forging.mechanism.q_reference)[1]
    ratio_ref = lever_ratio(J_ref, J_ref)
    assert SINGULAR < 1e-3 * NEAR_TOGGLE * ratio_ref
    t1 = brentq(lambda t: forging.kinematics([t, np.radians(-60)])[1][0, 0],   # lift || GK
                np.radians(-70), np.radians(-30), xtol=1e-15)
    for dt, raises in ((0.0, True), (1e-4, False)):
        q = np.array([t1 + dt, np.radians(-60)])
        d, J, _ = forging.kinematics(q)
        s = lever_ratio(J, J_ref)
        assert (s < SINGULAR) == raises and s < NEAR_TOGGLE * ratio_ref
        if raises:
            with pytest.raises(SingularConfigurationError):
                forging.from_actuator(d, [0.0, 0.0])
        else:
            np.testing.assert_allclose(forging.from_actuator(d, [0.0, 0.0])[0], q, atol=1e-8)
