"""The C sources of an FMU: redyn codegen's model, the FMU's own functions, the FMI layer.

``fmu_sources(model, fmi_version, kind)`` returns the FMU's variable table and its
``sources/`` folder as {file name: text}:

    <base>.c, <base>.h        ``redyn codegen`` (export.c): eq. 33, its Jacobian, the BDF step
    redyn_fmu_model.h, .c     generated here: sizes, value references, parameter rules,
                              start values, and rest/outputs/jacobian (``functions.py``)
    redyn_fmu.h, redyn_*.c    the FMI-version-independent core (static, c/, ``CORE_*``),
                              one concept a file (redyn_fmu.c lists them)
    fmi2.c or fmi3*.c         the FMI layer (static, c/, ``LAYER_*``), with the standard's
                              headers

Everything depends on libm only. The token (FMI 2.0 guid, 3.0 instantiationToken) is a
hash of the sources and the variable table, so a changed model gets a new one.
"""

from __future__ import annotations

import hashlib
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from redyn.export.c import c_identifier, export_c, exported_functions
from redyn.export.fmu.functions import fmu_functions
from redyn.export.fmu.carry import carried_step
from redyn.export.fmu.initial import initial_mode, stroke_texts
from redyn.export.fmu.model_description import event_indicators
from redyn.export.fmu.variables import RTOL_RANGE, RULES, Interface, fmu_interface
from redyn.mechanics.model import Model
from redyn.native.cache import c_source
from redyn.plant.brake_events import ENGAGE_MARGIN, EVENT_TOLERANCE, speed_row
from redyn.plant.simulator import MAX_STEPS

C_DIR = Path(__file__).with_name("c")
FMI_HEADERS = Path(__file__).parent.parent / "fmi"
HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
           3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
PREFIX = "redyn"               # of every C name of the model (export_c's prefix)
EQUILIBRIUM_TOL = 1e-6         # residual |Jᵀ f − G| / max(1, |G|), as HydraulicSystem.equilibrium
_TOKEN = "@REDYN_FMU_TOKEN@"
#: The files of c/: the core's and each FMI version's layer over it (the .c files in build
#: order); every file of c/ is in one of them (tests/test_fmu.py).
CORE_HEADERS = ("redyn_fmu.h", "redyn_core.h")
CORE_SOURCES = ("redyn_fmu.c", "redyn_initial.c", "redyn_values.c", "redyn_exchange.c",
                "redyn_step.c", "redyn_brake.c", "redyn_state.c")
LAYER_HEADERS = {2: (), 3: ("fmi3_instance.h",)}
LAYER_SOURCES = {2: ("fmi2.c",), 3: ("fmi3.c", "fmi3_absent.c")}


@dataclass(frozen=True)
class FmuSources:
    """The generated FMU: its variables, token, model identifier and sources/ files
    ({name: text}; ``compile``: the .c files, in build order)."""

    interface: Interface
    token: str
    model_identifier: str
    files: dict[str, str]
    compile: tuple[str, ...]


def fmu_sources(model: Model, fmi_version: int, kind: str, exported=None) -> FmuSources:
    """Every source file of the FMU of ``model`` (FMI ``fmi_version`` 2 or 3, ``kind``
    "cs", "me" or "both"). ``exported``: ``exported_functions(model, PREFIX)`` if the
    caller has it already (its HydraulicSystem must not be None)."""
    exported = exported or exported_functions(model, PREFIX)
    system = exported[2]
    identifier = c_identifier(model.name)
    functions = fmu_functions(system, f"{identifier}_fmu")
    interface = fmu_interface(functions, kind, fmi_version)
    with tempfile.TemporaryDirectory() as tmp:
        c_path, h_path = export_c(model, tmp, prefix=PREFIX, exported=exported)
        files = {c_path.name: c_path.read_text(), h_path.name: h_path.read_text()}
    base = c_path.stem
    files["redyn_fmu_step.c"], carry_doubles = carried_step(system, f"{identifier}_fmu_step")
    files["redyn_fmu_model.h"] = _model_header(interface, functions, system, carry_doubles)
    files["redyn_fmu_model.c"] = _model_source(interface, functions, base, h_path.name,
                                               identifier)
    layer = LAYER_SOURCES[fmi_version]
    for name in (*CORE_HEADERS, *LAYER_HEADERS[fmi_version], *layer, *CORE_SOURCES):
        files[name] = (C_DIR / name).read_text()
    for name in HEADERS[fmi_version]:
        files[name] = (FMI_HEADERS / name).read_text()
    digest = hashlib.sha256(repr((fmi_version, kind, interface)).encode())
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name].encode())
    token = "{" + str(uuid.UUID(digest.hexdigest()[:32])) + "}"
    files = {k: v.replace(_TOKEN, token) for k, v in files.items()}
    order = (*layer, *CORE_SOURCES, "redyn_fmu_model.c", "redyn_fmu_step.c", c_path.name)
    return FmuSources(interface, token, identifier, files, order)


