"""Designed experiments refuse what they cannot do before any work and say why (issues 22,
23): sizes and the seed checked first, a voltage inside the deadband, the limit that binds
when no plan exists; they start from files with ``initial_pressures``, from a rest state
inside the limits on every machine (the excavator's arm cavitated at the file's start),
describe the circuit they used, write commands that work when pasted, and print no
solver warning."""

from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np
import pytest
from commands import run_cli, run_command

import redyn
from redyn.errors import InputError
from redyn.hydraulics import SpoolDynamics
from redyn.identification.design import PLAN_PRESSURE_MARGIN, design_experiment
from redyn.identification.design_context import plan_start
from redyn.identification.design_limits import DesignLimits, resolve_limits
from redyn.identification.design_output import design_paths
from redyn.identification.parameters import default_parameters
from redyn.identification.plan import PlanModel
from redyn.plant.system import SystemOptions

DATA = Path(__file__).parent / "data"


def _plan_model(model, samples=10):
    return PlanModel(model, default_parameters(model), options=None, parameters=None,
                     noise=None, use_pressures=True, sample_period=0.01, samples=samples,
                     rtol=1e-5)


def test_sizes_and_the_seed_are_refused_before_anything_is_built(tmp_path):
    for kwargs, message in [({"duration": 1e6}, "1e\\+08 samples"),
                            ({"duration": 1000.0}, "2000 segments"),
                            ({"sample_period": 1e-9}, "samples"),
                            ({"levels": 10000}, "levels"),
                            ({"sets": 10**6}, "sets"),
                            ({"seed": -1}, "seed")]:
        with pytest.raises(InputError, match=message):
            design_experiment("no-such-model.toml", **kwargs)     # never loaded
    for argv, option in [(["--duration", "1e6"], "--duration"),
                         (["--sample-period", "1e-9"], "--sample-period"),
                         (["--levels", "10000"], "--levels"),
                         (["--seed", "-1"], "--seed")]:
        r = run_cli("design-experiment", *argv, "--out", "o", cwd=tmp_path)
        assert r.returncode == 2 and option in r.stderr and "Traceback" not in r.stderr, \
            r.stderr


def test_a_voltage_inside_the_deadband_is_refused(forging, shared_cache):
    with pytest.raises(InputError, match=r"1e-09 V \(--voltage\) lies inside the deadband"):
        design_experiment(forging, 1.0, limits=DesignLimits(voltage=1e-9), sets=0)


def test_a_failed_segment_prints_no_solver_warning(forging, shared_cache, capfd):
    pm = _plan_model(forging)
    p = pm.p_nominal.copy()
    p[pm.system.parameter_names.index("bulk_modulus")] = np.nan      # a NaN right-hand side
    assert pm.segment(pm.initial(), np.zeros(2), np.array([10.0, 0.0]), 10.0, p) is None
    assert pm.n_failed == 1
    out, err = capfd.readouterr()
    assert "NaN detected" not in out + err and "CasADi" not in out + err


def test_initial_pressures_start_at_rest_with_their_rod_pressures(shared_cache):
    crane = redyn.load_model(DATA / "crane_circuit.toml")     # "has no [experiment]" before
    pm = _plan_model(crane)
    np.testing.assert_allclose(pm.pr0, [2e6, 4e6])
    p_cap, p_rod = pm.rest_pressures()
    np.testing.assert_allclose(p_rod, [2e6, 4e6])
    # the cap side from the static balance, as HydraulicSystem.equilibrium finds it
    z = pm.system.equilibrium(crane.mechanism.experiment.initial_q, p_rod, pm.p_nominal)
    names = pm.system.state_names()
    np.testing.assert_allclose([z[names.index(f"p_cap_{a}")] for a in crane.actuator_names],
                               p_cap, rtol=1e-9)


