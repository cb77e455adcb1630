"""The FMU of every circuit a model file can describe, run by FMPy against redyn.simulate.

Machines (tests/data): crane_circuit (4/3 valves with linear, polynomial and table edges,
a first-order spool, double-rod cylinders without dead volume, a formula fluid, both
chamber pressures given), fmu_crane_pump (a pump with relief valve, p_supply a state
starting at its pressure at rest; 4/3 valves with second- and first-order spools;
entrained air), fmu_crane_ls (load sensing, pressure-compensated valves written as
[valve] tables, a table fluid, rest from the static balance, initial_supply_pressure),
fmu_crane_counterbalance (a counterbalance valve, a servo valve with a second-order spool,
a moving start); and the built-ins test_fmu.py and test_fmu_cli.py do not run (the
excavator arm, the excavator, the wheel loader).

What is compared with what: co-simulation with the valve inputs sampled every 10 ms and
held against ``redyn.simulate`` of the same held inputs (both rtol 1e-8): positions
within 1e-6 m, pressures within 100 Pa. Model exchange (FMPy's CVode at rtol 1e-8) with
the inputs held every 1 ms, given to FMPy as a staircase whose jumps are input events
(fmu_compare.held_signals), against ``redyn.simulate`` of the same held inputs: positions
within 1e-7 m, pressures within 100 Pa. The derivatives and directional derivatives
against ``HydraulicSystem.rhs`` and its Jacobian.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_compare import (  # noqa: E402
    check_derivatives,
    errors,
    experiment_signals,
    held_signals,
    outputs_of,
)
from fmu_runtime import Instance, declared_range_violations, run_cs  # noqa: E402

import redyn  # noqa: E402
from redyn.errors import InputError  # noqa: E402
from redyn.export.fmu import build_fmu  # noqa: E402
from redyn.export.fmu.hold import held  # noqa: E402
from redyn.export.fmu.initial import margins_function  # noqa: E402
from redyn.native.cache import compiler  # noqa: E402
from redyn.plant.simulate import valve_inputs  # noqa: E402
from redyn.plant.system import HydraulicSystem  # noqa: E402

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")
DATA = Path(__file__).parent / "data"
CIRCUITS = ("crane_circuit", "fmu_crane_pump", "fmu_crane_ls", "fmu_crane_counterbalance")
BUILT_INS = ("excavator_arm", "excavator", "wheel_loader")
H_CS, H_ME, RTOL = 0.01, 0.001, 1e-8


def _unzip(build, folder):
    with zipfile.ZipFile(build.path) as zf:
        zf.extractall(folder)
    return folder


@pytest.fixture(scope="module")
def fmus(tmp_path_factory, shared_cache):
    """{name: (model, FmuBuild, extracted folder)}: FMI 2.0, both kinds, of each circuit;
    and "fmu_crane_pump@3", its FMI 3.0 FMU."""
    out = {}
    for name in CIRCUITS + ("fmu_crane_pump@3",):
        stem, version = (name.split("@")[0], 3) if "@" in name else (name, 2)
        model = redyn.load_model(DATA / f"{stem}.toml")
        folder = tmp_path_factory.mktemp(stem)
        b = build_fmu(model, folder / f"{stem}.fmu", version, "both")
        out[name] = (model, b, _unzip(b, folder / "unzipped"))
    return out


def _held_run(model, duration, h=H_CS, **kw):
    return redyn.simulate(model, inputs=held(model, h), rtol=RTOL, output_period=h,
                          duration=duration, **kw)


def _cs(path, model, duration, start=None, h=H_CS):
    return fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=duration,
                             output_interval=h, input=experiment_signals(model, h, duration),
                             start_values={"rtol": RTOL, **(start or {})},
                             output=outputs_of(model))


# ------------------------------------------------------------------------------ the files

@pytest.mark.parametrize("name", CIRCUITS + ("fmu_crane_pump@3",))
def test_every_circuit_exports_and_validates(fmus, name):
    model, b, _ = fmus[name]
    assert validate_fmu(str(b.path)) == []
    md = fmpy.read_model_description(str(b.path), validate=True)
    system = HydraulicSystem(model)
    variables = {v.name: v for v in md.modelVariables}
    tunable = [v.name for v in md.modelVariables
               if v.causality == "parameter" and v.variability == "tunable"]
    assert tunable == system.parameter_names + ["rtol"]
    assert all(v.description for v in md.modelVariables)
    assert [d.variable.name for d in md.derivatives] == [f"der(z.{s})"
                                                        for s in system.state_names()]
    exp = model.mechanism.experiment
    initial = [v.name for v in md.modelVariables if v.name.startswith("initial.")]
    q = [f"initial.q_{c}" for c in model.coordinate_names]
    rods = [f"initial.p_rod_{a}" for a in model.actuator_names]
    if exp.initial_pressures is not None:
        expect = q + [f"initial.qdot_{c}" for c in model.coordinate_names] + [
            f"initial.p_cap_{a}" for a in model.actuator_names] + rods
    else:
        expect = q + rods
    supply = "p_supply" in system.state_names()
    assert initial == expect + (["initial.p_supply"] if supply else [])
    assert ("p_supply" in variables) == supply
    if supply:
        assert variables["p_supply"].causality == "output"
    # Every start value is the model file's: the FMU's initial state is simulate's.
    inst = Instance(fmus[name][2], "cs")
    inst.initialize()
    z = inst.get([f"z.{s}" for s in system.state_names()])
    np.testing.assert_allclose(z, system.experiment_state(), rtol=1e-12, atol=1e-9)
    inst.free()


# --------------------------------------------------------------------- against simulate

@pytest.mark.parametrize("name", CIRCUITS + ("fmu_crane_pump@3",))
def test_co_simulation_agrees_with_simulate(fmus, name):
    model, b, _ = fmus[name]
    duration = 1.0
    ref = _held_run(model, duration)
    err = errors(_cs(b.path, model, duration), ref, model)
    print(f"{name}: co-simulation against redyn.simulate (held inputs): {err}")
    assert err["d"] < 1e-6 and err["p_cap"] < 100 and err["p_rod"] < 100, err
    assert err.get("p_supply", 0) < 100, err
    assert np.ptp(ref.d, axis=0).min() > 1e-3                      # both cylinders moved


@pytest.mark.parametrize("name", CIRCUITS)
def test_model_exchange_agrees_with_simulate(fmus, name):
    """FMPy's CVode at rtol 1e-8, the held inputs' jumps input events. Given the same
    inputs sampled as a continuous signal (experiment_signals), FMPy sets each new value
    inside a CVode step already past it, with no re-initialization: on fmu_crane_ls,
    whose load-sensing regulator turns a 1 ms input change into a jump of p_supply' of
    6e8 Pa/s, CVode gave up at t = 0.0231 s (error test failed at h = 6e-10 s)."""
    model, b, _ = fmus[name]
    duration = 0.5
    res = fmpy.simulate_fmu(str(b.path), fmi_type="ModelExchange", stop_time=duration,
                            output_interval=H_ME, relative_tolerance=RTOL, record_events=False,
                            input=held_signals(model, H_ME, duration),
                            output=outputs_of(model))
    err = errors(res, _held_run(model, duration, h=H_ME), model)
    print(f"{name}: model exchange against redyn.simulate (inputs held every 1 ms): {err}")
    assert err["d"] < 1e-7 and err["p_cap"] < 100 and err["p_rod"] < 100, err
    assert err.get("p_supply", 0) < 100, err


@pytest.mark.parametrize("name", CIRCUITS)
def test_derivatives_are_the_systems(fmus, name):
    """ME derivatives are HydraulicSystem.rhs and the directional derivatives its exact
    Jacobian (states and inputs), at random states with spools open and any supply
    pressure (fmu_compare.check_derivatives)."""
    model, _, unzipped = fmus[name]
    check_derivatives(model, Instance(unzipped, "me"))


# -------------------------------------------- tunable parameters and the initial state

CHANGES = {
    "crane_circuit": ({"lift.valve.PA.area": 9e-6, "fluid.density": 900.0},
                      {"initial.p_cap_lift": 7e6, "initial.qdot_theta1": 0.05}),
    "fmu_crane_pump": ({"supply.relief_setting": 9e6, "jib.valve.spool_bandwidth": 8.0,
                        "lift.valve.spool_damping": 0.4}, {"initial.p_rod_jib": 5e6}),
    "fmu_crane_ls": ({"supply.margin": 1.5e6, "lift.valve.gmax_cap": 3e-6},
                     {"initial.p_supply": 5e6, "initial.p_rod_lift": 2.5e6}),
    "fmu_crane_counterbalance": ({"lift.counterbalance.setting": 9e6,
                                  "jib.valve.rated_flow": 1.2e-4},
                                 {"initial.qdot_theta2": 0.0, "initial.p_cap_jib": 3.5e6}),
}


def _initial_state(model, p, start):
    """The state simulate starts from with the FMU's initial.* start values ``start``
    (by name), built by HydraulicSystem's own methods."""
    system, exp = HydraulicSystem(model), model.mechanism.experiment
    q = exp.initial_q
    if exp.initial_pressures is not None:
        qdot = np.zeros(model.n) if exp.initial_velocity is None else exp.initial_velocity.copy()
        p_cap, p_rod = (x.copy() for x in exp.initial_pressures)
        for j, c in enumerate(model.coordinate_names):
            qdot[j] = start.get(f"initial.qdot_{c}", qdot[j])
        for i, a in enumerate(model.actuator_names):
            p_cap[i] = start.get(f"initial.p_cap_{a}", p_cap[i])
            p_rod[i] = start.get(f"initial.p_rod_{a}", p_rod[i])
        z = system.state(q, qdot, p_cap, p_rod)
        if "p_supply" in system.state_names():
            z[-1] = system._supply(p).rest_pressure()
    else:
        p_rod = np.array([start.get(f"initial.p_rod_{a}", exp.initial_rod_pressure)
                          for a in model.actuator_names])
        z = system.equilibrium(q, p_rod, p)
    ps = start.get("initial.p_supply", exp.initial_supply_pressure)
    if ps is not None:
        z[-1] = ps
    return z


