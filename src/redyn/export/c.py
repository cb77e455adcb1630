"""Exporting a machine's closed-form model as self-contained C for controllers.

``export_c(model, out_dir)`` writes ``<prefix>_<model>.c`` and ``<prefix>_<model>.h``: the
CasADi-generated code of every function a controller or an observer needs (it depends on
libm only), and a documented convenience API of plain-array wrappers over it::

    int redyn_forging_manipulator_M(const double q[2], double M[4]);

Every array is dense and column-major, as in CasADi: entry (i, j) of an r x c matrix is
``A[i + r*j]``. The functions, with n coordinates, m cylinders, n_z states, n_p parameters:

    M(q) -> M (n, n)                  Cqd(q, qdot) -> C qdot (n)     G(q) -> G (n)
    joint_space(q, qdot) -> M, C qdot, G
    J(q) -> J (m, n)                  H(q) -> [H_1 ... H_m] (n, n*m)  q_to_d(q) -> d (m)
    forward_dynamics(q, qdot, f) -> qddot (n)
    d_to_q(d) -> q (n)      D_d(d) -> D_d (m, m)
    Cd_dd(d, ddot) -> C_d ddot (m)               G_d(d) -> G_d (m)
    rhs(t, z, u, p) -> zdot (n_z)     jac_rhs(t, z, u, p) -> dzdot/dz (n_z, n_z)
    rhs_nominal(t, z, u), jac_rhs_nominal(t, z, u): the same with the model's parameters
    step(z, u, p, dt, rtol, max_steps): z advanced by dt with u held, by redyn's BDF

The actuator-space functions exist for fully actuated machines only; the state-space
functions for machines with a [hydraulics] section only. The header says which are left
out and why. Each raw CasADi function is exported as ``<prefix>_<model>_<fn>_casadi``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from redyn.errors import RedynError, refuse_existing
from redyn.io.files import write_text
from redyn.mechanics.model import Model
from redyn.native.cache import c_source
from redyn.plant.compile import NEWTON_TOL, Plant, state_scale


def c_identifier(text: str) -> str:
    """``text`` as a C identifier that CasADi also accepts in a function name: each run
    of characters other than ASCII letters and digits becomes one '_', none at either
    end; "model" if nothing is left, an 'm' before a leading digit ("test - rig 2" ->
    "test_rig_2", "../../x" -> "x")."""
    out = re.sub(r"[^A-Za-z0-9]+", "_", str(text)).strip("_")
    return "model" if not out else f"m{out}" if out[0].isdigit() else out


def _base(model: Model, prefix: str) -> str:
    """``<prefix>_<model>``: the stem of the file names and of every exported C name."""
    return f"{c_identifier(prefix)}_{c_identifier(model.name)}"


# ------------------------------------------------------------------------- the function table

@dataclass(frozen=True)
class Arg:
    """One array argument of an exported function: name, size, unit and meaning."""

    name: str
    shape: tuple[int, int]
    unit: str
    doc: str

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]


@dataclass(frozen=True)
class Exported:
    """One exported function: its CasADi Function and documented arguments."""

    short: str
    doc: str
    inputs: tuple[Arg, ...]
    outputs: tuple[Arg, ...]
    function: ca.Function
    scalar_inputs: tuple[str, ...] = ()   # passed by value in the convenience wrapper


def _fn(base: str, short: str, doc: str, inputs, outputs, scalars=()) -> Exported:
    """Build the CasADi function ``<base>_<short>_casadi`` with dense outputs."""
    f = ca.Function(f"{base}_{short}_casadi", [sym for _, sym in inputs],
                    [ca.densify(expr) for _, expr in outputs],
                    [a.name for a, _ in inputs], [a.name for a, _ in outputs])
    return Exported(short, doc, tuple(a for a, _ in inputs), tuple(a for a, _ in outputs), f,
                    tuple(scalars))


def _system(model: Model):
    """The HydraulicSystem of the model (default coordinates), or (None, reason)."""
    from redyn.plant.system import HydraulicSystem  # late: system imports model

    try:
        return HydraulicSystem(model), ""
    except RedynError as exc:
        return None, str(exc)


def _on(expr, sy, s):
    """expr of the system's mechanics (sy) in the model's symbols q, q̇, f (s)."""
    return ca.substitute([expr], [sy.q, sy.qdot, sy.f], [s.q, s.qdot, s.f])[0]


def exported_functions(model: Model, prefix: str = "redyn"):
    """(functions, omitted, system): the exported functions, {group: reason} left out, and
    the HydraulicSystem whose rhs is exported (or None)."""
    s, n, m = model.symbolic, model.n, model.n_act
    base = _base(model, prefix)
    q = (Arg("q", (n, 1), "rad", "joint coordinates " + ", ".join(model.coordinate_names)), s.q)
    qd = (Arg("qdot", (n, 1), "rad/s", "joint rates"), s.qdot)
    f = (Arg("f", (m, 1), "N", "cylinder forces, positive extending"), s.f)
    d = (Arg("d", (m, 1), "m", "cylinder lengths (pin to pin) " + ", ".join(model.actuator_names)),
         s.d_sym)
    dd = (Arg("ddot", (m, 1), "m/s", "cylinder velocities"), s.ddot_sym)
    out = [
        _fn(base, "M", "Joint-space mass matrix M(q) of M qddot + C qdot + G = J^T f (eq. 12).",
            [q], [(Arg("M", (n, n), "kg m^2", "mass matrix, symmetric positive definite"), s.M)]),
        _fn(base, "Cqd", "Velocity term C(q, qdot) qdot of eq. 12.", [q, qd],
            [(Arg("Cqd", (n, 1), "N m", "Coriolis and centrifugal terms C qdot"), s.Cqd)]),
        _fn(base, "G", "Gravity term G(q) of eq. 12.", [q],
            [(Arg("G", (n, 1), "N m", "gravity torques"), s.G)]),
        _fn(base, "joint_space", "M, C qdot and G of eq. 12 in one call.", [q, qd],
            [(Arg("M", (n, n), "kg m^2", "mass matrix"), s.M),
             (Arg("Cqd", (n, 1), "N m", "C qdot"), s.Cqd),
             (Arg("G", (n, 1), "N m", "G"), s.G)]),
        _fn(base, "J", "Jacobian J(q) = dd/dq of the cylinder lengths: ddot = J qdot.", [q],
            [(Arg("J", (m, n), "m/rad", "row k: cylinder k"), s.J)]),
        _fn(base, "H", "Hessians of the cylinder lengths: dddot_k = J_k qddot + qdot^T H_k qdot.",
            [q], [(Arg("H", (n, n * m), "m/rad^2",
                       "[H_1 H_2 ... H_m] side by side: H_k(i, j) = H[i + n*j + n*n*k]; each "
                       "H_k symmetric"), ca.horzcat(*s.H) if s.H else ca.SX(n, 0))]),
        _fn(base, "q_to_d", "Cylinder lengths d(q) (position map q -> d).", [q],
            [(Arg("d", (m, 1), "m", "cylinder lengths"), s.d)]),
        _fn(base, "forward_dynamics", "qddot = M^-1 (J^T f - C qdot - G) (eq. 12).", [q, qd, f],
            [(Arg("qddot", (n, 1), "rad/s^2", "joint accelerations"), s.qddot)]),
    ]
    omitted = {}
    if model.fully_actuated:
        for expr in (s.D_d, s.G_d):
            assert not ca.depends_on(expr, s.ddot_sym)
        out += [
            _fn(base, "d_to_q", "Joint coordinates q(d) in closed form (position map d -> q, the "
                "branch of the reference configuration).", [d],
                [(Arg("q", (n, 1), "rad", "joint coordinates"), s.q_of_d)]),
            _fn(base, "D_d", "Actuator-space mass matrix D_d(d) of D_d dddot + C_d ddot + G_d = f "
                "(eq. 15).", [d], [(Arg("D_d", (m, m), "kg", "symmetric positive definite"),
                                    s.D_d)]),
            _fn(base, "Cd_dd", "Actuator-space velocity term C_d(d, ddot) ddot (eq. 15).", [d, dd],
                [(Arg("Cd_dd", (m, 1), "N", "C_d ddot"), s.Cd_dd)]),
            _fn(base, "G_d", "Actuator-space gravity term G_d(d) (eq. 15).", [d],
                [(Arg("G_d", (m, 1), "N", "gravity forces on the cylinders"), s.G_d)]),
        ]
    else:
        omitted["actuator space (d_to_q, D_d, Cd_dd, G_d)"] = s.inverse_reason

    system, reason = _system(model)
    if system is None:
        omitted["state space (rhs, jac_rhs)"] = reason
    else:
        nz, npar = system.n_z, len(system.parameter_names)
        t = (Arg("t", (1, 1), "s", "time (the model is autonomous; any value)"), system.t)
        z = (Arg("z", (nz, 1), "SI", "state, see the state table"), system.z)
        u = (Arg("u", (m, 1), "V", "valve input voltages, one per cylinder"), system.u)
        p = (Arg("p", (npar, 1), "SI", "hydraulic and inertial parameters, see the parameter "
                 "table"),
             system.p)
        zdot = system.rhs(system.t, system.z, system.u, system.p)
        jac = system.jacobian(system.t, system.z, system.u, system.p)
        p0 = ca.DM(system.parameter_vector())
        nominal = lambda e: ca.substitute(e, system.p, p0)  # noqa: E731
        sy = system.symbolic          # the mechanics on p's masses, coms and inertias
        out += [
            _fn(base, "joint_space_p", "M, C qdot and G of eq. 12 at the parameters p (its "
                "inertial entries: masses, coms, inertias, payload).", [q, qd, p],
                [(Arg("M", (n, n), "kg m^2", "mass matrix"), _on(sy.M, sy, s)),
                 (Arg("Cqd", (n, 1), "N m", "C qdot"), _on(sy.Cqd, sy, s)),
                 (Arg("G", (n, 1), "N m", "G"), _on(sy.G, sy, s))]),
            _fn(base, "forward_dynamics_p", "qddot = M^-1 (J^T f - C qdot - G) (eq. 12) at the "
                "parameters p.", [q, qd, f, p],
                [(Arg("qddot", (n, 1), "rad/s^2", "joint accelerations"),
                  _on(sy.qddot, sy, s))]),
        ]
        zd = Arg("zdot", (nz, 1), "SI/s", "state derivative")
        jz = Arg("dzdot_dz", (nz, nz), "SI/(s SI)", "exact Jacobian of zdot w.r.t. z")
        out += [
            _fn(base, "rhs", "State-space right-hand side zdot = F(t, z, u, p) (eq. 33).",
                [t, z, u, p], [(zd, zdot)], ("t",)),
            _fn(base, "jac_rhs", "Jacobian dF/dz of the right-hand side (eq. 33).",
                [t, z, u, p], [(jz, jac)], ("t",)),
            _fn(base, "rhs_nominal", "zdot = F(t, z, u, p_nominal): rhs with the model's "
                "parameters baked in.", [t, z, u], [(zd, nominal(zdot))], ("t",)),
            _fn(base, "jac_rhs_nominal", "dF/dz at the model's parameters.", [t, z, u],
                [(jz, nominal(jac))], ("t",)),
        ]
    return out, omitted, system


# ------------------------------------------------------------------------------- the C text

def _c_array(values, per_line: int = 4) -> str:
    items = [repr(float(v)) for v in values]
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return "{\n  " + ",\n  ".join(lines) + "\n}"


def _c_strings(values) -> str:
    return "{" + ", ".join('"' + str(v).replace('"', "'") + '"' for v in values) + "}"


def _prototype(base: str, e: Exported) -> str:
    params = []
    for a in e.inputs:
        params.append(f"double {a.name}" if a.name in e.scalar_inputs
                      else f"const double {a.name}[{a.size}]")
    params += [f"double {a.name}[{a.size}]" for a in e.outputs]
    return f"int {base}_{e.short}({', '.join(params)})"


def _layout(a: Arg) -> str:
    r, c = a.shape
    if c == 1:
        return f"[{r}]"
    return f"[{r * c}] = ({r} x {c}) column-major, (i, j) at [i + {r}*j]"


def _state_unit(name: str) -> str:
    for start, unit in (("ddot_", "m/s"), ("d_", "m"), ("p_cap_", "Pa"), ("p_rod_", "Pa"),
                        ("x_v_", "-"), ("v_v_", "1/s"), ("p_supply", "Pa")):
        if name.startswith(start):
            return unit
    return "rad/s" if name.endswith("_dot") else "rad"


def _doc_block(e: Exported) -> str:
    lines = [e.doc]
    for kind, args in (("in ", e.inputs), ("out", e.outputs)):
        for a in args:
            shape = "scalar" if a.name in e.scalar_inputs else _layout(a)
            lines.append(f"  {kind} {a.name} {shape} ({a.unit}): {a.doc}")
    return "/* " + "\n * ".join(lines) + "\n */"


def _wrapper(base: str, e: Exported) -> str:
    raw = e.function.name()
    body = [_prototype(base, e) + " {",
            f"  const casadi_real* arg[{raw}_SZ_ARG + 1];",
            f"  casadi_real* res[{raw}_SZ_RES + 1];",
            f"  casadi_int iw[{raw}_SZ_IW + 1];",
            f"  casadi_real w[{raw}_SZ_W + 1];"]
    for i, a in enumerate(e.inputs):
        body.append(f"  arg[{i}] = {'&' if a.name in e.scalar_inputs else ''}{a.name};")
    for i, a in enumerate(e.outputs):
        body.append(f"  res[{i}] = {a.name};")
    body.append(f"  if ({raw}(arg, res, iw, w, 0) != 0) return 1;")
    checks = " && ".join(f"{base}_all_finite({a.name}, {a.size})" for a in e.outputs)
    body += [f"  return ({checks}) ? 0 : 2;", "}"]
    return "\n".join(body)


def _tables(model: Model, system) -> list[str]:
    mech = model.mechanism
    sliders = any(c.unit == "m" for c in mech.coordinates)
    lines = [f"Joint coordinates q ({'rad; m for a slider' if sliders else 'rad'}):"]
    for i, c in enumerate(mech.coordinates):
        lines.append(f"  q[{i}] {c.name} [{c.unit}]: {c.description} (range "
                     f"[{c.display(c.lower):g}, {c.display(c.upper):g}] {c.display_unit})")
    lines.append("Actuators (index k of d, f, u, rows of J):")
    for k, (name, act) in enumerate(mech.actuators.items()):
        if name in mech.cylinders:
            lines.append(f"  {k} {name}: d in [{act.s_min:g}, {act.s_min + act.stroke:g}] m")
        else:
            lines.append(f"  {k} {name}: swing drive, d = the slew angle "
                         f"{mech.coordinates[act.coordinate].name} (rad), f = its torque (N m)")
    if system is not None:
        from redyn.plant.system import UNITS

        lines.append(f"State z ({system.coordinates} coordinates), n_z = {system.n_z}:")
        for i, name in enumerate(system.state_names()):
            lines.append(f"  z[{i}] {name} [{_state_unit(name)}]")
        lines.append("Parameter vector p (nominal values of the model file):")
        pv = system.parameter_vector()
        for i, name in enumerate(system.parameter_names):
            lines.append(f"  p[{i}] {name} = {pv[i]:.10g} "
                         f"[{UNITS.get(name.split('.')[-1], '-')}]")
    return lines


def _header(model: Model, base: str, functions, omitted, system, cg_header: str,
            file_name: str) -> str:
    from redyn import __version__

    n, m = model.n, model.n_act
    guard = f"{base.upper()}_H"
    intro = [f"{file_name}: closed-form dynamic model of '{model.name}'",
             f"({model.mechanism.title}).",
             f"Generated by redyn {__version__} with CasADi {ca.__version__}; depends on libm "
             "only. Do not edit.",
             "",
             "Conventions: SI units, angles in rad. Every array is dense; matrices are "
             "column-major (as CasADi):",
             "entry (i, j) of an r x c matrix A is A[i + r*j]. The wrappers below hold their "
             "work arrays on the stack: they are reentrant and thread-safe.",
             "Every wrapper returns 0 on success, 1 if the CasADi evaluation failed and 2 if an "
             "output is not finite",
             "(a singular or unreachable configuration; the outputs are written anyway).",
             f"n = {n} coordinates, m = {m} cylinders.", ""]
    intro += _tables(model, system)
    if omitted:
        intro.append("")
        intro.append("Not exported for this machine:")
        for what, why in omitted.items():
            intro.append(f"  {what}: {why}")
    intro += ["", "Each wrapper <name> calls the CasADi-generated function <name>_casadi "
              "(standard CasADi API,", "declared further below: arg/res pointer arrays, "
              "work arrays of the sizes <name>_casadi_SZ_*)."]
    parts = ["/* " + "\n * ".join(line.rstrip() for line in intro) + "\n */",
             f"#ifndef {guard}", f"#define {guard}", "",
             "/* ---- CasADi-generated declarations ---- */", cg_header.strip(), "",
             "/* ---- convenience API ---- */",
             "#ifdef __cplusplus", 'extern "C" {', "#endif", "",
             f"#define {base.upper()}_N {n}", f"#define {base.upper()}_N_ACT {m}"]
    if system is not None:
        nz, npar = system.n_z, len(system.parameter_names)
        parts += [f"#define {base.upper()}_N_Z {nz}", f"#define {base.upper()}_N_P {npar}", "",
                  "/* Nominal parameter vector p and the names of p and z, in order. */",
                  f"extern const double {base}_nominal_p[{npar}];",
                  f"extern const char* const {base}_parameter_names[{npar}];",
                  f"extern const char* const {base}_state_names[{nz}];"]
    parts.append("")
    for e in functions:
        parts += [_doc_block(e), _prototype(base, e) + ";", ""]
    if system is not None:
        parts += [f"/* Scale of each state in {base}_step's error control. */",
                  f"extern const double {base}_state_scale[{system.n_z}];",
                  _step_doc(base, system), ""]
    parts += ["#ifdef __cplusplus", '} /* extern "C" */', "#endif", "", f"#endif /* {guard} */",
              ""]
    return "\n".join(parts)


def _source_tail(base: str, functions, system, header_name: str) -> str:
    parts = ["", "/* ---- convenience API (redyn) ---- */", f'#include "{header_name}"', "",
             f"static int {base}_all_finite(const double* x, int n) {{",
             "  int i;", "  for (i = 0; i < n; ++i) if (!isfinite(x[i])) return 0;",
             "  return 1;", "}", ""]
    if system is not None:
        npar, nz = len(system.parameter_names), system.n_z
        parts += [f"const double {base}_nominal_p[{npar}] = "
                  f"{_c_array(system.parameter_vector())};",
                  f"const char* const {base}_parameter_names[{npar}] = "
                  f"{_c_strings(system.parameter_names)};",
                  f"const char* const {base}_state_names[{nz}] = "
                  f"{_c_strings(system.state_names())};", ""]
    for e in functions:
        parts += [_wrapper(base, e), ""]
    return "\n".join(parts)


def _step_doc(base: str, system) -> str:
    nz, m, npar = system.n_z, system.n_act, len(system.parameter_names)
    return "\n".join([
        "/* Advances the state z by dt seconds with the valve inputs u held constant (a",
        " * zero-order hold over one control period), integrating eq. 33 with redyn's BDF",
        " * (the integrator of redyn.plant.simulate, included in the .c file) and the exact",
        " * Jacobian; the error is controlled on the state scaled by",
        f" * {base}_state_scale (m, rad, 0.1 m/s or rad/s, MPa) with rtol = atol.",
        " * z is replaced only on success. Returns 0 on success, else the integrator's",
        " * failure: 1 more than",
        " * max_steps steps (max_steps <= 0: no limit), 2 the step size fell below its",
        " * minimum, 3 the right-hand side or its Jacobian is not finite, 4 invalid input.",
        " * Work arrays are on the stack: reentrant and thread-safe.",
        f" *   in/out z [{nz}] (SI): the state, see the state table",
        f" *   in  u [{m}] (V): valve input voltages",
        f" *   in  p [{npar}] (SI): hydraulic parameters ({base}_nominal_p: the model's)",
        " *   in  dt (s) > 0, rtol (-) in [100 DBL_EPSILON, 1), max_steps (-) */",
        f"int {base}_step(double z[{nz}], const double u[{m}], const double p[{npar}], "
        "double dt, double rtol, long max_steps);"])


def _step_source(base: str, system, entry: str) -> str:
    """``<base>_step``: the state scaled as the simulator scales it, the inputs held as
    parameters, one call of the BDF entry ``entry`` over the plant's held right-hand side."""
    nz, m, npar = system.n_z, system.n_act, len(system.parameter_names)
    return "\n".join([
        f"const double {base}_state_scale[{nz}] = {_c_array(state_scale(system))};",
        f"int {base}_step(double z[{nz}], const double u[{m}], const double p[{npar}], "
        "double dt, double rtol, long max_steps) {",
        f"  double x0[{nz}], x1[{nz}], atol[{nz}], pu[{npar + m}], stats[BDF_N_STATS];",
        "  int i, status;",
        "  long done;",
        "  if (!(dt > 0) || !(rtol >= 100 * DBL_EPSILON && rtol < 1)) return BDF_BAD_INPUT;",
        f"  for (i = 0; i < {nz}; ++i) x0[i] = z[i] / {base}_state_scale[i], atol[i] = rtol;",
        f"  for (i = 0; i < {npar}; ++i) pu[i] = p[i];",
        f"  for (i = 0; i < {m}; ++i) pu[{npar} + i] = u[i];",
        f"  status = {entry}(0.0, x0, pu, 1, &dt, x1, rtol, atol, 0.0, 0.0, max_steps,",
        f"                  {NEWTON_TOL!r}, stats, &done);",
        "  if (status != BDF_OK) return status;",
        f"  for (i = 0; i < {nz}; ++i) z[i] = x1[i] * {base}_state_scale[i];",
        "  return 0;",
        "}", ""])


