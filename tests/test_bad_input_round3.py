"""Bad input on the third round's surfaces (task "fuzz"): each test fails on the code
before its fix. What a user gave must never be lost silently: a ``NAME=...`` option given
twice, an option the chosen run does not use, a damping with no spool to damp; the API's
``parameters`` must be numbers; an error names the option, the cylinder and the unit; a
closed pipe is no internal error; a weighing that comes out impossible says so."""

from __future__ import annotations

import io
from dataclasses import replace

import numpy as np
import pytest

import redyn
from redyn.errors import InputError, RedynError

from commands import run_cli


def _refused(r, *names):
    """Exit 2, one located line naming every one of ``names``, no traceback."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    for name in names:
        assert name in r.stderr, (name, r.stderr)


@pytest.fixture(scope="module")
def record_csv(tmp_path_factory):
    """A minimal valid measurement of the forging manipulator (positions only, at rest):
    enough to reach the options' checks of identify and validate."""
    path = tmp_path_factory.mktemp("rec") / "rest.csv"
    rows = "\n".join(f"{0.01 * k:.2f}, -3.8, -2.3, 1.3021, 1.4824" for k in range(20))
    path.write_text("# model: forging_manipulator\n"
                    "t [s], u_lift [V], u_horizontal [V], d_lift [m], d_horizontal [m]\n"
                    + rows + "\n")
    return path


# -- a NAME=... option given twice: the later replaced the earlier without a word ----------
@pytest.mark.parametrize("argv, name", [
    (("simulate", "--input", "lift=-4", "--input", "lift=4"), "--input lift"),
    (("simulate", "--param", "lift.leakage=1e-13", "--param", "lift.leakage=5e-13"),
     "--param lift.leakage"),
    (("simulate", "--controller", "pi", "--reference", "lift=1.30",
      "--reference", "lift=1.31"), "--reference lift"),
    (("simulate", "--cylinder-force", "lift=1e5", "--cylinder-force", "lift=2e5"),
     "--cylinder-force lift"),
    (("sweep", "--param", "lift.leakage=1e-13,2e-13", "--param", "lift.leakage=3e-13",
      "--workers", "0"), "--param lift.leakage"),
    (("sweep", "--input", "lift=-4", "--input", "lift=-3", "--workers", "0"), "--input lift"),
])
def test_a_name_given_twice_is_refused(tmp_path, argv, name):
    r = run_cli(*argv, "--duration", "0.2", "--out", "o", cwd=tmp_path)
    _refused(r, name, "twice")
    assert not (tmp_path / "o").exists()


# -- options the chosen run would ignore ----------------------------------------------------
def test_control_period_without_a_controller_is_refused(tmp_path):
    """Was: an open-loop run, the --control-period silently unused."""
    r = run_cli("simulate", "--control-period", "0.01", "--duration", "0.2", "--out", "o",
                cwd=tmp_path)
    _refused(r, "--control-period", "--controller")


@pytest.mark.parametrize("extra, flag", [
    (("--param", "lift.leakage=1e-12"), "--param"),
    (("--rod-pressure", "3e6"), "--rod-pressure"),
    (("--control-period", "0.01"), "--control-period"),
    (("--kp", "100"), "--kp"),
])
def test_hydraulic_options_with_cylinder_forces_are_refused(tmp_path, extra, flag):
    """The mechanism alone is simulated under --cylinder-force: these options were dropped."""
    r = run_cli("simulate", "--cylinder-force", "lift=1e5", *extra, "--duration", "0.2",
                "--out", "o", cwd=tmp_path)
    _refused(r, flag, "--cylinder-force")


@pytest.mark.parametrize("command", ["identify", "validate"])
def test_spool_damping_without_a_spool_is_refused(tmp_path, record_csv, command):
    """Was: --spool-damping -1 (or any) accepted and ignored, the ideal valve used."""
    r = run_cli(command, str(record_csv), "--spool-damping", "0.5", "--out", "o",
                cwd=tmp_path)
    _refused(r, "--spool-damping", "--spool-frequency")


