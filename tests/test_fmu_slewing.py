"""The FMU of a slewing machine (issue 26): the built-in slewing_excavator, whose first
actuator "swing" is a hydraulic motor through a gear (port reliefs, holding brake), its d
the slew angle [rad], run by FMPy against redyn.simulate.

What is compared with what: co-simulation with the valve inputs sampled every 10 ms and
held against ``redyn.simulate`` of the same held inputs (both rtol 1e-10): angles and
lengths within 1e-7 rad / 1e-7 m; model exchange (FMPy's CVode, rtol 1e-8) with the
inputs held every 1 ms (FMPy's repeated times; its default linear interpolation would
move the valve's closing by half a step: 2.5e-4 rad, 0.9 MPa in the relief's transient)
against ``simulate`` of the same held inputs, within 1e-7 and 1 kPa; changed swing-motor
parameters and initial rod pressures as ``simulate(parameters=, z0=)``. FMI 3.0 of this
machine: tests/test_matrix_fmu.py and the brake's model exchange here, with
REDYN_MATRIX=full.
"""

from __future__ import annotations

import ctypes
import os
import re
import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy.validation import validate_fmu  # noqa: E402
from fmu_compare import (  # noqa: E402
    check_derivatives,
    errors,
    experiment_signals,
    held_signals,
    outputs_of,
)
from fmu_runtime import Instance, declared_range_violations  # noqa: E402

import redyn  # noqa: E402
from redyn.export.fmu import build_fmu  # noqa: E402
from redyn.export.fmu.hold import held  # noqa: E402
from redyn.native.cache import compiler  # noqa: E402
from redyn.plant.initial_state import initial_state  # noqa: E402
from redyn.plant.system import HydraulicSystem  # noqa: E402

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")
NAME, H_CS, H_ME, RTOL, DURATION = "slewing_excavator", 0.01, 0.001, 1e-10, 0.8
#: Swing out and brake (the valve closes at 0.5 s: the brake and the reliefs stop it),
#: boom up, arm in, bucket curl: every drive moves within DURATION.
INPUTS = {"swing": "8*(1 - step(t - 0.5))", "boom": "6", "arm": "5", "bucket": "-4"}
#: The swing brake's state fixed at 0 (released or sliding; plant/brake_events.switched):
#: set by the master, the FMU does not switch it, as simulate with it given.
SLIDING = {"swing.brake_locked": 0.0}


@pytest.fixture(scope="module")
def slew(tmp_path_factory, shared_cache):
    """(model, FmuBuild, extracted folder): FMI 2.0, both kinds."""
    model = redyn.load_model(NAME)
    folder = tmp_path_factory.mktemp("slew")
    b = build_fmu(model, folder / f"{NAME}.fmu", 2, "both")
    with zipfile.ZipFile(b.path) as zf:
        zf.extractall(folder / "unzipped")
    return model, b, folder / "unzipped"


def _held_run(model, h, parameters=None, **kw):
    return redyn.simulate(model, inputs=held(model, h, INPUTS), rtol=RTOL, output_period=h,
                          duration=DURATION, parameters={**SLIDING, **(parameters or {})},
                          **kw)


def _cs(path, model, start=None):
    return fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=DURATION,
                             output_interval=H_CS,
                             input=experiment_signals(model, H_CS, DURATION, INPUTS),
                             start_values={"rtol": RTOL, **SLIDING, **(start or {})},
                             output=outputs_of(model))


