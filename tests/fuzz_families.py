"""The fuzz families of issue 23's surfaces: hostile values of circuit fields, controller
gains and references, sweep specs and metrics, FMU start values and names, design limits,
comparison tables, drawing options, command-line sizes, and the toggles and mid-run
failures of the simulator. ``families()`` lists every case (``fuzz_harness.Case``); the
first cases of each family are the quick ones the CI sample takes.

``owner`` names the part of redyn whose surface a case is on (``surfaces``: sweeps, design,
comparison tables, drawings; ``fmu``; ``control``; ``core``); a case known to be bad is
listed in ``KNOWN_BAD`` (an xfail; none today).
"""

from __future__ import annotations

import functools
import math
import tempfile
from pathlib import Path

import numpy as np

from fuzz_harness import LONG, Case, Outcome, api, cli, cli_subprocess

DATA = Path(__file__).parent / "data"
CRANE = DATA / "crane_circuit.toml"
VALUES = ["nan", "inf", "-1", "0", "1e300", '"x"', '"1/0"', "[]", "true", '"-inf"']


def _tmp() -> Path:
    return Path(tempfile.mkdtemp(prefix="fuzz-"))


# -- circuit fields: one field of tests/data/crane_circuit.toml replaced ---------------------
CIRCUIT_FIELDS = [
    ("actuators.lift.valve.valve_gain", "valve_gain = 0.1"),
    ("actuators.lift.valve.discharge_coefficient", "discharge_coefficient = 0.6"),
    ("actuators.lift.leakage", "leakage = 2.0e-13"),
    ("actuators.lift.viscous_friction", "viscous_friction = 2.0e3"),
    ("actuators.lift.stribeck_velocity", "stribeck_velocity = 0.01"),
    ("actuators.lift.area_cap", 'area_cap = "21.0 cm^2"'),
    ("actuators.lift.s_min", "s_min = 0.84"),
    ("actuators.jib.valve.spool_bandwidth", "spool_bandwidth = 20.0"),
    ("hydraulics.tank_pressure", 'tank_pressure = "2 bar"'),
    ("hydraulics.supply.pressure", 'pressure = "16 MPa"'),
    ("hydraulics.fluid.density", "density = 870.0"),
    ("hydraulics.fluid.law", 'law = "1.8e9*(1 - 0.9*exp(-p/5e6))"'),
    ("coordinates.theta2.range", "range = [-100.0, -45.0]"),
]
LAWS = ['"1/0"', '"p^1e6"', '"-1"', '"log(-p)"', '"1e9*sin(p)"', '"p"', '"1e300*p*p"']


@functools.lru_cache(maxsize=None)
def _crane_text() -> str:
    return CRANE.read_text()


def _circuit(field: str, line: str, value: str) -> Outcome:
    """The crane with ``line`` set to ``value``: loaded, its system built and its rhs
    evaluated at the experiment's initial state (every number finite)."""
    key = line.split("=", 1)[0]
    path = _tmp() / "crane.toml"
    path.write_text(_crane_text().replace(line, f"{key}= {value}", 1))

    def run():
        import redyn
        from redyn.plant.system import HydraulicSystem

        model = redyn.load_model(path)
        s = HydraulicSystem(model, "joint")
        p = s.parameter_vector()
        z = s.experiment_state(p)
        return np.array(s.rhs(0.0, z, [0.0, 0.0], p)).ravel(), z
    return api(run)


def circuit_cases() -> list[Case]:
    out = []
    for field, line in CIRCUIT_FIELDS:
        values = VALUES + (LAWS if field.endswith("law") else [])
        for v in values if LONG else values[:3]:
            out.append(Case("circuit fields", f"{field} = {v}",
                            functools.partial(_circuit, field, line, v),
                            names=(field.split(".")[-1], field.split(".")[-1].replace("_", " "))))
    return out


# -- controller gains and references (branch control) ---------------------------------------
REFERENCE = {"lift": "1.30213126 - 0.02*(1-cos(pi*t/2))",
             "horizontal": "1.48235376 + 0.03*(1-cos(pi*t/1.5))"}


@functools.lru_cache(maxsize=1)
def _forging():
    import redyn
    return redyn.load_model("forging_manipulator")