def test_spool_options_name_the_option_and_its_unit(tmp_path, record_csv):
    """Was: "field 'natural_frequency': must be positive, got -6.28..." (rad/s, no option)."""
    r = run_cli("identify", str(record_csv), "--spool-frequency", "-1", "--out", "o",
                cwd=tmp_path)
    _refused(r, "--spool-frequency", "Hz", "got -1")
    r = run_cli("identify", str(record_csv), "--spool-frequency", "8", "--spool-damping",
                "-1", "--out", "o", cwd=tmp_path)
    _refused(r, "--spool-damping", "got -1")


def test_synth_no_spool_with_spool_options_is_refused(tmp_path):
    r = run_cli("synth", "--no-spool", "--spool-frequency", "5", "--out", "r.csv",
                cwd=tmp_path)
    _refused(r, "--no-spool", "--spool-frequency")
    assert not (tmp_path / "r.csv").exists()


def test_synth_no_pressures_with_pressure_noise_is_refused(tmp_path):
    """Was: a record without pressures, the --pressure-noise silently unused."""
    r = run_cli("synth", "--no-pressures", "--pressure-noise", "1e5", "--out", "r.csv",
                cwd=tmp_path)
    _refused(r, "--no-pressures", "--pressure-noise")
    assert not (tmp_path / "r.csv").exists()


def test_synth_spool_damping_alone_damps_the_default_spool():
    """synth's spool is the rig's 8 Hz one by default: --spool-damping alone now sets its
    damping (was: silently the default 0.7)."""
    from types import SimpleNamespace

    from redyn.cli.workflow import _spool_dynamics
    from redyn.identification.synth import DEFAULT_SPOOL

    s = _spool_dynamics(SimpleNamespace(spool_frequency=None, spool_damping=0.9), DEFAULT_SPOOL)
    assert s.damping == 0.9 and s.natural_frequency == DEFAULT_SPOOL.natural_frequency
    s = _spool_dynamics(SimpleNamespace(spool_frequency=None, spool_damping=None), DEFAULT_SPOOL)
    assert s == DEFAULT_SPOOL
    s = _spool_dynamics(SimpleNamespace(spool_frequency=5.0, spool_damping=None))
    assert s.damping == 0.7 and s.natural_frequency == pytest.approx(2 * np.pi * 5.0)


# -- a closed pipe (redyn ... | head) ------------------------------------------------------
class _ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


def test_a_closed_pipe_is_no_internal_error(monkeypatch, capsys):
    """Was: "redyn: internal error: BrokenPipeError ... this is a bug in redyn", exit 1."""
    from redyn.cli.app import main

    monkeypatch.setattr("sys.stdout", _ClosedPipe())
    code = main(["model", "list"])
    assert code == 141
    assert "internal error" not in capsys.readouterr().err


# -- parameters given to the API must be numbers -------------------------------------------
@pytest.fixture(scope="module")
def system():
    return redyn.HydraulicSystem(redyn.load_model("forging_manipulator"))


@pytest.mark.parametrize("value", ["1e-13", None, True, np.array([1e-13])])
def test_a_parameter_that_is_not_a_number_is_refused(system, value):
    """Was: TypeError from NumPy (a str), from float() (None), or True taken as 1.0."""
    with pytest.raises(InputError, match=r"parameter 'lift\.leakage' must be a number"):
        system.parameter_vector({"lift.leakage": value})


def test_parameters_must_be_a_mapping(system):
    """Was: AttributeError: 'list' object has no attribute 'items'."""
    with pytest.raises(InputError, match="mapping"):
        system.parameter_vector([("lift.leakage", 1e-13)])


def test_numbers_of_every_kind_are_still_taken(system):
    names = system.parameter_names
    i, j = names.index("lift.leakage"), names.index("lift.coulomb_friction")
    for v in (2e-13, np.float64(2e-13), np.float32(2e-13), np.array(2e-13)):
        assert system.parameter_vector({"lift.leakage": v})[i] == pytest.approx(2e-13, rel=1e-6)
    assert system.parameter_vector({"lift.coulomb_friction": 3000})[j] == 3000.0