def export_c(model: Model, out_dir, prefix: str = "redyn", overwrite: bool = False,
             exported=None) -> list[Path]:
    """Write ``<prefix>_<model>.c`` and ``.h`` into ``out_dir``; returns [c_path, h_path].

    ``exported``: ``exported_functions(model, prefix)``, if the caller has it already.
    Raises OutputExistsError if a file exists and ``overwrite`` is false.
    """
    base = _base(model, prefix)
    out = Path(out_dir)
    c_path, h_path = out / f"{base}.c", out / f"{base}.h"
    refuse_existing([c_path, h_path], overwrite)
    functions, omitted, system = (exported_functions(model, prefix) if exported is None
                                  else exported)
    raw = [e.function for e in functions]
    if system is not None:   # the plant's held right-hand side, as its simulator runs it
        plant = Plant(system)
        step_pair = plant.step_functions(f"{base}_step")
        raw += list(step_pair)
    c_text, cg_header = c_source(raw, base, header=True)
    header = _header(model, base, functions, omitted, system, cg_header, h_path.name)
    tail = _source_tail(base, functions, system, h_path.name)
    if system is not None:
        integrator, entry = plant.step_integrator_source(f"{base}_step", *step_pair)
        tail += "\n/* ---- redyn's BDF integrator (bdf.c) and the zero-order-hold step ---- */\n"
        tail += integrator + _step_source(base, system, entry)
    source = (f"/* {c_path.name}: closed-form dynamic model of '{model.name}', see "
              f"{h_path.name} for the API. Generated by redyn; do not edit. */\n"
              + c_text + tail)
    write_text(h_path, header, overwrite)
    write_text(c_path, source, overwrite)
    return [c_path, h_path]