def _closed_loop(kp=1000.0, ki=500.0, reference=None, period=1e-3) -> Outcome:
    def run():
        from redyn.control import PIController, simulate_closed_loop
        r = simulate_closed_loop(_forging(), PIController(kp=kp, ki=ki), period,
                                 reference or REFERENCE, duration=0.05)
        return r.d, r.u
    return api(run)


def controller_cases() -> list[Case]:
    out = [Case("controller gains", "kp = 1000 (the default)", functools.partial(_closed_loop),
                expect="success")]
    for g in (None,):                          # None: tuned from the linearized plant
        out += [Case("controller gains", f"{k} = None (self-tuned)",
                     functools.partial(_closed_loop, **{k: None}), expect="success")
                for k in ("kp", "ki")]
    bad_gains = ["fast", math.nan, -1.0, math.inf, [1.0, 2.0, 3.0], [[1.0]], "1e3"]
    for g in bad_gains:
        out.append(Case("controller gains", f"kp = {g!r}", functools.partial(_closed_loop, kp=g),
                        expect="error", names=("kp",), owner="control"))
        out.append(Case("controller gains", f"ki = {g!r}", functools.partial(_closed_loop, ki=g),
                        expect="error", names=("ki",), owner="control"))
    for ref in [{"lift": "nan"}, {"nope": "1"}, {"lift": "1/(t-0.02)"}, {"lift": "t^1e6"},
                {"lift": "100"}, {"lift": "__import__('os')"}, {"lift": ""}]:
        out.append(Case("controller references", f"reference {ref}",
                        functools.partial(_closed_loop, reference={**REFERENCE, **ref}),
                        names=("lift", "nope", "reference"), owner="control"))
    return out


# -- sweep specs and metrics (branch surfaces) -----------------------------------------------
def _sweep(*args, isolated=False) -> Outcome:
    """A sweep in-process, or (``isolated``: a size that may allocate without bound) in a
    fresh interpreter under the harness's memory limit."""
    argv = ("sweep", "--workers", "0", "--duration", "0.05", "--out", "o", *args)
    return cli_subprocess(*argv) if isolated else cli(*argv, files=("*.csv",))


def sweep_cases() -> list[Case]:
    out = [Case("sweep specs", "--param lift.coulomb_friction=bogus",
                functools.partial(_sweep, "--param", "lift.coulomb_friction=bogus"),
                expect="error", names=("coulomb_friction",)),
           Case("sweep specs", "--heatmap bogus",
                functools.partial(_sweep, "--param", "lift.coulomb_friction=1e3:2e3:2",
                                  "--heatmap", "bogus"),
                expect="error", names=("heatmap", "bogus"), owner="surfaces"),
           Case("sweep specs", "--scheduler 'garbage address'",
                functools.partial(_sweep, "--scheduler", "garbage address"),
                expect="error", names=("scheduler",), owner="surfaces")]
    specs = ["1:2:0", "1:2:-3", "1:nan:3", "uniform(2, 1)", "normal(0, -1)", "lognormal(0, nan)",
             "1e300:1e301:2", "beta(1, 2)", "1,,2", "inf", "uniform(1)", "1:2:1e9"]
    for spec in specs:
        draws = ("--n", "2") if "(" in spec else ()
        out.append(Case("sweep specs", f"--param lift.coulomb_friction={spec}",
                        functools.partial(_sweep, "--param", f"lift.coulomb_friction={spec}",
                                          *draws),
                        names=("coulomb_friction",), owner="surfaces"))
    for metric in ["bogus", "", "max_error,rms_error", "MAX_ERROR"]:
        out.append(Case("sweep metrics", f"--metric {metric!r}",
                        functools.partial(_sweep, "--param", "lift.coulomb_friction=1e3:2e3:2",
                                          "--metric", metric),
                        names=("metric",), owner="surfaces"))
    for n in ["-1", "0", "10000000"]:
        big = n == "10000000"
        out.append(Case("sweep specs", f"--n {n}",
                        functools.partial(_sweep, "--param",
                                          "lift.coulomb_friction=uniform(1e3, 2e3)", "--n", n,
                                          isolated=big),
                        expect="error", names=("--n", " n ", " n,", "runs"), owner="surfaces",
                        heavy=big))
    out.append(Case("sweep specs", "a 1e4 x 1e4 grid",
                    functools.partial(_sweep, "--param", "lift.coulomb_friction=1e3:2e3:10000",
                                      "--param", "lift.viscous_friction=1e3:2e3:10000",
                                      isolated=True),
                    expect="error", names=("grid", "runs"), owner="surfaces", heavy=True))
    return out