# -- a reference: name the cylinder, and a swing's range in rad ----------------------------
def test_a_non_finite_reference_names_its_cylinder():
    from redyn.control.trajectory import check_trajectory

    model = redyn.load_model("forging_manipulator")
    t = np.linspace(0.0, 1.0, 11)
    d = np.tile(model.kinematics(model.mechanism.q_reference)[0], (11, 1))
    d[4:, 1] = np.nan
    with pytest.raises(InputError, match=r"reference of 'horizontal' is not finite at t = 0\.4 s"):
        check_trajectory(model, t, d)


def test_a_swing_reference_out_of_range_is_in_rad():
    """Was: "the reference of 'swing' leaves its stroke [-3.14159, 3.14159] m"."""
    from redyn.control.trajectory import check_trajectory

    model = redyn.load_model("slewing_excavator")
    t = np.linspace(0.0, 1.0, 11)
    d = np.tile(model.kinematics(model.mechanism.q_reference)[0], (11, 1))
    i = model.actuator_names.index("swing")
    d[:, i] = 10.0
    with pytest.raises(InputError) as err:
        check_trajectory(model, t, d)
    msg = str(err.value)
    assert "'swing'" in msg and "rad" in msg and " m " not in msg and "stroke" not in msg


# -- weigh ---------------------------------------------------------------------------------
def test_weigh_a_record_of_the_wrong_type(excavator_model):
    """Was: TypeError: expected str, bytes or os.PathLike object, not Model."""
    with pytest.raises(InputError, match="record must be a Measurement"):
        redyn.weigh(excavator_model, excavator_model)
    with pytest.raises(InputError, match="tare must be a Measurement"):
        redyn.weigh(excavator_model, "whatever.csv", tare=3.0)


@pytest.fixture(scope="module")
def excavator_model():
    return redyn.load_model("excavator")


def test_weigh_a_negative_payload_is_noted(excavator_model):
    """Pressures that no machine shows (every chamber at -1 MPa) weighed to -2.9 t without a
    word; now a note says the record does not fit. A plausible record gets no such note."""
    from redyn.identification.synth import synthesize

    record, _ = synthesize(excavator_model, seed=3, duration=6.0, payload=800.0)
    good = redyn.weigh(excavator_model, record)
    assert not any("negative" in n for n in good.notes)
    bad = replace(record, p_cap=np.full_like(record.p_cap, -1e6),
                  p_rod=np.full_like(record.p_rod, -1e6))
    r = redyn.weigh(excavator_model, bad)
    assert r.mass < -3 * r.std_error
    assert any("negative" in n and "does not fit" in n for n in r.notes), r.notes
    assert "negative" in r.summary()


# -- feedforward's sampling ------------------------------------------------------------------
@pytest.mark.parametrize("extra, shown", [
    (("--sample-period", "0"), "--sample-period"),        # was ZeroDivisionError
    (("--sample-period", "nan"), "--sample-period"),      # was ValueError (NaN to integer)
    (("--duration", "inf"), "--duration"),                # was OverflowError
    (("--duration", "1e9"), "2e+06"),                     # 1e12 samples: was a MemoryError
])
def test_feedforward_sampling_is_checked(tmp_path, extra, shown):
    r = run_cli("feedforward", "--trajectory", "lift=1.3", *extra, "--out", "o", cwd=tmp_path)
    _refused(r, shown)


# -- identify --param base: random starts about a negative nominal ---------------------------
def test_random_starts_about_negative_nominals():
    """A base parameter's nominal may be negative (the excavator's are): ``identify
    --param base`` with starts > 1 failed there with "ValueError: high - low < 0"."""
    from redyn.identification.identify import _random_starts

    base = np.array([2.0, -3.0, 0.0, -1.0, 0.5, 7.0])       # 4 parameters, 2 nuisance
    lb = np.array([0.0, -10.0, -1.0, -1.5, -50.0, -50.0])
    ub = np.array([10.0, 10.0, 1.0, 0.0, 50.0, 50.0])
    points = _random_starts(base, lb, ub, 4, 50, seed=3)
    assert len(points) == 50 and np.array_equal(points[0], base)
    x = np.array(points[1:])
    assert np.all(x[:, :4] >= lb[:4]) and np.all(x[:, :4] <= ub[:4])
    assert np.all((x[:, 0] >= 1.0) & (x[:, 0] <= 4.0))              # [½, 2] × 2
    assert np.all((x[:, 1] >= -6.0) & (x[:, 1] <= -1.5))            # [2, ½] × -3
    assert np.all(x[:, 2] == 0.0)
    assert np.all((x[:, 3] >= -1.5) & (x[:, 3] <= -0.5))            # clipped by lb
    assert np.all(x[:, 4:] == base[4:])                             # nuisance: as given
    assert np.ptp(x[:, 1]) > 1.0 and np.all(np.log(-x[:, 1]) < np.log(6.0))