def test_validates_with_the_swing_drives_units(slew):
    model, b, unzipped = slew
    assert validate_fmu(str(b.path)) == []
    md = fmpy.read_model_description(str(b.path), validate=True)
    v = {x.name: x for x in md.modelVariables}
    system = HydraulicSystem(model)
    tunable = [x.name for x in md.modelVariables
               if x.causality == "parameter" and x.variability == "tunable"]
    assert tunable == system.parameter_names + ["rtol"]
    # the 3-D inertial fields (mechanics/inertial_spatial.py) tunable, with units and texts
    spatial = ["links.boom.com_z", "links.carriage.inertia_xy", "boom.rod.inertia_axial",
               "payload.com_z"]
    assert set(spatial) <= set(tunable)
    assert v["links.boom.com_z"].unit == "m"
    assert v["links.carriage.inertia_xy"].unit == v["links.boom.inertia"].unit is not None
    assert "tensor entry xy" in v["links.carriage.inertia_xy"].description
    assert all(x.description for x in md.modelVariables)
    # the brake's state: a discrete output the FMU switches; FMI 2.0 model exchange's
    # event indicators for it
    brake = v["swing.brake_state"]
    assert (brake.causality, brake.variability, brake.initial) == ("output", "discrete",
                                                                   "calculated")
    assert md.numberOfEventIndicators == 3
    assert "stays fixed" in v["swing.brake_locked"].description
    units = {"d_swing": "rad", "ddot_swing": "rad/s", "p_cap_swing": "Pa", "p_rod_swing": "Pa",
             "d_boom": "m", "ddot_boom": "m/s", "q_psi": "rad", "z.d_swing": "rad",
             "z.ddot_swing": "rad/s", "der(z.ddot_swing)": "rad/s2", "z.d_boom": "m",
             "swing.coulomb_friction": "N.m", "swing.viscous_friction": "N.m.s/rad",
             "swing.brake_torque": "N.m", "swing.displacement": "m3/rev",
             "swing.relief_setting": "Pa", "boom.coulomb_friction": "N",
             "boom.viscous_friction": "N.s/m"}
    assert {k: v[k].unit for k in units} == units
    assert "port A" in v["p_cap_swing"].description
    assert "swing drive" in v["swing.coulomb_friction"].description
    # m3/rev: the base unit m3/rad with the factor 1/(2 pi)
    unit = next(u for u in md.unitDefinitions if u.name == "m3/rev")
    assert (unit.baseUnit.m, unit.baseUnit.rad) == (3, -1)
    assert float(unit.baseUnit.factor) == pytest.approx(1 / (2 * np.pi), rel=1e-15)


def test_initial_rest_is_simulates_and_the_swing_holds_nothing(slew):
    """The FMU's initial state is redyn.simulate's (plant.initial_state: the static
    balance, the arm pulling); the swing's ports both at the back pressure: gravity is
    along the slew axis, no holding torque."""
    model, _, unzipped = slew
    system = HydraulicSystem(model)
    inst = Instance(unzipped, "cs")
    inst.initialize()
    names = system.state_names()
    z = np.array(inst.get([f"z.{s}" for s in names]))
    inst.free()
    rest = initial_state(system)
    assert rest.rule == "balance" and rest.pulling == ("arm",)
    np.testing.assert_allclose(z, rest.z, rtol=1e-12, atol=1e-9)
    back = model.mechanism.experiment.initial_rod_pressure
    assert z[names.index("p_cap_swing")] == pytest.approx(back, rel=1e-12)
    assert z[names.index("p_rod_swing")] == pytest.approx(back, rel=1e-12)
    assert z[names.index("d_swing")] == model.mechanism.experiment.initial_q[0]
    # at rest: every acceleration zero (the boom, arm, bucket held by their cap pressures)
    zdot = system.rhs(0, z, np.zeros(model.n_act), system.parameter_vector()).full().ravel()
    assert np.abs(zdot[1::4][:model.n_act]).max() < 1e-9


def test_derivatives_are_the_systems(slew):
    """ME derivatives and directional derivatives: HydraulicSystem.rhs and its exact
    Jacobian, the swing's brake (a function of the command) included: spools open at
    random commands of ±6 V, the slew turning at random velocities (the brake's state set,
    as the nominal parameters have it: else the FMU engages it at rest)."""
    model, _, unzipped = slew
    inst = Instance(unzipped, "me")
    inst.set(SLIDING)
    check_derivatives(model, inst, samples=3)


def test_declared_ranges_are_what_the_fmu_accepts(slew):
    assert declared_range_violations(slew[2]) == []


def test_co_simulation_agrees_with_simulate(slew):
    model, b, _ = slew
    ref = _held_run(model, H_CS)
    err = errors(_cs(b.path, model), ref, model)
    print(f"{NAME}: co-simulation against redyn.simulate (held inputs): {err}")
    assert err["d"] < 1e-7 and err["q"] < 1e-7, err
    assert err["p_cap"] < 100 and err["p_rod"] < 100, err
    i = model.actuator_names.index("swing")
    assert np.ptp(ref.d[:, i]) > 0.05                  # the carriage turned (rad)
    assert np.ptp(ref.d, axis=0).min() > 1e-3


