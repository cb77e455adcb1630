"""The FMU export (redyn.export.fmu, ``redyn export fmu``) run by FMPy: FMI 2.0 and 3.0,
co-simulation and model exchange, against ``redyn.simulate``.

What is compared with what, on the paper's experiment (forging manipulator, 12 s):

* co-simulation: FMPy's ``simulate_fmu`` with the valve inputs given as signals sampled
  every h = 10 ms, which the FMU holds over each communication step, against
  ``redyn.simulate`` driven by the same held inputs (``redyn.export.fmu.hold.held``), both
  at rtol 1e-8: positions within 1e-6 m, pressures within 100 Pa at every point. Against
  the continuous inputs the held run differs by O(h) (2e-5 m at 10 ms), which is why.
* model exchange: FMPy's own solver (CVode, rtol 1e-8, the FMU's nominals) with an output
  interval of 1 ms, against ``redyn.simulate`` of the experiment with its continuous
  inputs (rtol 1e-8): positions within 1e-5 m. (FMPy sets the inputs at output points,
  so its run sees them held over 1 ms: the difference is 2.6e-6 m, mostly that hold.)

Skipped without FMPy (the ``test`` extra) or a C compiler.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import sys
import threading
import zipfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_compare import Shifted, errors, experiment_signals, outputs_of  # noqa: E402
from fmu_runtime import Instance, declared_range_violations, run_cs  # noqa: E402

import redyn  # noqa: E402
from redyn.export.fmu import build_fmu  # noqa: E402
from redyn.errors import InputError  # noqa: E402
from redyn.export.fmu.csource import (  # noqa: E402
    C_DIR, CORE_HEADERS, CORE_SOURCES, LAYER_HEADERS, LAYER_SOURCES)
from redyn.export.fmu.hold import HeldInput, held, staircase  # noqa: E402
from redyn.native.cache import compiler  # noqa: E402
from redyn.plant.simulate import valve_inputs  # noqa: E402
from redyn.plant.system import HydraulicSystem  # noqa: E402

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")
H_CS, H_ME, RTOL = 0.01, 0.001, 1e-8
VERSIONS = (2, 3)
TESTS = Path(__file__).parent


@pytest.fixture(scope="module")
def built(forging, tmp_path_factory, shared_cache):
    """{version: (FmuBuild, extracted folder)} of the forging manipulator, both kinds."""
    out = {}
    for version in VERSIONS:
        folder = tmp_path_factory.mktemp(f"fmi{version}")
        b = build_fmu(forging, folder / "forging.fmu", version, "both")
        with zipfile.ZipFile(b.path) as zf:
            zf.extractall(folder / "unzipped")
        out[version] = (b, folder / "unzipped")
    return out


@pytest.fixture(scope="module")
def references(forging, shared_cache):
    """redyn.simulate of the experiment: with inputs held every H_CS, and continuous."""
    return {"held": redyn.simulate(forging, inputs=held(forging, H_CS), rtol=RTOL,
                                   output_period=H_CS),
            "continuous": redyn.simulate(forging, rtol=RTOL, output_period=H_ME)}


# --------------------------------------------------------------------------- the files

@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_validates_the_fmu(built, forging, version):
    b, _ = built[version]
    assert validate_fmu(str(b.path)) == []
    md = fmpy.read_model_description(str(b.path), validate=True)
    assert md.fmiVersion.startswith(str(version))
    assert md.coSimulation is not None and md.modelExchange is not None
    assert fmpy.platform in fmpy.supported_platforms(str(b.path))
    names = {v.name: v for v in md.modelVariables}
    system = HydraulicSystem(forging)
    for a in forging.actuator_names:
        u = names[f"u_{a}"]
        assert (u.causality, u.variability, u.unit, float(u.start)) == ("input", "continuous", "V", 0.0)
        for k, unit in (("d", "m"), ("ddot", "m/s"), ("p_cap", "Pa"), ("p_rod", "Pa")):
            assert (names[f"{k}_{a}"].causality, names[f"{k}_{a}"].unit) == ("output", unit)
        assert names[f"initial.p_rod_{a}"].variability == "fixed"
    for c in forging.coordinate_names:
        assert names[f"q_{c}"].unit == "rad" and names[f"q_{c}"].displayUnit == "deg"
        assert names[f"initial.q_{c}"].variability == "fixed"
    tunable = [v.name for v in md.modelVariables
               if v.causality == "parameter" and v.variability == "tunable"]
    assert tunable == system.parameter_names + ["rtol"]
    assert names["lift.leakage"].unit == "m3/(s.Pa)" and names["lift.leakage"].description
    assert all(v.description for v in md.modelVariables)
    assert [d.variable.name for d in md.derivatives] == [
        f"der(z.{s})" for s in system.state_names()]
    xml = zipfile.ZipFile(b.path).read("modelDescription.xml").decode()
    flag = "providesDirectionalDerivatives" if version == 3 else "providesDirectionalDerivative"
    assert f'{flag}="true"' in xml
    files = zipfile.ZipFile(b.path).namelist()
    assert f"binaries/{b.platform}/{md.coSimulation.modelIdentifier}.so" in files
    for name in (f"sources/fmi{version}.c", "sources/redyn_fmu.c", "sources/redyn_fmu_model.c",
                 f"sources/redyn_{forging.name}.c", f"sources/fmi{version}Functions.h"):
        assert name in files
    assert ("sources/buildDescription.xml" in files) == (version == 3)
    # FMI 2.0 lists the sources in modelDescription.xml, 3.0 in buildDescription.xml.
    sources = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert sources[0] == f"fmi{version}.c" and all(f"sources/{s}" in files for s in sources)
    # Every C file of the FMU is compiled (and listed), the static ones are every file of c/
    # this version uses, and each file of c/ is used by a version.
    shipped = {n.removeprefix("sources/") for n in files if n.startswith("sources/")}
    assert {n for n in shipped if n.endswith(".c")} == set(sources)
    assert static_c_files(version) <= shipped
    assert static_c_files(2) | static_c_files(3) == {p.name for p in C_DIR.iterdir()}


def static_c_files(version: int) -> set[str]:
    """The files of export/fmu/c/ that an FMI ``version`` FMU ships."""
    return {*CORE_HEADERS, *CORE_SOURCES, *LAYER_HEADERS[version], *LAYER_SOURCES[version]}


# --------------------------------------------------------------------- against simulate

@pytest.mark.parametrize("version", VERSIONS)
def test_co_simulation_agrees_with_simulate(built, forging, references, version):
    """FMPy runs the 12 s experiment (inputs as signals every 10 ms, held over each step by
    the FMU) and matches redyn.simulate with the same held inputs."""
    b, _ = built[version]
    exp = forging.mechanism.experiment
    res = fmpy.simulate_fmu(str(b.path), fmi_type="CoSimulation", stop_time=exp.duration,
                            output_interval=H_CS, input=experiment_signals(forging, H_CS,
                                                                           exp.duration),
                            start_values={"rtol": RTOL}, output=outputs_of(forging))
    err = errors(res, references["held"], forging)
    print(f"FMI {version} co-simulation against redyn.simulate (held inputs): {err}")
    assert err["d"] < 1e-6 and err["p_cap"] < 100 and err["p_rod"] < 100
    assert np.ptp(res[f"d_{forging.actuator_names[0]}"]) > 0.05          # it moved
    # The held inputs matter: against the continuous ones the run differs by O(h).
    cont = references["continuous"]
    d = res[f"d_{forging.actuator_names[0]}"]
    assert np.abs(d - cont.d[::10, 0]).max() > 10 * err["d"]


@pytest.mark.parametrize("version", VERSIONS)
def test_model_exchange_agrees_with_simulate(built, forging, references, version):
    """FMPy's CVode integrates the FMU's states and derivatives (output interval 1 ms)."""
    b, _ = built[version]
    exp = forging.mechanism.experiment
    res = fmpy.simulate_fmu(str(b.path), fmi_type="ModelExchange", stop_time=exp.duration,
                            output_interval=H_ME, relative_tolerance=RTOL, record_events=False,
                            input=experiment_signals(forging, H_ME, exp.duration),
                            output=outputs_of(forging))
    err = errors(res, references["continuous"], forging)
    print(f"FMI {version} model exchange against redyn.simulate (continuous inputs): {err}")
    assert err["d"] < 1e-5


def test_staircase_is_the_held_inputs_with_each_jump_repeated(forging):
    """staircase() against HeldInput.evaluate: the table read as a zero-order hold (the
    last row at or before t) is the held input inside every step; a time repeats exactly
    where the held value jumps, first the value before it, then the value after."""
    excavator, h = redyn.load_model("excavator"), 1e-3
    for model, duration in ((excavator, 3.002), (forging, 0.05)):
        t, u = staircase(model, h, duration)
        mid = (np.arange(round(duration / h) + 1) + 0.5) * h        # the last: after it
        expect = np.column_stack([i.evaluate(mid) for i in held(model, h).values()])
        np.testing.assert_array_equal(u[np.searchsorted(t, mid, side="right") - 1], expect)
        repeated = np.flatnonzero(np.diff(t) == 0)
        jumps = np.flatnonzero(np.any(np.diff(expect, axis=0) != 0, axis=1)) + 1
        np.testing.assert_array_equal(t[repeated], jumps * h)
        np.testing.assert_array_equal(u[repeated], expect[jumps - 1])
        np.testing.assert_array_equal(u[repeated + 1], expect[jumps])
    assert list(staircase(excavator, h, 3.002)[0][2999:3003]) == [2.999, 3.0, 3.0, 3.001]
    assert len(staircase(forging, h, 0.05)[0]) == 2 * 50 + 1        # a jump at every sample
    for period, duration, word in ((1e-3, 0.0, "duration"), (1e-3, float("nan"), "duration"),
                                   (-1e-3, 1.0, "hold period")):
        with pytest.raises(InputError, match=word):
            staircase(excavator, period, duration)


@pytest.mark.parametrize("version", VERSIONS)
def test_derivatives_and_exact_jacobian(built, forging, version):
    """ME derivatives are HydraulicSystem.rhs; directional (and, in FMI 3.0, adjoint)
    derivatives are its exact Jacobian with respect to states and inputs, also against
    finite differences of the FMU's own derivatives."""
    _, unzipped = built[version]
    system = HydraulicSystem(forging)
    inst = Instance(unzipped, "me")
    inst.initialize()
    rng = np.random.default_rng(14)
    states = [f"z.{s}" for s in system.state_names()]
    ders, inputs = [f"der({s})" for s in states], [f"u_{a}" for a in forging.actuator_names]
    outs = outputs_of(forging)
    p = system.parameter_vector()
    jac_u = ca.Function("ju", [system.z, system.u, system.p],
                        [ca.jacobian(system.zdot, system.u)])
    for q in (np.radians([-10, -80]), np.radians([-5, -70])):
        z = system.state(q, rng.normal(0, 0.2, 2), rng.uniform(2e6, 12e6, 2),
                         rng.uniform(2e6, 12e6, 2))
        u = rng.uniform(-6, 6, 2)
        inst.set_states(z)
        inst.set(dict(zip(inputs, u)))
        np.testing.assert_allclose(inst.derivatives(), np.array(system.rhs(0, z, u, p)).ravel(),
                                   rtol=1e-12, atol=1e-9)
        J = np.column_stack([inst.directional(ders + outs, [k], [1.0]) for k in states + inputs])
        nz = system.n_z
        np.testing.assert_allclose(J[:nz, :nz], np.array(system.jacobian(0, z, u, p)),
                                   rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(J[:nz, nz:], np.array(jac_u(z, u, p)), rtol=1e-10, atol=1e-9)
        # Finite differences of the FMU's own derivatives and outputs (central, scaled).
        scale = np.array([float(v.nominal) for v in inst.md.modelVariables if v.name in states])
        for j in range(nz):
            dz = np.zeros(nz)
            dz[j] = 1e-6 * scale[j]
            inst.set_states(z + dz)
            plus = np.concatenate([inst.derivatives(), inst.get(outs)])
            inst.set_states(z - dz)
            minus = np.concatenate([inst.derivatives(), inst.get(outs)])
            fd = (plus - minus) / (2 * dz[j])
            bound = 1e-4 * np.abs(J[:, j]) + 1e-6 * np.abs(J).max(axis=1)
            assert np.all(np.abs(fd - J[:, j]) <= bound), (j, fd, J[:, j])
        inst.set_states(z)
        seed = rng.normal(size=nz + 2)
        np.testing.assert_allclose(inst.directional(ders + outs, states + inputs, seed),
                                   J @ seed, rtol=1e-12, atol=1e-9)
        if version == 3:
            w = rng.normal(size=len(ders + outs))
            np.testing.assert_allclose(inst.adjoint(ders + outs, states + inputs, w), J.T @ w,
                                       rtol=1e-12, atol=1e-9)
    inst.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_do_step_carries_the_integrator(built, forging, version):
    """doStep goes on with redyn's BDF from one communication point to the next (history
    re-based on each new input): at the FMU's default rtol (1e-6) and 1 ms steps the run
    is within 1e-7 m of the converged held-input simulate (restarting the BDF at each
    step, as before, it was 4e-6 m off)."""
    _, unzipped = built[version]
    h, steps = 1e-3, 3000
    inputs = valve_inputs(forging, None)
    names = [f"u_{a}" for a in forging.actuator_names]
    u = lambda t: {n: float(i.evaluate(np.array([t]))[0]) for n, i in zip(names, inputs)}  # noqa: E731
    got = run_cs(unzipped, u, h, steps, [f"d_{a}" for a in forging.actuator_names])
    ref = redyn.simulate(forging, inputs=held(forging, h), rtol=1e-10, output_period=h,
                         duration=steps * h)
    err = np.abs(got - ref.d).max()
    print(f"FMI {version}, default rtol, 1 ms steps: max |d - d_converged| = {err:.3g} m")
    assert err < 1e-7


# ------------------------------------------------------------------ tunable parameters

@pytest.mark.parametrize("version", VERSIONS)
def test_changed_parameters_change_the_result_as_in_simulate(built, forging, references,
                                                             version):
    b, unzipped = built[version]
    exp = forging.mechanism.experiment
    nominal = HydraulicSystem(forging).nominal
    change = {"lift.coulomb_friction": 3 * nominal["lift.coulomb_friction"],
              "bulk_modulus": 0.5 * nominal["bulk_modulus"],
              "horizontal.leakage": 5e-12,
              # inertial parameters are tunable too, the initial rest balanced with them
              "links.gripper.mass": 1.2 * nominal["links.gripper.mass"],
              "links.gripper.com_x": nominal["links.gripper.com_x"] - 0.1}
    q0 = exp.initial_q + np.radians([4.0, -3.0])
    start = {**change, "initial.q_theta1": q0[0], "initial.q_theta2": q0[1],
             "initial.p_rod_lift": 3e6, "rtol": RTOL}
    res = fmpy.simulate_fmu(str(b.path), fmi_type="CoSimulation", stop_time=exp.duration,
                            output_interval=H_CS, start_values=start, output=outputs_of(forging),
                            input=experiment_signals(forging, H_CS, exp.duration))
    ref = redyn.simulate(forging, inputs=held(forging, H_CS), rtol=RTOL, output_period=H_CS,
                         parameters=change, initial_q=q0,
                         initial_rod_pressure=[3e6, exp.initial_rod_pressure])
    err = errors(res, ref, forging)
    moved = np.abs(ref.d - references["held"].d).max()
    print(f"FMI {version}, changed parameters: FMU against simulate {err}; the change "
          f"moved d by {moved:.3g} m")
    assert err["d"] < 1e-6 and err["p_cap"] < 100 and err["p_rod"] < 100
    assert moved > 1e-3

    # A tunable parameter changed half way, in the FMU and in simulate (two runs).
    steps, half, h = 1200, 600, H_CS
    inputs = valve_inputs(forging, None)
    names = [f"u_{a}" for a in forging.actuator_names]
    inst = Instance(unzipped, "cs")
    inst.initialize({"rtol": RTOL})
    for k in range(steps):
        if k == half:
            inst.set({"lift.coulomb_friction": change["lift.coulomb_friction"]})
        inst.set({n: float(i.evaluate(np.array([k * h]))[0]) for n, i in zip(names, inputs)})
        inst.step(k * h, h)
    final = inst.get(outputs_of(forging))
    inst.free()
    first = references["held"]
    rest = redyn.simulate(
        forging, inputs={a: HeldInput(Shifted(i, half * h), h)
                         for a, i in zip(forging.actuator_names, inputs)},
        duration=(steps - half) * h, rtol=RTOL, output_period=h, z0=first.z[half],
        parameters={"lift.coulomb_friction": change["lift.coulomb_friction"]})
    assert np.abs(final[0] - rest.d[-1, 0]) < 1e-6 and np.abs(final[4] - rest.d[-1, 1]) < 1e-6
    assert np.abs(final[0] - first.d[-1, 0]) > 1e-4        # the change mattered


# ---------------------------------------------------------------------- errors inside

@pytest.mark.parametrize("version", VERSIONS)
def test_rejected_values_are_logged_by_name(built, version):
    _, unzipped = built[version]
    inst = Instance(unzipped, "cs")
    leak = inst.get(["lift.leakage"])[0]
    for name, value, need in [("lift.leakage", -1e-13, ">= 0"), ("lift.deadband", 1.0, "in [0, 1)"),
                              ("bulk_modulus", 0.0, "> 0"),
                              ("horizontal.coulomb_friction", float("nan"), ">= 0"),
                              ("initial.p_rod_lift", -2e5, "> 0 Pa"), ("rtol", 0.0, "in [")]:
        with pytest.raises(FMICallException) as exc:
            inst.set({name: value})
        assert exc.value.status == 3                                  # fmi2Error / fmi3Error
        status, text = inst.messages[-1]
        assert status == "error" and f"'{name}'" in text and need in text, text
    assert inst.get(["lift.leakage"])[0] == leak                     # kept its value
    with pytest.raises(FMICallException):
        inst.set({"u_lift": float("inf")})
    assert "'u_lift'" in inst.messages[-1][1]
    with pytest.raises(FMICallException):
        inst.set({"d_lift": 1.0})
    assert "output" in inst.messages[-1][1]
    # Admissible one by one, inadmissible together: refused when the run starts.
    inst.set({"supply_pressure": 1.2e6})
    with pytest.raises(FMICallException):
        inst.initialize()
    assert "supply_pressure must exceed tank_pressure + compensator_dp" in inst.messages[-1][1]
    inst.free()

    for start, words in [({"initial.p_rod_lift": 20e6}, ["initial.p_rod_lift", "MPa", "P_s"]),
                         ({"initial.q_theta1": np.radians(60.0)},
                          ["initial.q_theta1 = 60 deg"]),
                         ({"initial.q_theta1": np.radians(-60.0)},
                          ["'horizontal'", "outside its stroke", "initial.q_theta1 = -60 deg"])]:
        inst = Instance(unzipped, "cs")
        with pytest.raises(FMICallException):
            inst.initialize(start)
        text = inst.messages[-1][1]
        assert all(w in text for w in words), text
        inst.free()
    # After initialization the initial state is fixed.
    inst = Instance(unzipped, "cs")
    inst.initialize()
    with pytest.raises(FMICallException):
        inst.set({"initial.q_theta1": 0.0})
    assert "fixed parameter" in inst.messages[-1][1]
    values = inst.get([v.name for v in inst.md.modelVariables
                       if v.name != "time"])
    assert np.all(np.isfinite(values))
    inst.free()
    # Model exchange at a state beyond the mechanism's reach: an error, not NaN.
    inst = Instance(unzipped, "me")
    inst.initialize()
    z = inst.states()
    z[0] = 10.0                                          # d_lift = 10 m: unreachable
    inst.set_states(z)
    with pytest.raises(FMICallException) as exc:
        inst.derivatives()
    assert exc.value.status == 2 and "not finite" in inst.messages[-1][1]   # discard: retry
    with pytest.raises(FMICallException):
        inst.get(["q_theta1"])
    assert "outputs are not finite" in inst.messages[-1][1]
    inst.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_declared_ranges_are_what_the_fmu_accepts(built, version):
    """Every parameter at its declared min and max is accepted and just outside refused:
    deadband = 1, bulk_modulus = 0 and rtol = 0 were declared admissible and refused."""
    _, unzipped = built[version]
    assert declared_range_violations(unzipped) == []
    md = fmpy.read_model_description(str(unzipped))
    v = {x.name: x for x in md.modelVariables}
    assert float(v["lift.deadband"].max) < 1 and float(v["bulk_modulus"].min) > 0
    assert float(v["rtol"].min) > 0 and float(v["initial.p_rod_lift"].min) > 0


@pytest.mark.parametrize("version", VERSIONS)
def test_what_the_fmu_does_not_offer_is_refused_by_name(built, version):
    """Another FMU's token refuses the instantiation (NULL, the reason logged); variables of
    another type, clocks and configuration mode are fmi*Error with a message naming the
    function; the same calls for zero variables are fmi*OK."""
    _, unzipped = built[version]
    messages = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        Instance(unzipped, "cs", token="{00000000-0000-0000-0000-000000000000}",
                 messages=messages)
    assert messages[-1][0] == "error"
    assert "does not match this FMU's modelDescription.xml" in messages[-1][1]
    inst = Instance(unzipped, "cs")
    vr, fmu = [inst.vrs["u_lift"]], inst.fmu
    if version == 2:
        calls = [(lambda: fmu.getInteger(vr), "fmi2GetInteger: the FMU has Real variables only"),
                 (lambda: fmu.setBoolean(vr, [True]), "fmi2SetBoolean: the FMU has Real"),
                 (fmu.cancelStep, "no step to cancel")]
        assert fmu.getInteger([]) == [] and fmu.getString([]) == []
    else:
        refs = (ctypes.c_uint32 * 1)(*vr)
        calls = [(lambda: fmu.getFloat32(vr), "fmi3GetFloat32: the FMU has Float64 variables "
                  "only"),
                 (lambda: fmu.setInt64(vr, [1]), "fmi3SetInt64: the FMU has Float64"),
                 (lambda: fmu.getClock(vr), "fmi3GetClock: the FMU has no clocks"),
                 (lambda: fmu.getIntervalDecimal(refs, (ctypes.c_double * 1)(),
                                                 (ctypes.c_int * 1)()),
                  "fmi3GetIntervalDecimal: the FMU has no clocks"),
                 (fmu.enterConfigurationMode, "no structural parameters")]
        assert fmu.getInt32([]) == [] and fmu.getClock([]) == []
    for call, words in calls:
        with pytest.raises(FMICallException) as exc:
            call()
        assert exc.value.status == 3 and words in inst.messages[-1][1], inst.messages[-1]
    inst.free()


# ----------------------------------------------------------- instances, fresh process

@pytest.mark.parametrize("version", VERSIONS)
def test_instances_run_side_by_side(built, forging, version):
    """Interleaved and threaded instances of one FMU (one loaded library) do not interfere,
    and an FMU state taken, serialized and restored replays the run exactly."""
    _, unzipped = built[version]
    steps, h = 300, H_CS
    inputs = valve_inputs(forging, None)
    names = [f"u_{a}" for a in forging.actuator_names]
    outs = outputs_of(forging)
    u = lambda t: {n: float(i.evaluate(np.array([t]))[0]) for n, i in zip(names, inputs)}  # noqa: E731
    configs = [{}, {"lift.coulomb_friction": 9000.0, "initial.q_theta1": -0.15}]
    solo = [run_cs(unzipped, u, h, steps, outs, start=c, rtol=RTOL) for c in configs]
    assert np.abs(solo[0] - solo[1]).max() > 1e-3
    pair = [Instance(unzipped, "cs", f"side{i}") for i in range(2)]
    for inst, c in zip(pair, configs):
        inst.initialize({**c, "rtol": RTOL})
    rows = [[inst.get(outs)] for inst in pair]
    state = blob = None
    for k in range(steps):
        for i, inst in enumerate(pair):
            inst.set(u(k * h))
            inst.step(k * h, h)
            rows[i].append(inst.get(outs))
        if k == steps // 2:
            state = pair[0].fmu.getFMUState() if version == 3 else pair[0].fmu.getFMUstate()
            blob = (pair[0].fmu.serializeFMUState(state) if version == 3
                    else pair[0].fmu.serializeFMUstate(state))
    for i in range(2):
        np.testing.assert_array_equal(np.array(rows[i]), solo[i])
    # Restore the state of step steps // 2 + 1 (deserialized) and replay the rest.
    inst = pair[0]
    restored = (inst.fmu.deserializeFMUState(blob) if version == 3
                else inst.fmu.deSerializeFMUstate(blob))
    (inst.fmu.setFMUState if version == 3 else inst.fmu.setFMUstate)(restored)
    for k in range(steps // 2 + 1, steps):
        inst.set(u(k * h))
        inst.step(k * h, h)
    np.testing.assert_array_equal(inst.get(outs), solo[0][-1])
    for inst in pair:
        inst.free()
    # Two threads at once (ctypes releases the GIL during each call).
    got = [None, None]

    def work(i):
        got[i] = run_cs(unzipped, u, h, steps, outs, start=configs[i], rtol=RTOL,
                        name=f"thread{i}")
    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        np.testing.assert_array_equal(got[i], solo[i])


_FRESH = r"""
import importlib.abc, json, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "redyn" or name.startswith("redyn."):
            raise ImportError("redyn is blocked in this process")
sys.meta_path.insert(0, Block())
sys.path.insert(0, sys.argv[2])
try:
    import redyn
    sys.exit("redyn was importable")
except ImportError:
    pass
import fmpy, numpy as np
res = fmpy.simulate_fmu(sys.argv[1], fmi_type="CoSimulation", stop_time=1.0,
                        output_interval=0.01, start_values={"rtol": 1e-8},
                        output=["d_lift", "p_cap_lift"])
print(json.dumps({"d": list(res["d_lift"]), "p": list(res["p_cap_lift"]),
                  "redyn": any(m.startswith("redyn") for m in sys.modules)}))
"""


@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_runs_in_a_fresh_process_without_redyn(built, tmp_path, version):
    import json

    b, unzipped = built[version]
    fmu = tmp_path / "copy.fmu"
    shutil.copy(b.path, fmu)
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "REDYN_CACHE": str(tmp_path / "no")}
    proc = subprocess.run([sys.executable, "-c", _FRESH, str(fmu), str(TESTS)],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not got["redyn"]
    here = fmpy.simulate_fmu(str(b.path), fmi_type="CoSimulation", stop_time=1.0,
                             output_interval=0.01, start_values={"rtol": 1e-8},
                             output=["d_lift", "p_cap_lift"])
    np.testing.assert_array_equal(got["d"], here["d_lift"])
    np.testing.assert_array_equal(got["p"], here["p_cap_lift"])
    if shutil.which("ldd"):
        libs = subprocess.run(["ldd", str(next((unzipped / "binaries").rglob("*.so")))],
                              capture_output=True, text=True, check=False).stdout
        names = {line.split()[0] for line in libs.strip().splitlines()}
        assert all(n.startswith(("linux-vdso", "libc.so", "libm.so", "/lib", "ld-linux"))
                   for n in names), libs


@pytest.mark.parametrize("version", VERSIONS)
def test_rebuilt_from_its_sources(built, tmp_path, version):
    """The sources inside (listed in modelDescription.xml or buildDescription.xml) build the
    binary again, which runs as the shipped one."""
    b, unzipped = built[version]
    folder = tmp_path / "rebuilt"
    shutil.copytree(unzipped, folder)
    shutil.rmtree(folder / "binaries")
    md = fmpy.read_model_description(str(folder))
    sources = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    lib = folder / "binaries" / b.platform / f"{md.coSimulation.modelIdentifier}.so"
    lib.parent.mkdir(parents=True)
    proc = subprocess.run([compiler(), "-O0", "-std=c99", "-shared", "-fPIC",
                           f"-I{folder / 'sources'}", *(str(folder / "sources" / s)
                                                         for s in sources), "-o", str(lib),
                           "-lm"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    runs = [fmpy.simulate_fmu(str(f), fmi_type="CoSimulation", stop_time=1.0,
                              output_interval=0.05, output=["d_lift", "p_rod_horizontal"])
            for f in (unzipped, folder)]
    np.testing.assert_allclose(runs[1]["d_lift"], runs[0]["d_lift"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(runs[1]["p_rod_horizontal"], runs[0]["p_rod_horizontal"],
                               rtol=0, atol=1e-3)


def test_bench_fmu_quick(built, capsys):
    """benchmarks/bench_fmu.py runs (--quick, on the FMI 2.0 FMU built here)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "_bench_fmu", TESTS.parent / "benchmarks" / "bench_fmu.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--quick", "--fmu", str(built[2][0].path)]) == 0
    out = capsys.readouterr().out
    for label in ("redyn.simulate (continuous inputs", "FMU: fmpy.simulate_fmu",
                  "ratio to redyn.simulate", "max |Δd| [m]", "FMU through FMPy, rtol 1e-08",
                  "FMU: FMI calls from C", "of which inside doStep", "do-nothing doStep"):
        assert label in out


def test_c_master_runs_the_fmu_as_the_python_fmi_loop(built, forging, tmp_path):
    """benchmarks/fmi_harness.c (the bench's FMI loop in C) makes the same calls as
    fmu_runtime.run_cs: the same outputs bit for bit; its do-nothing doStep copy never
    moves the state."""
    sys.path.insert(0, str(TESTS.parent / "benchmarks"))
    from fmi_harness import Harness, null_step_copy  # noqa: PLC0415

    unzipped, h, n = built[2][1], 1e-3, 150
    names = [f"u_{a}" for a in forging.actuator_names]
    outs = [f"{k}_{a}" for a in forging.actuator_names for k in ("d", "p_rod")]
    u = np.column_stack([i.evaluate(np.arange(n) * h) for i in valve_inputs(forging, None)])
    harness = Harness(tmp_path)
    y, loop, inside = harness.master(unzipped, names, outs).run(u, h, 1e-6)
    ref = run_cs(unzipped, lambda t: dict(zip(names, u[round(t / h)])), h, n, outs, rtol=1e-6)
    np.testing.assert_array_equal(y, ref)
    assert 0 < inside < loop
    assert np.ptp(y[:, 0]) > 1e-4                     # the run moved the lift cylinder
    still, _, _ = harness.master(null_step_copy(unzipped, tmp_path / "null"), names,
                                 outs).run(u, h, 1e-6)
    np.testing.assert_array_equal(still, np.repeat(y[:1], n + 1, axis=0))