@pytest.mark.parametrize("name", CIRCUITS)
def test_tunable_parameters_and_initial_state_as_in_simulate(fmus, name):
    model, b, unzipped = fmus[name]
    change, start = CHANGES[name]
    duration = 1.0
    system = HydraulicSystem(model)
    p = system.parameter_vector(change)
    ref = _held_run(model, duration, parameters=change, z0=_initial_state(model, p, start))
    err = errors(_cs(b.path, model, duration, {**change, **start}), ref, model)
    moved = np.abs(ref.d - _held_run(model, duration).d).max()
    print(f"{name}, changed {sorted(change) + sorted(start)}: {err}; moved d by {moved:.3g} m")
    assert err["d"] < 1e-6 and err["p_cap"] < 100 and err["p_rod"] < 100, err
    assert moved > 1e-4
    # The supply's pressure at rest follows its parameters unless initial.p_supply is set.
    if "p_supply" in system.state_names():
        inst = Instance(unzipped, "cs")
        inst.initialize(change)
        want = model.mechanism.experiment.initial_supply_pressure      # the file's, else
        want = system._supply(p).rest_pressure() if want is None else want   # at rest
        assert inst.get(["initial.p_supply", "z.p_supply"]) == pytest.approx([want, want],
                                                                            rel=1e-12)
        inst.free()