def _brake_log():
    """(logger for fmpy.simulate_fmu, the list of (t, state) of the FMU's brake switches
    it collects from the category logEvents)."""
    found = []

    def logger(*args):     # FMI 2.0: (component, instance, status, category, message);
        message = args[-1]  # FMI 3.0: (environment, status, category, message)
        text = message.decode() if isinstance(message, bytes) else str(message)
        m = re.match(r"swing brake (\w+) at t = (\S+) s", text)
        if m:
            found.append((float(m.group(2)), m.group(1)))
    return logger, found


def _cycle_cs(b, model, h, inputs, start=None):
    """Co-simulation of ``inputs`` (signals) at rtol 1e-10, with the brake's state and
    the switches the FMU logged."""
    logger, found = _brake_log()
    res = fmpy.simulate_fmu(str(b.path), fmi_type="CoSimulation", stop_time=inputs["time"][-1],
                            output_interval=h, input=inputs,
                            start_values={"rtol": RTOL, **(start or {})},
                            output=outputs_of(model) + ["swing.brake_state"],
                            debug_logging=True, logger=logger)
    return res, found


def test_the_files_whole_cycle_switches_the_brake_in_co_simulation(slew):
    """The model file's 14 s trench-and-swing cycle (swing 90 deg out and back), inputs
    held every 10 ms: the FMU switches the brake by simulate's rule (redyn_brake.c), so
    it is simulate's run with the brake switching: the same five switches (engaged at
    rest, released, engaged after each swing), each located to 1e-7 s by both, so their
    times within 2e-7 s (measured 7.6e-8 s); the brake's state per sample the same (but
    at the four samples where the swing's command changes); the
    slew angle within 1e-7 rad of simulate at rtol 1e-10 (measured 7.5e-10 rad: the two
    BDFs, restarted at each switch). Before, the FMU kept the brake released: 0.41 mrad."""
    model, b, _ = slew
    duration = model.mechanism.experiment.duration
    ref = redyn.simulate(model, inputs=held(model, H_CS), rtol=RTOL, output_period=H_CS,
                         duration=duration)
    inputs = experiment_signals(model, H_CS, duration)
    res, found = _cycle_cs(b, model, H_CS, inputs)
    err = errors(res, ref, model)
    events = [(t, state) for t, state, _ in ref.brake["events"]]
    print(f"{NAME}, the file's cycle with the brake switching: {err}; simulate's switches "
          f"{events}, the FMU's {found}")
    assert [s for _, s in found] == [s for _, s in events] == [
        "engaged", "released", "engaged", "released", "engaged"]
    np.testing.assert_allclose([t for t, _ in found], [t for t, _ in events], rtol=0,
                               atol=2e-7)
    # the state per sample, but where the swing's command changes: at that communication
    # point the FMU still holds the step's input (it switches within the next step),
    # simulate's sample has the new one
    change = np.r_[False, np.diff(inputs["u_swing"]) != 0]
    assert change.sum() == 4
    np.testing.assert_array_equal(res["swing.brake_state"][~change], ref.brake["state"][~change])
    assert err["d"] < 1e-7 and err["q"] < 1e-7 and err["p_cap"] < 1e3, err
    assert np.ptp(ref.d[:, model.actuator_names.index("swing")]) > 1.5     # ~90 deg


def _cycle_me(path, model):
    """The file's cycle through FMPy's CVode (rtol 1e-8), the inputs held every 1 ms:
    (the slew's errors against simulate with the brake switching, simulate's switches,
    the FMU's, the run)."""
    duration = model.mechanism.experiment.duration
    logger, found = _brake_log()
    res = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=duration,
                            output_interval=H_ME, relative_tolerance=1e-8, solver="CVode",
                            record_events=False, debug_logging=True, logger=logger,
                            input=held_signals(model, H_ME, duration),
                            output=outputs_of(model) + ["swing.brake_state"])
    ref = redyn.simulate(model, inputs=held(model, H_ME), rtol=RTOL, output_period=H_ME,
                         duration=duration)
    events = [(t, state) for t, state, _ in ref.brake["events"]]
    return errors(res, ref, model), events, found, res


def _check_cycle_me(err, events, found, res):
    assert [s for _, s in found] == [s for _, s in events] and len(found) == 5
    np.testing.assert_allclose([t for t, _ in found], [t for t, _ in events], rtol=0,
                               atol=1e-6)
    assert err["d"] < 1e-7 and err["q"] < 1e-7 and err["p_cap"] < 1e3, err
    assert np.all(res["swing.brake_state"][res["time"] > events[-1][0] + H_ME] == 1)