def test_the_excavator_starts_inside_the_limits_and_finds_a_plan(shared_cache):
    """At the file's start (rod sides at 3 MPa) the arm's cap held at 0.18 MPa, below the
    0.2 MPa floor: no plan beyond segment 1. Now the plan starts as every command does
    (plant/initial_state.py: the pulling arm's cap at the back pressure, the rod side from
    the balance), inside the limits, and a plan exists."""
    ex = redyn.load_model("excavator")
    pm = _plan_model(ex)
    lim = resolve_limits(ex, DesignLimits(), pm, None)
    p_cap, p_rod = pm.rest_pressures()
    assert min(p_cap.min(), p_rod.min()) >= lim["pressure_floor"] + PLAN_PRESSURE_MARGIN
    A = np.array([[a.hydraulics.area_cap, a.hydraulics.area_rod]
                  for a in ex.mechanism.actuators.values()])
    names = pm.system.state_names()
    z = pm.system.equilibrium(ex.mechanism.experiment.initial_q, 3e6, pm.p_nominal)
    file_cap, file_rod = ([z[names.index(f"{c}_{a}")] for a in ex.actuator_names]
                          for c in ("p_cap", "p_rod"))
    assert min(file_cap) < lim["pressure_floor"]               # the file's own start
    np.testing.assert_allclose(A[:, 0] * p_cap - A[:, 1] * p_rod,      # the same load held
                               A[:, 0] * np.array(file_cap) - A[:, 1] * np.array(file_rod),
                               rtol=1e-9)
    assert "static balance" in plan_start(pm, pm, lim, PLAN_PRESSURE_MARGIN)
    design = design_experiment(ex, 1.0, sets=1)
    assert design.limits_ok and np.isfinite(design.criterion_value)


def test_a_start_below_the_floor_is_raised_to_a_back_pressure(shared_cache):
    """A pressure floor above the start's lower chambers: each lower chamber starts at a
    back pressure above the floor, the other from the balance (the load held the same)."""
    ex = redyn.load_model("excavator")
    pm = _plan_model(ex)
    lim = resolve_limits(ex, DesignLimits(pressure_floor=4e6), pm, None)
    before = pm.rest_pressures()
    assert min(before[0].min(), before[1].min()) < 4e6
    text = plan_start(pm, pm, lim, PLAN_PRESSURE_MARGIN)
    p_cap, p_rod = pm.rest_pressures()
    assert "back pressure" in text and min(p_cap.min(), p_rod.min()) >= 4.02e6
    A = np.array([[a.hydraulics.area_cap, a.hydraulics.area_rod]
                  for a in ex.mechanism.actuators.values()])
    np.testing.assert_allclose(A[:, 0] * p_cap - A[:, 1] * p_rod,
                               A[:, 0] * before[0] - A[:, 1] * before[1], rtol=1e-9)


def test_the_binding_limit_is_named_with_its_amount(forging, shared_cache):
    with pytest.raises(InputError, match=r"at segment 1 the candidate closest to the limits "
                       r"still breaks one: .* \((pressure floor|pressure ceiling|stroke "
                       r"margin)\) at levels"):
        # a band of 8 mm in the middle of every stroke: the machine's start lies outside
        strokes = [a.stroke for a in forging.mechanism.actuators.values()]
        design_experiment(forging, 1.0, sets=0,
                          limits=DesignLimits(stroke_margin=min(strokes) / 2 - 0.004))


def test_design_md_commands_work_pasted_and_name_the_circuit(tmp_path, shared_cache):
    crane = DATA / "crane_circuit.toml"
    out = tmp_path / "d"
    assert run_command(["design-experiment", str(crane), "--duration", "1", "--sets", "0",
                        "--out", str(out)]) == 0
    text = (out / "design.md").read_text()
    assert "ideal valve (the paper's)" not in text
    assert "lift: 4/3 valve" in text and "jib: 4/3 valve, first-order spool 20 Hz" in text
    synth = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("redyn synth")]
    argv = shlex.split(synth[0])[1:]
    assert argv[1] == str(crane)                     # the file, not the model's name
    argv[argv.index("--out") + 1] = str(tmp_path / "run.csv")
    assert run_command(argv) == 0
    m = redyn.read_measurement(tmp_path / "run.csv")
    assert m.t[-1] == pytest.approx(1.0)
    assert all(p.is_file() for p in design_paths(out))