# -- an identification of base parameters, read back --------------------------------------
BASE_TABLE = (
    "parameter,unit,nominal,identified,std_error,relative_std_error_percent,change_percent,"
    "lower,upper,determined,identifiable,combination\n"
    "base.1,kg m^2,24.0,12.0,3.0,25.0,-50.0,12.0,36.0,true,false,lift.barrel.I_O + lift.rod.I_O\n"
    "base.2,kg m,2694.5,2700.0,27.0,1.0,0.2,1347.0,4041.0,true,true,"
    "links.gripper.m + 0.7·horizontal.rod.m\n")


def test_a_base_identification_table_reads_back(tmp_path):
    """identify --param base writes a 'combination' column; reading the table back (sweep
    --from-identification, compare-identifications) failed on it: "cannot read
    'lift.barrel.I_O + lift.rod.I_O' as a number"."""
    from redyn.identification.report_table import read_report

    path = tmp_path / "identification.csv"
    path.write_text(BASE_TABLE, encoding="utf-8")
    rows = read_report(path)
    assert [r["parameter"] for r in rows] == ["base.1", "base.2"]
    assert rows[1]["combination"] == "links.gripper.m + 0.7·horizontal.rod.m"
    assert rows[1]["identified"] == 2700.0 and rows[0]["determined"] is True


def test_a_sweep_of_base_parameters_says_why_not():
    """Drawn from such a table, a sweep named base.N an unknown parameter (with the list
    of 70 names); now it says that a combination cannot be set by name."""
    from types import SimpleNamespace

    from redyn.sweep.api import _check_names

    model = redyn.load_model("forging_manipulator")
    w = SimpleNamespace(model=model, system=SimpleNamespace(parameter_names=("lift.leakage",)))
    with pytest.raises(InputError, match=r"'base\.2' is a base parameter.*combination"):
        _check_names(["lift.leakage", "base.2"], w, ())
    with pytest.raises(InputError, match="unknown parameter 'nosuch'"):
        _check_names(["nosuch"], w, ())


# -- model show at a state beyond the file's ranges ------------------------------------------
def test_model_show_notes_a_state_outside_the_ranges(tmp_path):
    """`redyn model show --q 30,-80` printed d = 1.669 m for a lift cylinder whose stroke
    ends at 1.502 m without a word; a slewing machine's psi = 400 deg likewise."""
    r = run_cli("model", "show", "--q", "30,-80", cwd=tmp_path)
    assert r.returncode == 0
    assert "note: theta1 = 30 deg lies outside its range [-40, 20] deg" in r.stdout
    assert "note: lift at d = 1.66883 m lies outside its stroke [0.902, 1.502] m" in r.stdout
    r = run_cli("model", "show", "slewing_excavator", "--q", "400,20,-80,-50", cwd=tmp_path)
    assert "psi = 400 deg lies outside its range" in r.stdout
    assert "swing at d = 6.98132 rad lies outside its slew range" in r.stdout
    for name in ("forging_manipulator", "slewing_excavator"):        # at the reference: none
        assert "note:" not in run_cli("model", "show", name, cwd=tmp_path).stdout