def test_the_files_whole_cycle_switches_the_brake_in_model_exchange(slew):
    """The same cycle through FMPy's CVode (rtol 1e-8), the inputs held every 1 ms: the
    FMU's event indicators (x_r - |x_v|, omega_e - |slew speed|, the holding torques'
    margins) and its discrete update switch the brake as simulate does. CVode locates a
    crossing to its own tolerance, simulate to 1e-7 s: the switch times within 1e-6 s
    (measured 3e-7 s), the slew angle within 1e-7 rad (measured 2.4e-8 rad: CVode's
    rtol 1e-8 on the swing's motion)."""
    model, b, _ = slew
    err, events, found, res = _cycle_me(b.path, model)
    print(f"{NAME}, the file's cycle in model exchange: {err}; simulate's switches {events}, "
          f"the FMU's {found}")
    _check_cycle_me(err, events, found, res)


@pytest.fixture(scope="module")
def slew3(tmp_path_factory, shared_cache):
    """(model, FmuBuild): FMI 3.0, model exchange."""
    model = redyn.load_model(NAME)
    return model, build_fmu(model, tmp_path_factory.mktemp("slew3") / f"{NAME}.fmu", 3, "me")


#: FMI 3.0 builds a second FMU of this machine (tests/matrix_cases.py, the CI budget).
FMI3 = pytest.mark.skipif(os.environ.get("REDYN_MATRIX") != "full",
                          reason="FMI 3 of the slewing machine: REDYN_MATRIX=full")