def _c_string(text: str) -> str:
    """``text`` as a C string literal: printable ASCII as itself (but \\, ", ? escaped,
    no trigraph), every other byte of its UTF-8 as an octal escape."""
    out = []
    for byte in str(text).encode("utf-8"):
        ch = chr(byte)
        out.append("\\" + ch if ch in '\\"?' else ch if 32 <= byte < 127 else f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def _c_numbers(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def _model_header(interface: Interface, functions, system, carry_doubles: int) -> str:
    """redyn_fmu_model.h: what the core needs to know of this model."""
    names = system.parameter_names
    n, m, nz = system.model.n, system.n_act, system.n_z
    vr = interface.first
    rtol = interface.co_simulation
    given = initial_mode(system) == "given"
    has_ps = any(v.name == "initial.p_supply" for v in interface.variables)
    exp = system.model.mechanism.experiment
    absent = len(interface.variables)          # a value reference no variable has
    defines = [
        ("RF_MODEL_NAME", _c_string(interface.model_name)), ("RF_TOKEN", f'"{_TOKEN}"'),
        ("RF_HAS_ME", int(interface.model_exchange)), ("RF_HAS_CS", int(interface.co_simulation)),
        ("RF_HAS_RTOL", int(rtol)),
        ("RF_N_Z", nz), ("RF_N_U", m), ("RF_N_Y", functions.n_y), ("RF_N_P", len(names)),
        ("RF_N_Q", n), ("RF_N_ACT", m), ("RF_N_JAC", "((RF_N_Z + RF_N_Y) * (RF_N_Z + RF_N_U))"),
        ("RF_N_MARGINS", functions.margins.numel_out(0)), ("RF_CARRY_DOUBLES", carry_doubles),
        ("RF_N_STROKES", functions.initial.numel_out(7) // 3),
        ("RF_GIVEN", int(given)), ("RF_HAS_PS", int(has_ps)),
        ("RF_PS0_GIVEN", int(has_ps and exp is not None
                             and exp.initial_supply_pressure is not None)),
        ("RF_P_TANK", names.index("tank_pressure")),
        ("RF_VR_TIME", vr("time")), ("RF_VR_U", vr("input")), ("RF_VR_Y", vr("output")),
        ("RF_VR_P", vr("parameter")), ("RF_VR_Q0", vr("initial")),
        ("RF_VR_QDOT0", vr("initial") + n if given else absent),
        ("RF_VR_PCAP0", vr("initial") + 2 * n if given else absent),
        ("RF_VR_PROD0", vr("initial") + (2 * n + m if given else n)),
        ("RF_VR_PS0", vr("initial") + (2 * n + 2 * m if given else n + m) if has_ps else absent),
        ("RF_VR_RTOL", vr("rtol") if rtol else absent),
        ("RF_VR_Z", vr("state")), ("RF_VR_DZ", vr("derivative")),
        ("RF_N_VR", len(interface.variables)),
        ("RF_DEFAULT_RTOL", "1e-6"), ("RF_MAX_STEPS", f"{MAX_STEPS}L"),
        ("RF_MIN_RTOL", repr(float(RTOL_RANGE[0]))), ("RF_MAX_RTOL", repr(float(RTOL_RANGE[1]))),
        ("RF_EQUILIBRIUM_TOL", repr(EQUILIBRIUM_TOL)),
        ("RF_VR_BRAKE", vr("brake") if interface.group("brake") else absent),
        ("RF_N_EVENTS", event_indicators(interface)),
        ("RF_VR_EVENTS", vr("indicator") if interface.group("indicator") else absent),
        ("RF_N_EVENT_VARS", len(interface.group("indicator")))] + _brake_defines(system)
    lines = ["/* redyn_fmu_model.h: the model behind this FMU, for the core (redyn_fmu.c).",
             f" * Generated by redyn for {_c_comment(interface.model_name)}; do not edit. SI "
             "units. */",
             "#ifndef REDYN_FMU_MODEL_H", "#define REDYN_FMU_MODEL_H", ""]
    lines += [f"#define {k} {v}" for k, v in defines]
    lines += ["",
              "/* Names of the variables by value reference; start values and the admissible",
              " * range [min, max] of each parameter (as declared), its rule in words. */",
              "extern const char* const rf_names[RF_N_VR];",
              "extern const double rf_p_start[RF_N_P], rf_p_min[RF_N_P], rf_p_max[RF_N_P];",
              "extern const char* const rf_p_need[RF_N_P];",
              "extern const double rf_q0_start[RF_N_Q];       /* rad */",
              "extern const double rf_qdot0_start[RF_N_Q];    /* rad/s (RF_GIVEN) */",
              "extern const double rf_pcap0_start[RF_N_ACT];  /* Pa (RF_GIVEN) */",
              "extern const double rf_prod0_start[RF_N_ACT];  /* Pa */",
              "extern const double rf_ps0_start;              /* Pa (RF_HAS_PS) */",
              "extern const char* const rf_actuator_names[RF_N_ACT];",
              "/* The cylinders whose strokes the initial state must respect (a rack's, a",
              " * two-cylinder slew's too, plant/rest.py strokes): the words naming each. */",
              "extern const char* const rf_stroke_text[RF_N_STROKES];",
              "extern const double rf_z_nominal[RF_N_Z];  /* the states' scales (m, 0.1 m/s, MPa) */",
              "/* The rules between parameters: margin k > 0 (strict) or >= 0, in words. */",
              "extern const char* const rf_margin_text[RF_N_MARGINS];",
              "extern const int rf_margin_strict[RF_N_MARGINS];",
              "",
              "/* The model. Each returns 0 on success, else non-zero (not finite, or a failed",
              " * integration: rf_model_step returns the BDF's status, see <base>.h). */",
              "int rf_model_rhs(const double z[], const double u[], const double p[], double zdot[]);",
              "int rf_model_outputs(const double z[], const double u[], const double p[], double y[]);",
              "/* jac: d[zdot; y]/d[z; u], (RF_N_Z + RF_N_Y) x (RF_N_Z + RF_N_U), column-major */",
              "int rf_model_jacobian(const double z[], const double u[], const double p[], double jac[]);",
              "/* The initial state (initial.py): from q (rad), qdot (rad/s), p_cap, p_rod, p_s",
              " * (Pa) and p: z, d (m), the cap pressures used (Pa), the residual |J^T f - G| and",
              " * max(1, |G|) (N m) of the static balance, the supply's highest pressure and its",
              " * pressure at rest (Pa), strokes[3 RF_N_STROKES]: the cylinders' lengths x, then",
              " * their strokes' lower and upper ends (m). */",
              "int rf_model_initial(const double q[], const double qdot[], const double p_cap[],",
              "                     const double p_rod[], const double* p_s, const double p[],",
              "                     double z[], double d[], double p_cap_used[], double* residual,",
              "                     double* scale, double* highest, double* rest,",
              "                     double strokes[]);",
              "int rf_model_margins(const double p[], double margins[]);",
              "/* The swing brake's signals (RF_BRAKE): x_v, slew speed (rad/s), torque needed",
              " * to hold and its gain (N m, rad/s2 per N m), the lock's impulse (RF_N_Z). */",
              "int rf_model_brake(const double z[], const double u[], const double p[], double s[]);",
              "/* z advanced from t by h s with u held, by redyn's BDF carried across calls in",
              " * carry[RF_CARRY_DOUBLES] (restart: begin afresh at (t, z)); 0 or the BDF's",
              " * failure (1 too many steps, 2 step size below its minimum, 3 not finite, 4",
              " * invalid input). redyn_fmu_step.c. */",
              "int rf_model_carried_step(double carry[], int restart, double t, double z[],",
              "                          const double u[], const double p[], double h, double rtol,",
              "                          long max_steps);",
              "", "#endif /* REDYN_FMU_MODEL_H */", ""]
    return "\n".join(lines)


def _brake_defines(system) -> list[tuple[str, object]]:
    """The swing brake's switching rule for the core (plant/brake_events.py): where its
    parameters lie in p, the slew speed in z; RF_BRAKE 0 without a brake."""
    i = system.brake_drive
    if i is None:
        return [("RF_BRAKE", 0), ("RF_P_BRAKE_LOCKED", 0), ("RF_P_BRAKE_TORQUE", 0),
                ("RF_P_BRAKE_RELEASE", 0), ("RF_P_BRAKE_SPEED", 0), ("RF_BRAKE_V_ROW", 0)]
    at = lambda k: system.parameter_names.index(f"{system.actuator_names[i]}.{k}")  # noqa: E731
    return [("RF_BRAKE", 1), ("RF_P_BRAKE_LOCKED", at("brake_locked")),
            ("RF_P_BRAKE_TORQUE", at("brake_torque")),
            ("RF_P_BRAKE_RELEASE", at("brake_release")),
            ("RF_P_BRAKE_SPEED", at("brake_engage_speed")),
            ("RF_BRAKE_V_ROW", speed_row(system)),
            ("RF_BRAKE_TOL", repr(EVENT_TOLERANCE)), ("RF_ENGAGE_MARGIN", repr(ENGAGE_MARGIN))]


def _c_comment(text: str) -> str:
    """``text`` quoted for a C comment (no comment delimiter inside)."""
    return "'" + str(text).replace("*/", "* /").replace("/*", "/ *") + "'"


def _call(f: ca.Function, name: str, params: str, args: list[str], results: list[str],
          check: int = 0) -> str:
    """A C function ``name(params)`` calling the CasADi-generated ``f`` on stack work."""
    raw = f.name()
    body = [f"int {name}({params}) {{",
            f"  const casadi_real* arg[{max(f.sz_arg(), len(args)) + 1}];",
            f"  casadi_real* res[{max(f.sz_res(), len(results)) + 1}];",
            f"  casadi_int iw[{f.sz_iw() + 1}];",
            f"  casadi_real w[{f.sz_w() + 1}];"]
    body += [f"  arg[{i}] = {a};" for i, a in enumerate(args)]
    body += [f"  res[{i}] = {r};" for i, r in enumerate(results)]
    body.append(f"  if ({raw}(arg, res, iw, w, 0) != 0) return 1;")
    if check:
        body.append(f"  return rf_all_finite({results[0]}, {check}) ? 0 : 2;")
    else:
        body.append("  return 0;")
    return "\n".join(body + ["}", ""])


def _model_source(interface: Interface, functions, base: str, header: str,
                  identifier: str) -> str:
    """redyn_fmu_model.c: the tables and the model functions of redyn_fmu_model.h."""
    system = functions.system
    casadi_text = c_source([functions.initial, functions.margins, functions.outputs,
                            functions.jacobian] + ([functions.brake] if functions.brake else []),
                           f"{identifier}_fmu_functions")
    brake = (_call(functions.brake, "rf_model_brake",
                   "const double z[], const double u[], const double p[], double s[]",
                   ["z", "u", "p"], ["s"], check=functions.brake.numel_out(0))
             if functions.brake else
             "int rf_model_brake(const double z[], const double u[], const double p[], "
             "double s[]) {\n  (void)z, (void)u, (void)p, (void)s;\n  return 1;\n}\n")
    rules = functions.rules or ()
    texts = [r.text for r in rules] or [""]
    strict = [int(r.strict) for r in rules] or [1]
    parts = [(f"/* redyn_fmu_model.c: {_c_comment(system.model.name)} for the FMU core. "
              "Generated by redyn; do not edit. */"),
             casadi_text,
             "/* ---- the model behind the FMU (redyn) ---- */",
             '#include <float.h>', '#include <math.h>', '#include "redyn_fmu_model.h"',
             f'#include "{header}"', "",
             "static int rf_all_finite(const double* x, int n) {", "  int i;",
             "  for (i = 0; i < n; ++i) if (!isfinite(x[i])) return 0;", "  return 1;", "}", "",
             (f"const char* const rf_actuator_names[RF_N_ACT] = "
              f"{{{', '.join(_c_string(a) for a in system.actuator_names)}}};"),
             # (a swing motor's slew turns without a stroke, as simulate's)
             "const char* const rf_stroke_text[RF_N_STROKES] = {"
             + ", ".join(_c_string(t) for t in stroke_texts(system)) + "};",
             "const char* const rf_margin_text[RF_N_MARGINS] = {"
             + ", ".join(_c_string(t) for t in texts) + "};",
             "const int rf_margin_strict[RF_N_MARGINS] = {" + ", ".join(map(str, strict)) + "};",
             _variable_tables(interface),
             "int rf_model_rhs(const double z[], const double u[], const double p[], double zdot[]) {",
             f"  return {base}_rhs(0.0, z, u, p, zdot);", "}", "",
             _call(functions.outputs, "rf_model_outputs",
                   "const double z[], const double u[], const double p[], double y[]",
                   ["z", "u", "p"], ["y"]),
             _call(functions.jacobian, "rf_model_jacobian",
                   "const double z[], const double u[], const double p[], double jac[]",
                   ["z", "u", "p"], ["jac"], check=functions.jacobian.numel_out(0)),
             _call(functions.margins, "rf_model_margins", "const double p[], double margins[]",
                   ["p"], ["margins"], check=functions.margins.numel_out(0)),
             _call(functions.initial, "rf_model_initial",
                   "const double q[], const double qdot[], const double p_cap[],\n"
                   "                     const double p_rod[], const double* p_s, "
                   "const double p[],\n"
                   "                     double z[], double d[], double p_cap_used[], "
                   "double* residual,\n"
                   "                     double* scale, double* highest, double* rest,\n"
                   "                     double strokes[]",
                   ["q", "qdot", "p_cap", "p_rod", "p_s", "p"],
                   ["z", "d", "p_cap_used", "residual", "scale", "highest", "rest",
                    "strokes"]),
             brake]
    return "\n".join(parts)


def _c_bound(x, sign: str = "") -> str:
    """A declared bound as C (None: unbounded, ``sign`` "-" for a lower bound)."""
    return f"{sign}DBL_MAX" if x is None else repr(float(x))


def _variable_tables(interface: Interface) -> str:
    """The C tables of the variable table: names, start values, ranges, nominals."""
    params = interface.group("parameter")
    group = lambda prefix: [v.start for v in interface.group("initial")   # noqa: E731
                            if v.name.startswith(prefix)]
    q0, prod0 = group("initial.q_"), group("initial.p_rod_")
    qdot0 = group("initial.qdot_") or [0.0] * len(q0)
    pcap0 = group("initial.p_cap_") or [0.0] * len(prod0)
    ps0 = group("initial.p_supply") or [0.0]
    return "\n".join([
        "const char* const rf_names[RF_N_VR] = {"
        + ", ".join(_c_string(v.name) for v in interface.variables) + "};",
        f"const double rf_p_start[RF_N_P] = {_c_numbers(v.start for v in params)};",
        "const double rf_p_min[RF_N_P] = {" + ", ".join(
            _c_bound(v.minimum, "-") for v in params) + "};",
        "const double rf_p_max[RF_N_P] = {" + ", ".join(
            _c_bound(v.maximum) for v in params) + "};",
        "const char* const rf_p_need[RF_N_P] = {" + ", ".join(
            _c_string(RULES[r][2]) for r in interface.parameter_rules) + "};",
        f"const double rf_q0_start[RF_N_Q] = {_c_numbers(q0)};",
        f"const double rf_qdot0_start[RF_N_Q] = {_c_numbers(qdot0)};",
        f"const double rf_pcap0_start[RF_N_ACT] = {_c_numbers(pcap0)};",
        f"const double rf_prod0_start[RF_N_ACT] = {_c_numbers(prod0)};",
        f"const double rf_ps0_start = {ps0[0]!r};",
        (f"const double rf_z_nominal[RF_N_Z] = "
         f"{_c_numbers(v.nominal for v in interface.group('state'))};"),
        ""])