def test_an_underactuated_plan_against_simulate_and_finite_differences(boom, shared_cache):
    """The luffing boom (one cylinder, a hanging load) in joint coordinates: the planned
    motion is simulate's, and the sensitivities of the measured channels (d, p_cap,
    p_rod) agree with central differences of simulate (parameters moved by ±0.1 %)."""
    pm = PlanModel(boom, default_parameters(boom), options=None, parameters=None,
                   noise=None, use_pressures=True, sample_period=0.01, samples=40, rtol=1e-9)
    assert pm.joint
    X, _ = pm.segment(pm.initial(), np.zeros(1), np.array([3.0]), 1 / 0.1, pm.p_nominal)
    u = {"lift": "ramp(0, 0.1, 0, 3)"}
    ref = redyn.simulate(boom, u, 0.4, rtol=1e-10, output_period=0.01)
    d, pc, pr = pm.motion(X)
    np.testing.assert_allclose(d[:, 0], ref.d[1:, 0], atol=1e-7)
    np.testing.assert_allclose(pc[:, 0], ref.p_cap[1:, 0], rtol=1e-5, atol=50.0)
    assert np.ptp(d) > 1e-3                                   # the boom moved
    J = pm.jacobian(X) / np.repeat(pm._weights, 40)[:, None]  # unweighted, channel-major
    for k, name in enumerate(pm.names):
        h = 1e-3 * pm.scales[k]
        runs = [redyn.simulate(boom, u, 0.4, rtol=1e-10, output_period=0.01,
                               parameters={name: pm.scales[k] + s * h}) for s in (1, -1)]
        y = [np.concatenate([r.d[1:, 0], r.p_cap[1:, 0], r.p_rod[1:, 0]]) for r in runs]
        fd = (y[0] - y[1]) / (2 * h) * pm.scales[k]
        scale = np.repeat([pm.noise[c] for c in pm.channels], 40)
        err = np.abs(J[:, k] - fd) / scale                    # in units of the noise
        assert err.max() < 2e-3 * np.abs(fd / scale).max() + 1e-6, (name, err.max())


def test_design_on_the_luffing_boom_writes_its_plan(boom, tmp_path, shared_cache):
    design = design_experiment(boom, 1.0, sets=1)
    assert design.limits_ok and np.isfinite(design.criterion_value)
    assert design.d.shape == (101, 1) and np.ptp(design.d) > 1e-3


class _Coasting:
    """A stand-in PlanModel with momentum: per segment the speed changes by 0.1 × level
    and the position by the new speed; the information grows with the speed upwards.
    Holding (level 0) keeps coasting, so a greedy plan reaches the band's end too fast to
    stop: the excavator arm's dead end at segment 31 of 32, in miniature."""

    names, n_nuisance, p_nominal = ["x"], 0, np.zeros(1)

    class model:
        actuator_names = ["a"]

    class system:
        n_z = 2

    def initial(self):
        return np.array([0.5, 0.0])                           # position, speed

    def states(self, x, prev, level, rate, p):                # the screen, no information
        return self.segment(x, prev, level, rate, p)[0]

    def segment(self, xa, prev, level, rate, p):
        v = xa[1] + 0.1 * level[0]
        d = xa[0] + v * np.linspace(0.25, 1.0, 4)
        X = np.vstack([d, np.full(4, v)])
        return X, np.array([[100.0 * max(v, 0.0) + 1e-3]])       # moving up informs

    def fisher(self, X):
        return np.zeros((1, 1))

    def motion(self, X):
        return X[:1].T, np.full((X.shape[1], 1), 1e6), np.full((X.shape[1], 1), 1e6)


def test_planning_again_never_ending_where_holding_breaks_a_limit():
    from redyn.identification.design import plan_levels

    lim = {"stroke_bands": np.array([[0.0, 1.6]]), "pressure_floor": 0.0,
           "pressure_ceiling": 1e7}
    per = [np.array([0.0, 1.0, -0.3])]                        # it brakes slowly
    with pytest.raises(InputError, match="breaks one: a length .* above"):
        plan_levels(_Coasting(), per, 12, 10.0, "D", lim, max_backtracks=20)
    levels = plan_levels(_Coasting(), per, 12, 10.0, "D", lim, hold_ahead=True)
    x, v = 0.5, 0.0
    for level in levels[:, 0]:                                # the plan, replayed
        v += 0.1 * level
        x += v
        assert 0.01 <= x <= 1.59 + 1e-12
    assert np.any(levels != 0)


def test_the_ramps_follow_the_model_files_spools(shared_cache):
    """Level changes ramp over one period of the spool modelled: the options' spool, else
    the slowest of the file's valve spools (tests/data/palletizer.toml: 15 Hz; the design
    said 8 Hz, the rig's, of a machine that has its own), else 8 Hz."""
    pal = redyn.load_model(DATA / "palletizer.toml")
    assert resolve_limits(pal, DesignLimits(), _plan_model(pal), None)["bandwidth"] == 15.0
    ten = SystemOptions(spool=SpoolDynamics(2 * np.pi * 10.0, 0.7))
    assert resolve_limits(pal, DesignLimits(), _plan_model(pal), ten)["bandwidth"] == \
        pytest.approx(10.0)
    assert resolve_limits(pal, DesignLimits(bandwidth=5.0), _plan_model(pal),
                          None)["bandwidth"] == 5.0
    fm = redyn.load_model("forging_manipulator")
    assert resolve_limits(fm, DesignLimits(), _plan_model(fm), None)["bandwidth"] == 8.0