# -- seeds and sizes of synth and identify -------------------------------------------------
@pytest.mark.parametrize("argv, shown", [
    (("synth", "--seed", "-1", "--out", "r.csv"), "--seed"),             # was ValueError
    (("synth", "--sample-period", "1e-9", "--out", "r.csv"), "2e+06"),   # was 89 GiB
    (("synth", "--duration", "1e9", "--out", "r.csv"), "--duration"),    # was 131 GiB
])
def test_synth_seed_and_size_are_checked(tmp_path, argv, shown):
    r = run_cli(*argv, cwd=tmp_path)
    _refused(r, shown)
    assert not (tmp_path / "r.csv").exists()


def test_identify_seed_is_checked(tmp_path, record_csv):
    """Was: "internal error: ValueError: expected non-negative integer"."""
    r = run_cli("identify", str(record_csv), "--seed", "-1", "--out", "o", cwd=tmp_path)
    _refused(r, "--seed", "got -1")


@pytest.mark.parametrize("seed", [-1, 1.5, True, "1"])
def test_the_seed_of_the_api(seed):
    from redyn.identification.synth import perturbed_parameters

    with pytest.raises(InputError, match="seed"):
        perturbed_parameters(redyn.load_model("forging_manipulator"), seed, 0.3)


def test_mjcf_export_reports_the_swing_motor_as_a_torque(tmp_path):
    """Was: "4 cylinder(s) ... one motor per cylinder, ctrl = force in N" for the slewing
    excavator, whose fourth motor is the swing drive's (its ctrl the slew torque, N m)."""
    r = run_cli("export", "mjcf", "slewing_excavator", "--out", "m.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "3 cylinder(s)" in r.stdout and "swing's motor: ctrl = torque in N m" in r.stdout
    r = run_cli("export", "mjcf", "forging_manipulator", "--out", "f.xml", cwd=tmp_path)
    assert "2 cylinder(s)" in r.stdout and "torque" not in r.stdout


def test_the_covariance_of_a_singular_fit_warns_nothing():
    """A parameter the data do not see (the slewing excavator's payload.com_z with no
    payload) made J's singular value exactly 0: "RuntimeWarning: divide by zero" reached
    the user of identify. Its standard error is inf, the others' as before."""
    import warnings

    from redyn.identification.identify import _covariance

    rng = np.random.default_rng(0)
    J = np.c_[rng.normal(size=(50, 2)), np.zeros(50)]      # the third unknown unseen
    r = rng.normal(size=50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cov, std, s2 = _covariance(r, J)
    assert np.isinf(std[2]) and np.all(np.isfinite(std[:2]))
    ref = np.sqrt(np.diag(np.linalg.inv(J[:, :2].T @ J[:, :2])) * (r @ r) / 47)
    assert np.allclose(std[:2], ref, rtol=1e-10)                # an independent path


# -- tables of references and forces: their values in their own units ---------------------
def _table(tmp_path, name, header, values):
    path = tmp_path / name
    path.write_text(f"t [s], {header}\n" + "".join(
        f"{0.1 * k:.1f}, {v}\n" for k, v in enumerate(values)), encoding="utf-8")
    return path


def test_a_reference_table_is_in_m(tmp_path):
    """A reference is a length: its table was read as a valve input, so 'd [m]' (as the
    help says: a length in m) was refused with "unit 'm' not supported; use V or mV" and a
    column in mV was taken as 1e-3 m per mV."""
    from redyn.control.trajectory import trajectory

    model = redyn.load_model("forging_manipulator")
    d_ref = model.kinematics(model.mechanism.q_reference)[0]
    cm = _table(tmp_path, "cm.csv", "d [cm]", [130.2] * 4 + [130.4] * 4)
    m = _table(tmp_path, "m.csv", "d [m]", [1.302] * 4 + [1.304] * 4)
    for path in (cm, m):
        d = trajectory(model, {"lift": f"table:{path}"}).evaluate(np.array([0.0, 0.7]))[0]
        assert d[:, 0] == pytest.approx([1.302, 1.304], abs=1e-9)
        assert d[:, 1] == pytest.approx([d_ref[1]] * 2)
    volts = _table(tmp_path, "v.csv", "u [V]", [1.3] * 8)
    with pytest.raises(InputError, match=r"reference 'lift'.*unit 'V' not supported; use m"):
        trajectory(model, {"lift": f"table:{volts}"})
    with pytest.raises(InputError, match=r"input 'lift'.*unit 'm' not supported; use V"):
        redyn.plant.inputs.as_input(f"table:{m}", "input 'lift'")     # an input stays in V


def test_a_swing_reference_table_is_an_angle(tmp_path):
    from redyn.control.trajectory import trajectory

    model = redyn.load_model("slewing_excavator")
    deg = _table(tmp_path, "deg.csv", "psi [deg]", [30.0] * 4 + [40.0] * 4)
    d = trajectory(model, {"swing": f"table:{deg}"}).evaluate(np.array([0.0, 0.7]))[0]
    assert d[:, model.actuator_names.index("swing")] == pytest.approx(np.radians([30, 40]))


def test_a_cylinder_force_table_is_in_n(tmp_path):
    """--cylinder-force lift=table:F.csv with 'F [kN]' was refused ("use V or mV"); one in
    'V' was taken as newtons."""
    from redyn.plant.mechanical import _signals

    kn = _table(tmp_path, "kn.csv", "F [kN]", [100.0, 110.0])
    (f,) = _signals({"lift": f"table:{kn}"}, ["lift"], "cylinder", ["force"])
    assert f.evaluate(np.array([0.0, 0.1])) == pytest.approx([1e5, 1.1e5])
    volts = _table(tmp_path, "v.csv", "F [V]", [100.0, 110.0])
    with pytest.raises(InputError, match=r"cylinder 'lift'.*unit 'V' not supported; use N"):
        _signals({"lift": f"table:{volts}"}, ["lift"], "cylinder", ["force"])


# -- the API's arguments of the wrong kind -------------------------------------------------
def test_api_arguments_of_the_wrong_kind(tmp_path, record_csv):
    """Each was a TypeError, AttributeError or ValueError from deep inside."""
    from redyn.errors import MeasurementError, ModelFileError
    from redyn.identification.synth import _payload

    fm = redyn.load_model("forging_manipulator")
    with pytest.raises(InputError, match="options must be a redyn.SystemOptions"):
        redyn.design_experiment(fm, 16, 0.01, options="spool")
    with pytest.raises(InputError, match="options must be a redyn.SystemOptions"):
        redyn.HydraulicSystem(fm, options="spool")
    with pytest.raises(InputError, match="fit is the list"):
        redyn.design_experiment(fm, 16, 0.01, fit="lift.leakage")
    for call in (lambda: redyn.identify(fm, 3, fit=["lift.leakage"]),
                 lambda: redyn.validate(fm, 3)):
        with pytest.raises(MeasurementError, match="a measurement is a Measurement or the path"):
            call()
    with pytest.raises(InputError, match="inputs must be a mapping"):
        redyn.simulate(fm, inputs=[1, 2], duration=0.1)
    with pytest.raises(InputError, match="com must be 2 finite numbers.*'x'"):
        _payload(redyn.load_model("excavator"), 100.0, "x")
    with pytest.raises(ModelFileError, match="no model named"):       # was ".: a folder"
        redyn.load_model("")


def test_a_design_names_the_parameter_given_twice():
    """Was: "fit must name at least one parameter, each once" (which?)."""
    with pytest.raises(InputError, match=r"more than once \(--param\): lift\.leakage"):
        redyn.design_experiment(redyn.load_model("forging_manipulator"), 16, 0.01,
                                fit=["lift.leakage", "lift.coulomb_friction", "lift.leakage"])


def test_sweep_api_arguments_of_the_wrong_kind():
    """inputs=["-4"] was read as the pair ('-', '4') ("unknown input '-'"); metrics=3 a
    TypeError."""
    from redyn.sweep.api import sweep

    fm = redyn.load_model("forging_manipulator")
    with pytest.raises(InputError, match="inputs must be a mapping"):
        sweep(fm, {"lift.leakage": "1e-13,2e-13"}, ["-4"], duration=0.2, workers=0)
    with pytest.raises(InputError, match="metrics must be a metric group"):
        sweep(fm, {"lift.leakage": "1e-13,2e-13"}, metrics=3, duration=0.2, workers=0)