# -- comparison tables (branch surfaces) -----------------------------------------------------
HEADER = "parameter,unit,identified,std_error,relative_std_error_percent,determined,identifiable"
ROWS = ["lift.leakage,m^3/(s Pa),2e-13,1e-14,5,true,true",
        "lift.coulomb_friction,N,300,10,3.3333333333333335,true,true"]


def _compare(*tables, labels=None) -> Outcome:
    folder = _tmp()
    args = []
    for k, rows in enumerate(tables):
        path = folder / f"t{k}.csv"
        path.write_text("\n".join(rows) + "\n")
        args.append(f"{(labels or ['a', 'b', 'c'])[k]}={path}")
    return cli("compare-identifications", *args, "--out", "cmp", cwd=folder,
               files=("cmp/*.csv", "cmp/*.md"))


def comparison_cases() -> list[Case]:
    good = [HEADER] + ROWS
    out = [Case("comparison tables", "two good tables",   # (writes nan where no truth is)
                functools.partial(_compare, good, good), expect="success", owner="surfaces")]
    cells = {"identified = nan": ROWS[0].replace("2e-13", "nan"),
             "identified = inf": ROWS[0].replace("2e-13", "inf"),
             "std_error = nan": ROWS[0].replace("1e-14", "nan"),
             "std_error = -1": ROWS[0].replace("1e-14", "-1"),
             "std_error = 1e300": ROWS[0].replace("1e-14", "1e300"),
             "determined = maybe": ROWS[0].replace("5,true", "5,maybe"),
             "a row cut short": ROWS[0].rsplit(",", 2)[0]}
    for label, row in cells.items():
        out.append(Case("comparison tables", label,
                        functools.partial(_compare, [HEADER, row, ROWS[1]], good),
                        expect="error", names=("line 2", "t0.csv"), owner="surfaces"))
    out += [Case("comparison tables", "a parameter twice",
                 functools.partial(_compare, [HEADER, ROWS[0], ROWS[0]], good),
                 expect="error", names=("twice", "lift.leakage"), owner="surfaces"),
            Case("comparison tables", "a label twice",
                 functools.partial(_compare, good, good, labels=["a", "a"]),
                 expect="error", names=("label", "'a'"), owner="surfaces"),
            Case("comparison tables", "no std_error column",
                 functools.partial(_compare, [HEADER.replace(",std_error", "")]
                                   + [r.replace(",1e-14", "").replace(",10,", ",") for r in ROWS],
                                   good),
                 expect="error", names=("std_error",), owner="surfaces"),
            Case("comparison tables", "a parameter of another model",
                 functools.partial(_compare, good, [HEADER, "boom.leakage,x,1,0.1,10,true,true"]),
                 names=("boom.leakage",), owner="surfaces")]
    return out


# -- drawing options (branch surfaces) -------------------------------------------------------
@functools.lru_cache(maxsize=1)
def _run_file() -> Path:
    import redyn
    r = redyn.simulate(_forging(), duration=0.5, output_period=0.05)
    path = _tmp() / "run.csv"
    r.to_csv(path)
    return path


def _animate(*args, edit=None, isolated=False) -> Outcome:
    folder = _tmp()
    path = folder / "run.csv"
    text = _run_file().read_text()
    if edit:
        lines = text.splitlines()
        i = next(k for k, line in enumerate(lines) if line[:1].isdigit()) + 3
        parts = lines[i].split(",")
        parts[2] = edit
        lines[i] = ",".join(parts)
        text = "\n".join(lines) + "\n"
    path.write_text(text)
    argv = ("animate", str(path), "--out", "a.gif", *args)
    return cli_subprocess(*argv, cwd=folder) if isolated else cli(*argv, cwd=folder)