def test_two_instances_side_by_side(fmus):
    """Interleaved instances of one FMU with different parameters and initial supply
    pressures run exactly as each alone."""
    model, _, unzipped = fmus["fmu_crane_pump"]
    steps, h = 100, H_CS
    names = [f"u_{a}" for a in model.actuator_names]
    inputs = valve_inputs(model, None)
    u = lambda t: {n: float(i.evaluate(np.array([t]))[0]) for n, i in zip(names, inputs)}  # noqa: E731
    outs = outputs_of(model)
    configs = [{}, {"supply.pump_flow": 2e-4, "initial.p_supply": 10e6}]
    solo = [run_cs(unzipped, u, h, steps, outs, start=c, rtol=RTOL) for c in configs]
    assert np.abs(solo[0] - solo[1]).max() > 1e-3
    pair = [Instance(unzipped, "cs", f"side{i}") for i in range(2)]
    rows = [[], []]
    for inst, c, r in zip(pair, configs, rows):
        inst.initialize({**c, "rtol": RTOL})
        r.append(inst.get(outs))
    for k in range(steps):
        for inst, r in zip(pair, rows):
            inst.set(u(k * h))
            inst.step(k * h, h)
            r.append(inst.get(outs))
    for i, inst in enumerate(pair):
        np.testing.assert_array_equal(np.array(rows[i]), solo[i])
        inst.free()