@FMI3
def test_fmi3_declares_the_brakes_event_indicators(slew3):
    """FMI 3.0 model exchange: the three indicators as Float64 local variables referred
    to by <EventIndicator> in <ModelStructure>; FMPy validates the model description.
    Before, FMI 3.0 declared none (and kept the brake fixed)."""
    import xml.etree.ElementTree as ET

    _, b = slew3
    assert validate_fmu(str(b.path)) == []
    with zipfile.ZipFile(b.path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    names = {v.get("valueReference"): v for v in root.find("ModelVariables")}
    refs = [e.get("valueReference") for e in root.find("ModelStructure").iter("EventIndicator")]
    assert [names[r].get("name") for r in refs] == [f"swing.brake_indicator_{k}"
                                                    for k in (1, 2, 3)]
    assert all(names[r].tag == "Float64" and names[r].get("causality") == "local"
               and names[r].get("initial") == "calculated" for r in refs)
    assert fmpy.read_model_description(str(b.path)).numberOfEventIndicators == 3
    # the variables are fmi3GetEventIndicators; at rest engaged: x_r - 0, T_b - |λ*|, 1
    # (λ*, the torque holding the swing at rest about its vertical axis, ~0)
    folder = b.path.parent / "unzipped"
    with zipfile.ZipFile(b.path) as zf:
        zf.extractall(folder)
    inst = Instance(folder, "me")
    try:
        inst.initialize()
        e = np.zeros(3)
        inst.fmu.getEventIndicators(e.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 3)
        got = inst.get([f"swing.brake_indicator_{k}" for k in (1, 2, 3)])
        p = inst.get(["swing.brake_release", "swing.brake_torque"])
        assert inst.get(["swing.brake_state"])[0] == 1
    finally:
        inst.free()
    np.testing.assert_array_equal(got, e)
    assert e[0] == p[0] and 0 < e[1] <= p[1] and e[2] == 1, (e, p)
    np.testing.assert_allclose(e[1], p[1], rtol=1e-6)


@FMI3
def test_fmi3_model_exchange_switches_the_brake_in_the_files_cycle(slew3):
    """The FMI 2.0 model-exchange check in FMI 3.0 (fmi3GetEventIndicators,
    fmi3UpdateDiscreteStates): the same five switches within 1e-6 s, the slew within
    1e-7 rad. Before, FMI 3.0 model exchange kept the brake released (no switch)."""
    model, b = slew3
    err, events, found, res = _cycle_me(b.path, model)
    print(f"{NAME}, FMI 3.0, the file's cycle in model exchange: {err}; simulate's switches "
          f"{events}, the FMU's {found}")
    _check_cycle_me(err, events, found, res)


def test_a_held_swing_stays_locked_under_front_motion(slew):
    """The swing valve closed, boom, arm and bucket moving (their inertial and
    centrifugal coupling loading the carriage): the FMU engages the brake at rest and
    keeps it engaged; the slew angle does not move at all, as in simulate."""
    model, b, _ = slew
    front = {"swing": "0", "boom": "6", "arm": "5", "bucket": "-4"}
    res, found = _cycle_cs(b, model, H_CS, experiment_signals(model, H_CS, DURATION, front))
    ref = redyn.simulate(model, inputs=held(model, H_CS, front), rtol=RTOL,
                         output_period=H_CS, duration=DURATION)
    i = model.actuator_names.index("swing")
    assert found == [(0.0, "engaged")] and np.all(res["swing.brake_state"] == 1)
    assert np.all(res[f"d_{model.actuator_names[i]}"] == model.mechanism.experiment.initial_q[0])
    assert np.ptp(res["d_boom"]) > 1e-2                                    # the front moved
    err = errors(res, ref, model)
    assert err["d"] < 1e-7 and err["p_cap"] < 100, err


def test_model_exchange_agrees_with_simulate(slew):
    model, b, _ = slew
    res = fmpy.simulate_fmu(str(b.path), fmi_type="ModelExchange", stop_time=DURATION,
                            output_interval=H_ME, relative_tolerance=1e-8, record_events=False,
                            solver="CVode", input=held_signals(model, H_ME, DURATION, INPUTS),
                            start_values=SLIDING, output=outputs_of(model))
    err = errors(res, _held_run(model, H_ME), model)
    print(f"{NAME}: model exchange (CVode) against redyn.simulate (held every 1 ms): {err}")
    assert err["d"] < 1e-7 and err["q"] < 1e-7 and err["p_cap"] < 1e3, err


def test_swing_parameters_change_the_run_as_in_simulate(slew):
    model, b, _ = slew
    change = {"swing.displacement": 100e-6, "swing.brake_torque": 60e3,
              "swing.relief_setting": 18e6, "swing.viscous_friction": 2e4}
    start = {"initial.p_rod_swing": 5e6}
    system = HydraulicSystem(model)
    p = system.parameter_vector(change)
    rods = [start.get(f"initial.p_rod_{a}", model.mechanism.experiment.initial_rod_pressure)
            for a in model.actuator_names]
    z0 = initial_state(system, p, back_pressure=np.array(rods)).z
    ref = _held_run(model, H_CS, parameters=change, z0=z0)
    err = errors(_cs(b.path, model, {**change, **start}), ref, model)
    i = model.actuator_names.index("swing")
    moved = np.abs(ref.d[:, i] - _held_run(model, H_CS).d[:, i]).max()
    print(f"{NAME}, changed {sorted(change) + sorted(start)}: {err}; moved the slew by "
          f"{moved:.3g} rad")
    assert err["d"] < 1e-7 and err["q"] < 1e-7 and err["p_cap"] < 100, err
    assert moved > 1e-3


def test_the_brake_state_is_a_tunable_parameter(slew):
    """The FMU does not switch the swing brake (plant/brake_events.py; docs/fmu.md): its
    state swing.brake_locked is a tunable parameter; set to 1 the swing stays locked while
    commanded, as ``simulate`` with the same state fixed (the motor's pressures building up
    against the lock)."""
    model, b, _ = slew
    locked = {"swing.brake_locked": 1.0}
    ref = _held_run(model, H_CS, parameters=locked)
    err = errors(_cs(b.path, model, locked), ref, model)
    i = model.actuator_names.index("swing")
    assert np.all(ref.d[:, i] == ref.d[0, i]) and np.ptp(ref.p_cap[:, i]) > 1e6
    assert err["d"] < 1e-7 and err["q"] < 1e-7 and err["p_cap"] < 1e3, err


def test_swing_line_volumes_must_be_positive_by_name():
    """A swing motor's line volume of zero is refused as such (was: "the cylinder comes
    within 0 mm of its retracted end"), and declared > 0 in the FMU."""
    from redyn.errors import InputError
    from redyn.export.fmu.variables import rule

    model = redyn.load_model(NAME)
    system = HydraulicSystem(model)
    for side in ("cap", "rod"):
        name = f"swing.dead_volume_{side}"
        assert rule(name, model) == "positive"
        with pytest.raises(InputError, match=f"'{name}' is zero.*swing drive 'swing'"):
            system.parameter_vector({name: 0.0})