def drawing_cases() -> list[Case]:
    out = [Case("drawing options", "--fps 2", functools.partial(_animate, "--fps", "2"),
                expect="success")]
    for opt, v in [("--fps", "inf"), ("--fps", "0"), ("--fps", "-1"), ("--fps", "nan"),
                   ("--speed", "inf"), ("--speed", "1e-300"), ("--speed", "0"),
                   ("--fps", "1e6"), ("--speed", "1e-6")]:
        big = v in ("1e6", "1e-6", "1e-300")      # (10⁵–10⁷ frames: under a memory limit)
        out.append(Case("drawing options", f"{opt} {v}",
                        functools.partial(_animate, opt, v, isolated=big), expect="error",
                        names=(opt.lstrip("-"),), owner="surfaces", heavy=big))
    for cell in ["nan", "inf", "1e300", "x"]:
        out.append(Case("drawing options", f"a run file cell {cell}",
                        functools.partial(_animate, edit=cell), expect="error",
                        names=("run.csv",), owner="surfaces"))
    for g in ["nan", "1e300", "-inf"]:
        out.append(Case("drawing options", f"workspace --ground {g}",
                        functools.partial(cli, "model", "workspace", "excavator", "--ground", g,
                                          "--out", "w.png", files=("*.csv",)),
                        expect="error", names=("ground",), owner="surfaces"))
    return out


# -- FMU names, start values and outputs (branch fmu) ----------------------------------------
def _fmu_named(name: str) -> Outcome:
    folder = _tmp()
    text = (DATA.parent.parent / "src/redyn/models/luffing_boom.toml").read_text()
    path = folder / "m.toml"
    path.write_text(text.replace('name = "luffing_boom"', f"name = {name!r}".replace("'", '"'),
                                 1))
    return cli("export", "fmu", str(path), "--out", "m.fmu", "--kind", "cs", cwd=folder)


def _fmu_out_below_a_file() -> Outcome:
    folder = _tmp()
    (folder / "file").write_text("x")
    return cli("export", "fmu", "luffing_boom", "--out", str(folder / "file" / "m.fmu"),
               cwd=folder)


def fmu_cases() -> list[Case]:
    out = [Case("fmu", "--out below an existing file", _fmu_out_below_a_file, expect="error",
                names=("file",), owner="fmu")]
    for name in ["test - rig 2", "a<b>&c", "../../x", "__x__", "é"]:
        out.append(Case("fmu", f"a model named {name!r}", functools.partial(_fmu_named, name),
                        names=("name",), owner="fmu", heavy=True))
    return out


# -- design limits and sizes (branches surfaces, control) -----------------------------------
def design_cases() -> list[Case]:
    def design(*args):
        return functools.partial(cli_subprocess, "design-experiment", "--out", "d", *args)
    out = []
    for args in [("--seed", "-1"), ("--voltage", "1e-9"), ("--duration", "1e6"),
                 ("--sample-period", "1e-9"), ("--levels", "10000"), ("--segment", "0"),
                 ("--sets", "0"), ("--stroke-margin", "nan"), ("--bandwidth", "inf"),
                 ("--pressure-floor", "2e7", "--pressure-ceiling", "1e6")]:
        option = args[0][2:]
        names = (option, option.replace("-", "_"), option.replace("-", " "), "pressure ceiling")
        out.append(Case("design limits", " ".join(args), design(*args),
                        expect="either" if args == ("--sets", "0") else "error",
                        names=names, owner="surfaces", heavy=True))
    return out


PERIOD = ("control-period", "control_period", "control period")


def size_cases() -> list[Case]:
    def sim(*args):
        return functools.partial(cli, "simulate", "--out", "o", *args, files=("*.csv",))

    def sub(*args):
        return functools.partial(cli_subprocess, *args)
    return [
        Case("cli sizes", "simulate --output-period 1e-9", sim("--output-period", "1e-9"),
             expect="error", names=("output-period", "output period", "samples")),
        Case("cli sizes", "simulate --duration 1e300", sim("--duration", "1e300"),
             expect="error", names=("duration",)),
        Case("cli sizes", "simulate --rtol 1e-300", sim("--rtol", "1e-300"), expect="error",
             names=("rtol",)),
        Case("cli sizes", "simulate --control-period 1e-9",
             sub("simulate", "--out", "o", "--controller", "pi", "--control-period", "1e-9"),
             expect="error", names=PERIOD, owner="control",
             heavy=True),
        Case("cli sizes", "simulate --control-period 1e-7",
             sub("simulate", "--out", "o", "--controller", "pi", "--control-period", "1e-7"),
             expect="error", names=PERIOD, owner="control",
             heavy=True),
        Case("cli sizes", "sweep --n 10000000 (subprocess)",
             sub("sweep", "--workers", "0", "--out", "o", "--param",
                 "lift.coulomb_friction=uniform(1e3, 2e3)", "--n", "10000000"),
             expect="error", names=("--n", " n ", " n,", "runs"), owner="surfaces", heavy=True),
        Case("cli sizes", "sweep --batch-size 0",
             sub("sweep", "--workers", "0", "--out", "o", "--duration", "0.05", "--param",
                 "lift.coulomb_friction=1e3:2e3:2", "--batch-size", "0"),
             expect="error", names=("batch-size", "batch_size", "batch size"), owner="surfaces",
             heavy=True),
    ]