# ------------------------------------------------------------- what the FMU accepts

@pytest.mark.parametrize("name", CIRCUITS + ("fmu_crane_pump@3",))
def test_declared_ranges_are_what_the_fmu_accepts(fmus, name):
    """Every parameter at its declared min and max is accepted, the nearest double outside
    refused by name (the forging manipulator's in test_fmu.py)."""
    assert declared_range_violations(fmus[name][2]) == []


def test_open_bounds_are_declared_inside(fmus):
    md = fmpy.read_model_description(str(fmus["fmu_crane_ls"][1].path))
    v = {x.name: x for x in md.modelVariables}
    assert float(v["lift.valve.deadband"].max) < 1.0 and float(v["lift.valve.deadband"].min) == 0
    assert float(v["fluid.bulk_modulus"].min) > 0 if "fluid.bulk_modulus" in v else True
    assert 0 < float(v["rtol"].min) <= 1e-13 and float(v["rtol"].max) < 1.0
    md = fmpy.read_model_description(str(fmus["crane_circuit"][1].path))
    v = {x.name: x for x in md.modelVariables}
    assert float(v["lift.valve.discharge_coefficient"].max) == 1.0
    assert -1 < float(v["lift.valve.PA.overlap"].min) and float(v["lift.valve.PA.overlap"].max) < 1
    # A zero dead volume is admissible where the file has one (the chamber never empties).
    assert float(v["lift.dead_volume_cap"].min) == 0.0


@pytest.mark.parametrize("name", CIRCUITS)
def test_rules_between_parameters_are_redyns(fmus, name):
    """The FMU's compiled margins accept a parameter vector exactly when
    HydraulicSystem.parameter_vector does (hydraulics.rules), on random perturbations."""
    model = fmus[name][0]
    system = HydraulicSystem(model)
    margins = margins_function(system, "m")
    from redyn.export.fmu.initial import margins as rules

    strict = np.array([r.strict for r in rules(system)] or [True])
    nominal = dict(system.nominal)
    rng = np.random.default_rng(11)
    agreed = refused = 0
    pressures = [k for k in nominal if k.endswith(("pressure", "_dp", "setting", "margin",
                                                   "friction")) and nominal[k] > 0]
    for _ in range(60):
        values = dict(nominal)
        for k in rng.choice(pressures, size=min(3, len(pressures)), replace=False):
            values[k] = nominal[k] * float(rng.choice([0.01, 0.3, 1.5, 20.0]))
        m = margins(np.array([values[k] for k in system.parameter_names])).full().ravel()
        fmu_ok = bool(np.all(np.where(strict, m > 0, m >= 0)))
        try:
            system.parameter_vector(values)
            ok = True
        except InputError:
            ok = False
        assert fmu_ok == ok, (values, m)
        agreed += 1
        refused += not ok
    assert agreed == 60 and 0 < refused < 60


def test_rules_are_refused_at_initialization_with_their_words(fmus):
    for name, start, words in [
            ("fmu_crane_ls", {"supply.max_pressure": 2.1e6},
             "supply.max_pressure must exceed tank_pressure + supply.margin"),
            ("crane_circuit", {"lift.static_friction": 100.0},
             "lift.static_friction must be at least lift.coulomb_friction"),
            ("fmu_crane_pump", {"initial.p_supply": 30e6}, "initial.p_supply = 30 MPa")]:
        inst = Instance(fmus[name][2], "cs")
        with pytest.raises(FMICallException):
            inst.initialize(start)
        assert words in inst.messages[-1][1], inst.messages[-1]
        inst.free()


# ------------------------------------------------------------------ a step that fails

@pytest.mark.parametrize("name", ["fmu_crane_pump", "fmu_crane_pump@3"])
def test_a_failed_step_is_discarded_with_its_reason(fmus, name):
    """Mid-run, a supply line of no volume (the least the FMU accepts) makes redyn's BDF
    give up: doStep returns
    fmi*Discard, the logger says why, the state (and the outputs) stay at the last
    successful time, as redyn.simulate keeps its partial result; the run continues once
    the parameter is restored."""
    model, _, unzipped = fmus[name]
    inst = Instance(unzipped, "cs")
    inst.initialize({"rtol": RTOL})
    names = [f"u_{a}" for a in model.actuator_names]
    inputs = valve_inputs(model, None)
    outs = outputs_of(model)
    for k in range(30):
        inst.set({n: float(i.evaluate(np.array([k * H_CS]))[0]) for n, i in zip(names, inputs)})
        inst.step(k * H_CS, H_CS)
    before = inst.get(outs)
    nominal = {"supply.line_volume": inst.get(["supply.line_volume"])[0]}
    inst.set({"supply.line_volume": 5e-324})
    with pytest.raises(FMICallException) as exc:
        inst.step(30 * H_CS, H_CS)
    assert exc.value.status == 2                                   # fmi2Discard / fmi3Discard
    status, text = inst.messages[-1]
    assert status == "discard" and "redyn's BDF failed" in text and "t = 0.3 s" in text, text
    np.testing.assert_array_equal(inst.get(outs), before)
    if not inst.three:
        assert inst.fmu.getRealStatus(2) == pytest.approx(30 * H_CS)    # fmi2LastSuccessfulTime
    ref = _held_run(model, 30 * H_CS)
    assert np.abs(before[0] - ref.d[-1, 0]) < 1e-6
    inst.set(nominal)
    inst.step(30 * H_CS, H_CS)
    assert np.all(np.isfinite(inst.get(outs)))
    inst.free()


# ---------------------------------------------------- the built-ins not run elsewhere

@pytest.mark.parametrize("name", BUILT_INS)
def test_built_in_machines_export_and_co_simulate(name, tmp_path, shared_cache):
    """At the FMU's default tolerance with 1 ms steps (the BDF carried across them) within
    1 µm and 1 kPa of the converged held-input run (issue 27)."""
    model = redyn.load_model(name)
    b = build_fmu(model, tmp_path / f"{name}.fmu", 2, "cs")
    assert validate_fmu(str(b.path)) == []
    duration, h = 0.5, 1e-3
    res = fmpy.simulate_fmu(str(b.path), fmi_type="CoSimulation", stop_time=duration,
                            output_interval=h, input=experiment_signals(model, h, duration),
                            output=outputs_of(model))
    err = errors(res, redyn.simulate(model, inputs=held(model, h), rtol=1e-10,
                                     output_period=h, duration=duration), model)
    print(f"{name}: co-simulation at the default rtol against the converged run: {err}")
    assert err["d"] < 1e-6 and err["p_cap"] < 1e3 and err["p_rod"] < 1e3, err
    assert np.ptp(res[f"d_{model.actuator_names[0]}"]) > 1e-4          # it moved


def test_a_file_without_experiment_starts_at_rest_at_its_reference(tmp_path, shared_cache):
    """No [experiment]: at rest at the reference configuration by the one rule of
    plant.initial_state (the back pressure 2 MPa, the holding side from the balance), the
    supply at rest."""
    text = (DATA / "fmu_crane_pump.toml").read_text()
    path = tmp_path / "no_experiment.toml"
    path.write_text(text[:text.index("[experiment]")])
    model = redyn.load_model(path)
    b = build_fmu(model, tmp_path / "no_experiment.fmu", 2, "cs")
    system = HydraulicSystem(model)
    inst = Instance(_unzip(b, tmp_path / "unzipped"), "cs")
    inst.initialize()
    z = inst.get([f"z.{s}" for s in system.state_names()])
    inst.free()
    from redyn.plant.initial_state import initial_state

    want = initial_state(system, q=model.mechanism.q_reference).z
    np.testing.assert_allclose(z, want, rtol=1e-12, atol=1e-9)