# -- toggles and mid-run failures (this branch) ----------------------------------------------
@functools.lru_cache(maxsize=1)
def _crane_wide():
    import warnings

    import redyn
    path = _tmp() / "crane.toml"
    path.write_text(_crane_text().replace("range = [-100.0, -45.0]", "range = [-100.0, -40.0]"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return redyn.load_model(path)


def _from_actuator(theta2_deg: float, reference: float | None) -> Outcome:
    """to_actuator then from_actuator on the crane whose range holds the toggle: refused
    (ambiguous, or at the toggle), or without a reference the configuration itself, with
    one the configuration on the reference's side of the toggle (else: a wrong answer)."""
    def run():
        m = _crane_wide()
        q, qd = np.radians([30.0, theta2_deg]), np.array([0.1, 0.2])
        d, dd = m.to_actuator(q, qd)
        ref = None if reference is None else np.radians([30.0, reference])
        q1, qd1 = m.from_actuator(d, dd, reference=ref)
        toggle = m.toggles[0].value
        if not np.allclose(m.to_actuator(q1, qd1)[0], d, atol=1e-9):
            raise AssertionError(f"{np.degrees(q1)} deg does not reach d")
        if ref is None and not (np.allclose(q1, q, atol=1e-8) and np.allclose(qd1, qd)):
            raise AssertionError(f"the other branch: {np.degrees(q1)} deg for {theta2_deg}")
        if ref is not None and np.sign(q1[1] - toggle) != np.sign(ref[1] - toggle):
            raise AssertionError(f"{np.degrees(q1)} deg: not the reference's side")
        return q1, qd1
    return api(run)


def _mid_run(text: str) -> Outcome:
    def run():
        import redyn
        try:
            return redyn.simulate(_forging(), inputs={"lift": text}, duration=1.0).d
        except redyn.SimulationError as exc:
            r = exc.result
            if r is None or r.status != "failed" or not np.all(np.isfinite(r.d)):
                raise AssertionError("no partial result") from exc
            raise
    return api(run)


def core_cases() -> list[Case]:
    out = []
    rng = np.random.default_rng(23)
    angles = [-43.212, -44.0, -44.4, -45.625, -60.0, -99.0] + (
        list(rng.uniform(-100, -40, 40)) if LONG else [])
    for a in angles:
        for ref in (None, a + 0.3, a - 0.3):
            out.append(Case("toggles", f"theta2 = {a:.4g} deg, reference {ref}",
                            functools.partial(_from_actuator, float(a), ref),
                            names=("reference", "singular", "toggle")))
    for text in ["-4 + 1/(0.5 - t)", "-4 + sqrt(0.505 - t)", "-4 + log(0.5 - t)", "1/t",
                 "-4 + exp(1e3*t)", "-4 + 0*1/(t - 0.25)"]:
        out.append(Case("mid-run failures", f"lift = {text}", functools.partial(_mid_run, text),
                        names=("input 'lift'",)))
    return out


#: Cases known to be bad, by id: what they give (xfail, not strict). None: every case of
#: ``REDYN_FUZZ=long fuzz_report.py`` ends clean or in a correct success.
KNOWN_BAD: dict[str, str] = {}


def families() -> list[Case]:
    """Every case, family by family."""
    return (core_cases() + circuit_cases() + controller_cases() + sweep_cases()
            + comparison_cases() + drawing_cases() + fmu_cases() + size_cases() + design_cases())
