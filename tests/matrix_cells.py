"""The capability matrix (issue 22): every machine redyn ships or documents × every
capability, each cell a check of the result, not only that it ran.

A cell is ``CELLS[capability](machine, work)``: it returns a short description of what it
checked, raises ``RedynError`` when redyn refuses (the message must say why), and
``AssertionError`` (or anything else) when the result is wrong. ``run_cell`` classifies:
"ok", "refused" (with the message) or "broken". ``tests/test_matrix_*.py`` turn the cells
into tests (one file per capability group, so pytest-xdist --dist loadfile spreads them);
``tests/matrix_table.py`` prints the matrix as a Markdown table.

What a refusal may be: only where the combination is physically meaningless
(``MEANINGLESS``: a machine without [hydraulics] has no valves to close a loop on,
no oil to identify). Runs are short (0.2-1.5 s of machine time) and every compiled
library comes from the persistent cache (``$REDYN_CACHE``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import io
import os
import subprocess
from pathlib import Path

import numpy as np

import redyn
from redyn.errors import RedynError
from redyn.io.load import builtin_models

DATA = Path(__file__).parent / "data"
TEST_DATA = {"crane_circuit": DATA / "crane_circuit.toml",
             "slider_machine": DATA / "slider_machine.toml",
             "dyad_crane": DATA / "dyad_crane.toml",
             "slewing_rack": DATA / "slewing_rack.toml",
             "slewing_twin": DATA / "slewing_twin.toml",
             "palletizer": DATA / "palletizer.toml"}
# To measure an older redyn (without the gallery) on the same machines: the gallery's
# folder, its files then loaded by path.
GALLERY_DIR = os.environ.get("REDYN_MATRIX_GALLERY")


def gallery() -> dict[str, str]:
    """Gallery machine name -> what load_model takes (its name, or its file)."""
    if GALLERY_DIR:
        return {p.stem: str(p) for p in sorted(Path(GALLERY_DIR).glob("*.toml"))}
    from redyn.io.load import gallery_models
    return {n: n for n in gallery_models()}


def machines() -> list[str]:
    """Built-ins, the gallery, and the machines of tests/data, by name."""
    return builtin_models() + list(gallery()) + list(TEST_DATA)


def _source(name: str) -> str:
    return str(TEST_DATA.get(name, gallery().get(name, name)))


@functools.lru_cache(maxsize=None)
def model(name: str):
    return redyn.load_model(_source(name))


def hydraulic(m) -> bool:
    return m.mechanism.supply is not None


def _file(name: str) -> str:
    return _source(name)


def _q0(m) -> np.ndarray:
    exp = m.mechanism.experiment
    return np.asarray(exp.initial_q if exp else m.mechanism.q_reference, float)


def _d0(m) -> np.ndarray:
    return m.kinematics(_q0(m))[0]


def _first_cylinder(m) -> int:
    """Index (into d, u, the actuators) of the first cylinder: the cells step, identify and
    feed forward a cylinder (a slewing machine's swing drive, first in its file, is held by
    the loop; tests/test_swing_drive.py closes loops and feeds forward on the swing)."""
    return list(m.actuator_names).index(next(iter(m.mechanism.cylinders)))


def _driven(m, duration: float) -> list[int]:
    """The actuators whose experiment input is not zero somewhere in [0, duration]."""
    from redyn.plant.inputs import ExpressionInput

    t = np.linspace(0.0, duration, 201)
    return [i for i, a in enumerate(m.actuator_names)
            if np.any(ExpressionInput.parse(m.mechanism.experiment.inputs.get(a, "0"))
                      .evaluate(t) != 0)]


def _strokes(m):
    acts = m.mechanism.actuators.values()
    return np.array([a.s_min for a in acts]), np.array([a.s_min + a.stroke for a in acts])


def _finite(*arrays) -> None:
    for a in arrays:
        assert np.all(np.isfinite(np.asarray(a, float))), "non-finite values"


def _cli(*argv) -> str:
    """Run ``redyn ARGV`` in-process: its stdout; a refusal (exit 2) raises RedynError
    with the message, any other failure AssertionError."""
    from redyn.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    if code == 2:
        raise RedynError(err.getvalue().strip().splitlines()[-1].removeprefix("redyn: error: "))
    assert code == 0, f"redyn {' '.join(argv)} exited {code}: {err.getvalue()[-500:]}"
    return out.getvalue()


# --------------------------------------------------------------------------- simulate
def simulate(name, work):
    """The experiment (1 s) moves every driven cylinder within its stroke; with the valves
    closed (or no force) the machine holds at rest (< 1 mm in 1 s)."""
    m = model(name)
    if not hydraulic(m):
        try:
            from redyn.plant.mechanical import simulate_forces
        except ImportError:              # an older redyn: what redyn.simulate says
            redyn.simulate(m, duration=1.0)
            raise
        m_lo, m_hi = _strokes(m)
        _, _, G_d = m.actuator_space(_d0(m), np.zeros(len(m.actuator_names)))
        hold = {a: float(g) for a, g in zip(m.actuator_names, G_d)}
        r = simulate_forces(m, hold, duration=1.0)
        assert np.abs(r.d - r.d[0]).max() < 1e-6, "the static forces do not hold it"
        a0 = m.actuator_names[0]
        r = simulate_forces(m, {**hold, a0: f"{hold[a0]} + 200*sin(pi*t)"}, duration=1.0)
        _finite(r.d, r.q)
        assert np.ptp(r.d[:, 0]) > 1e-3 and np.all(r.d >= m_lo) and np.all(r.d <= m_hi)
        return "cylinder forces as inputs: holds under G_d, moves under a varying force"
    dur = min(1.0, m.mechanism.experiment.duration)
    r = redyn.simulate(m, duration=dur)
    _finite(r.d, r.p_cap, r.p_rod, r.q)
    lo, hi = _strokes(m)
    assert np.all(r.d >= lo - 1e-9) and np.all(r.d <= hi + 1e-9), "left its stroke"
    moved = np.ptp(r.d, axis=0)
    driven = _driven(m, dur)
    assert all(moved[i] > 2e-3 for i in driven), f"the experiment barely moves: {moved}"
    rest = redyn.simulate(m, inputs={a: "0" for a in m.actuator_names}, duration=1.0)
    drift = np.abs(rest.d - rest.d[0]).max()
    assert drift < 1e-3, f"does not hold at rest: {drift * 1e3:.2f} mm in 1 s"
    return f"moves {moved.max() * 1e3:.0f} mm, drifts {drift * 1e6:.0f} µm at rest"


# --------------------------------------------------------------------------- closed loops
def _step_reference(m):
    """A 10 mm smooth step of the first cylinder from 0.1 to 0.6 s, the others held."""
    d0, k = _d0(m), _first_cylinder(m)
    ramp = "(3*sat((t-0.1)/0.5, 0, 1)^2 - 2*sat((t-0.1)/0.5, 0, 1)^3)"
    ref = {a: float(v) for a, v in zip(m.actuator_names, d0)}
    ref[m.actuator_names[k]] = f"{float(d0[k])!r} + 0.01*{ramp}"
    step = np.zeros(len(d0))
    step[k] = 0.01
    return ref, d0 + step


def _closed_loop(name, controller, duration=1.5):
    m = model(name)
    ref, target = _step_reference(m)
    r = redyn.simulate(m, controller=controller, control_period=1e-3, reference=ref,
                       duration=duration)
    _finite(r.d, r.u)
    err = np.abs(r.d[-1] - target)
    assert err.max() < 2e-3, f"tracking error at the end {err * 1e3} mm"
    late = r.t > duration - 0.3
    assert np.ptp(r.d[late, _first_cylinder(m)]) < 1.5e-3, "still oscillating"
    assert np.all(np.abs(r.u[late]) < 9.5), "valves saturated at steady state"
    return f"10 mm step: final error {err.max() * 1e3:.2f} mm"


def pi(name, work):
    """The self-tuned PI's gains are half the critical gain in the step's motion (issue
    27): the excavator's boom (critical 134 V/m extending at 30 mm/s) is within 2 mm of
    the step only 6 s after it, hence 8 s."""
    return _closed_loop(name, "pi", duration=8.0)


def model_based(name, work):
    return _closed_loop(name, "model-based")


def python_controller(name, work):
    """A user's proportional controller in Python (800 V/m): it sees the run's own
    positions at its sample times, the run applies what it returns, and it moves the
    cylinder at least 3 mm towards the 10 mm step (tuning is not the point here)."""
    m = model(name)
    ref, target = _step_reference(m)
    seen = {}

    def p_control(t, y):
        u = np.clip(800.0 * (np.asarray(y.d_ref) - np.asarray(y.d)), -10, 10)
        seen[round(t * 1e3)] = (np.array(y.d, float), u)
        return u
    r = redyn.simulate(m, controller=p_control, control_period=1e-3, reference=ref,
                       duration=1.0)
    _finite(r.d, r.u)
    checked = 0
    for j, t in enumerate(r.t[:-1]):
        k = round(t * 1e3)
        if k in seen:
            d, u = seen[k]
            assert np.abs(d - r.d[j]).max() < 1e-9, f"the controller saw another d at {t} s"
            prev = seen.get(k - 1, (None, u))[1]
            assert (np.abs(r.u[j] - u).max() < 1e-12 or np.abs(r.u[j] - prev).max() < 1e-12), \
                f"the run applied another u at {t} s"
            checked += 1
    assert checked > 50 and len(seen) >= 999, (checked, len(seen))
    k = _first_cylinder(m)
    moved = r.d[-1, k] - r.d[0, k]
    assert moved > 3e-3, f"moved {moved * 1e3:.2f} mm towards a 10 mm step"
    return f"{len(seen)} calls, consistent with the run; moved {moved * 1e3:.1f} mm"


# --------------------------------------------------------------------------- trim, linearize
def trim_linearize(name, work):
    """At rest at the initial lengths: ż = 0 (pressure rates < 1 kPa/s); the linearization's
    A against central differences of the right-hand side — or, where the state sits on a
    kink of the right-hand side (a 4/3 spool held at its overlap edge to make up for the
    leakage), against the one-sided difference of the side A was taken on."""
    from redyn.control.linearize import linearize
    from redyn.control.trim import trim
    from redyn.plant.system import HydraulicSystem

    m = model(name)
    system = HydraulicSystem(m)
    op = trim(system, _d0(m))
    assert op.max_pressure_rate < 1e3 and op.max_acceleration < 1e-6, op
    L = linearize(system, op.z, op.u)
    p = system.parameter_vector()
    z = np.asarray(op.z, float)

    def f(x):
        return np.array(system.rhs(0, x, op.u, p), float).ravel()

    f0, kinks = f(z), 0
    for j in range(len(z)):
        h = 1e-6 * max(abs(z[j]), 1e-3 if abs(z[j]) < 1 else 1.0)
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        fp, fm = f(zp), f(zm)
        scale = np.abs(L.A[:, j]).max() + 1e-12
        off = [np.abs(d - L.A[:, j]).max() for d in
               ((fp - fm) / (2 * h), (fp - f0) / h, (f0 - fm) / h)]
        assert min(off) < 1e-4 * scale, f"A[:, {j}] off"
        kinks += off[0] >= 1e-4 * scale
    return (f"trimmed at rest, A ({len(z)}×{len(z)}) = finite differences"
            + (f" ({kinks} one-sided, at a kink)" if kinks else ""))


# --------------------------------------------------------------------------- feedforward
def feedforward(name, work):
    """The inverse model's valve inputs for a 10 mm smooth move of the first cylinder,
    replayed open loop, move it by 10 mm (± 3 mm)."""
    from redyn.control.feedforward import feedforward as ff

    m = model(name)
    ref, target = _step_reference(m)
    t = np.arange(0, 1.0 + 1e-9, 1e-3)
    res = ff(m, ref, t)
    U = np.asarray(res.u)
    _finite(U)
    from redyn.plant.inputs import TableInput

    inputs = {a: TableInput(t, U[:, i], f"feedforward u_{a}")
              for i, a in enumerate(m.actuator_names)}
    z0 = res.initial_state()           # (without spool states: then the file's rest state)
    n_z = redyn.HydraulicSystem(m).n_z
    r = redyn.simulate(m, inputs=inputs, duration=1.0, z0=z0 if len(z0) == n_z else None)
    k = _first_cylinder(m)
    moved = r.d[-1, k] - r.d[0, k]
    assert abs(moved - 0.01) < 3e-3, f"moved {moved * 1e3:.2f} mm, not 10"
    return f"replayed: {moved * 1e3:.2f} mm of 10"


# --------------------------------------------------------------------------- codegen, equations
def codegen(name, work):
    """The exported C compiled with gcc: M and the forward dynamics equal the library's."""
    from redyn.export.c import export_c
    from redyn.native.cache import compiler

    m = model(name)
    c_path, _ = export_c(m, work)
    lib = Path(work) / f"lib{c_path.stem}.so"
    proc = subprocess.run([compiler(), "-O0", "-std=c99", "-fPIC", "-shared", str(c_path),
                           "-o", str(lib), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-1000:]
    so = ctypes.CDLL(str(lib))
    n, k = m.n, len(m.actuator_names)
    q, qd, f = _q0(m), np.full(n, 0.05), np.full(k, 1e3)
    ptr = ctypes.POINTER(ctypes.c_double)
    out = np.zeros(n)
    fn = getattr(so, f"{c_path.stem}_forward_dynamics")
    args = [np.ascontiguousarray(x, float) for x in (q, qd, f)]
    assert fn(*[a.ctypes.data_as(ptr) for a in args], out.ctypes.data_as(ptr)) == 0
    ref = m.forward_dynamics(q, qd, f)
    assert np.allclose(out, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max()), (out, ref)
    return "compiled C forward dynamics = library to 1e-10"


def equations(name, work):
    """The LaTeX document names every module and the merged M, C q̇, G."""
    m = model(name)
    _cli("equations", _file(name), "--latex", "--out", str(work))
    tex = "\n".join(p.read_text(encoding="utf-8") for p in Path(work).glob("*.tex"))
    assert tex, "no .tex written"
    for mod in m.mechanism.modules:
        assert mod.name.replace("_", r"\_") in tex or mod.name in tex, f"module {mod.name}"
    assert "M" in tex and list(Path(work).glob("*.png")), "no merged terms or no PNG"
    return f"{len(m.mechanism.modules)} modules written"


# --------------------------------------------------------------------------- MJCF
def mjcf(name, work):
    """MuJoCo loads the export; its q̈ (constraints stiffened) equals redyn's at a state."""
    import mujoco_runtime as mr

    m = model(name)
    mj, data = mr.load_mujoco(m)
    q, qd = _q0(m), np.full(m.n, 0.05)
    f = np.full(len(m.actuator_names), 1e3)
    mr.set_state(m, mj, data, q, qd, f)
    import mujoco
    mujoco.mj_forward(mj, data)
    qdd = mr.coordinate_accelerations(m, mj, mr.exact_constrained_qacc(mj, data))
    ref = m.forward_dynamics(q, qd, f)
    assert np.allclose(qdd, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max()), (qdd, ref)
    return f"q̈ = MuJoCo's to 1e-6 ({mj.nbody - 1} bodies, {mj.neq} equalities)"


# --------------------------------------------------------------------------- identification
def identify(name, work):
    """synth (no spool, 1.5 s, the first cylinder's Coulomb friction +30 % and viscous
    friction −20 % on the rig) → identify both from the file's values: each within 3σ +
    2 % of the truth and χ²/dof < 3 → validate: max position error < 12 % of the range
    (the paper's criterion) or, where 1.5 s moves a cylinder little, < 2 mm (4σ of the
    rig's position noise)."""
    m = model(name)
    a0 = m.actuator_names[_first_cylinder(m)]
    fit = [f"{a0}.coulomb_friction", f"{a0}.viscous_friction"]
    nominal = dict(zip(redyn.HydraulicSystem(m).parameter_names,
                       redyn.HydraulicSystem(m).parameter_vector()))
    truth = {fit[0]: 1.3 * nominal[fit[0]], fit[1]: 0.8 * nominal[fit[1]]}
    meas, _ = redyn.synthesize(m, seed=1, spool=None, duration=1.5, sample_period=0.01,
                               parameters=truth)
    res = redyn.identify(m, meas, fit=fit, starts=1, max_evaluations=20)
    got = dict(zip(res.names, res.values))
    _finite(res.values)
    for k, se in zip(res.names, res.std_errors):
        assert abs(got[k] - truth[k]) < 3 * se + 0.02 * truth[k], (k, got[k], truth[k], se)
    assert res.chi2_per_dof < 3.0, f"does not fit the record: χ²/dof {res.chi2_per_dof:.3g}"
    v = redyn.validate(m, meas, parameters=got, settle=0.1, tail=0.1)
    # the cylinders' positions (a slewing machine's swing, held by its brake for 1.5 s,
    # moves within the rig's noise only: its percent of the range means nothing)
    cylinders = set(m.mechanism.cylinders)
    pos = [x for x in v.metrics if x.signal == "position" and x.reference == "measured"
           and x.actuator in cylinders]
    worst = float(np.nanmax([x.max_error_percent for x in pos]))
    mm = max(x.max_error for x in pos) * 1e3
    assert worst < 12.0 or mm < 2.0, f"validation error {worst:.1f} % of the range, {mm:.2f} mm"
    return f"fitted {len(fit)} to the truth, validated to {worst:.1f} % ({mm:.2f} mm)"


def design(name, work):
    """A 2 s D-optimal plan for two parameters: inputs within ±10 V, finite errors."""
    m = model(name)
    a0 = m.actuator_names[0]
    plan = redyn.design_experiment(m, 2.0, 0.01, fit=[f"{a0}.coulomb_friction",
                                                     f"{a0}.viscous_friction"], sets=1)
    U = plan.excitation.evaluate(plan.excitation.times())
    _finite(U, plan.relative_std_errors)
    assert np.all(np.abs(U) <= 10.0 + 1e-9)
    assert np.all(np.asarray(plan.relative_std_errors) > 0)
    return f"planned; predicted σ {np.max(plan.relative_std_errors) * 100:.2g} %"


def sweep(name, work):
    """Two values of the first cylinder's viscous friction, in process: two runs, the
    stiffer one moves less."""
    m = model(name)
    a0 = m.actuator_names[0]
    key = f"{a0}.viscous_friction"
    base = redyn.HydraulicSystem(m).parameter_vector()
    names = redyn.HydraulicSystem(m).parameter_names
    beta = float(base[list(names).index(key)])
    r = redyn.sweep(m, {key: [beta, 20 * beta + 1e5]}, duration=0.5, workers=0, series=True,
                    reference=False)
    assert len(r) == 2 and all(s == "ok" for s in r["status"]), r["message"]
    travel = np.ptp(r.d[:, :, 0], axis=1)
    assert travel[1] < travel[0] or travel[0] < 1e-4, travel
    return f"2 runs, travel {travel[0] * 1e3:.1f} → {travel[1] * 1e3:.1f} mm"


# --------------------------------------------------------------------------- drawing
def draw(name, work):
    out = Path(work) / "machine.png"
    _cli("model", "draw", _file(name), "--out", str(out))
    import matplotlib.image as mpimg
    img = mpimg.imread(out)
    assert img.shape[0] > 100 and img.shape[1] > 100 and np.ptp(img) > 0, "empty picture"
    return f"{img.shape[1]}×{img.shape[0]} px"


def workspace(name, work):
    out = Path(work) / "workspace.png"
    _cli("model", "workspace", _file(name), "--out", str(out))
    figures = out.with_suffix(".csv")
    boundary = out.with_name(out.stem + "_boundary.csv")
    assert out.stat().st_size > 1000 and figures.exists() and boundary.exists()
    rows = [x for x in boundary.read_text().splitlines()[1:] if x and not x.startswith("#")]
    assert len(rows) > 10, "an empty envelope"
    reach = [x for x in figures.read_text().splitlines() if x.startswith("maximum reach")]
    assert reach and float(reach[0].split(",")[1]) > 0, "no reach"
    return f"{len(rows)} boundary points"


def animate(name, work):
    """A 0.4 s run animated: a GIF with several different frames."""
    from redyn.draw.animate import Run
    from redyn.draw.animate import animate as anim

    m = model(name)
    if hydraulic(m):
        r = redyn.simulate(m, duration=0.4)
        run = Run(r.t, r.q, None, r.p_cap, r.p_rod, "matrix")
    else:
        try:
            from redyn.plant.mechanical import simulate_forces
        except ImportError:              # an older redyn: what redyn.simulate says
            redyn.simulate(m, duration=0.4)
            raise
        _, _, G_d = m.actuator_space(_d0(m), np.zeros(len(m.actuator_names)))
        r = simulate_forces(m, {a: f"{g} + 300*sin(4*pi*t)" for a, g in
                                zip(m.actuator_names, G_d)}, duration=0.4)
        run = Run(r.t, r.q, None, None, None, "matrix")
    out = Path(work) / "run.gif"
    anim(m, run, out, fps=10)
    from PIL import Image
    with Image.open(out) as im:
        frames = getattr(im, "n_frames", 1)
    assert frames >= 3, f"{frames} frames"
    return f"{frames} frames"


from matrix_fmu import fmu2_cs, fmu2_me, fmu3_cs, fmu3_me  # noqa: E402  (uses model())

CELLS = {
    "simulate": simulate, "closed loop PI": pi, "closed loop model-based": model_based,
    "closed loop Python": python_controller, "trim + linearize": trim_linearize,
    "feedforward": feedforward, "codegen": codegen, "equations": equations, "MJCF": mjcf,
    "FMU 2 CS": fmu2_cs, "FMU 2 ME": fmu2_me, "FMU 3 CS": fmu3_cs, "FMU 3 ME": fmu3_me,
    "synth→identify→validate": identify, "design-experiment": design, "sweep": sweep,
    "draw": draw, "workspace": workspace, "animate": animate,
}

GROUPS = {
    "simulate": ["simulate"],
    "control": ["closed loop PI", "closed loop model-based", "closed loop Python",
                "trim + linearize", "feedforward"],
    "export": ["codegen", "equations", "MJCF"],
    "fmu": ["FMU 2 CS", "FMU 2 ME", "FMU 3 CS", "FMU 3 ME"],
    "identification": ["synth→identify→validate", "design-experiment", "sweep"],
    "draw": ["draw", "workspace", "animate"],
}

def meaningless(name: str, capability: str, message: str) -> bool:
    """A refusal the matrix accepts: a machine without [hydraulics] asked for something
    that needs valves or oil, with a message saying so."""
    return (not hydraulic(model(name)) and capability not in
            ("simulate", "codegen", "equations", "MJCF", "draw", "workspace", "animate")
            and "[hydraulics]" in message)


def run_cell(name: str, capability: str, work) -> tuple[str, str]:
    """("ok" | "refused" | "broken", what was checked or why not)."""
    Path(work).mkdir(parents=True, exist_ok=True)
    try:
        return "ok", CELLS[capability](name, Path(work))
    except RedynError as exc:
        return "refused", str(exc)
    except Exception as exc:       # noqa: BLE001  (a wrong result or a crash: broken)
        return "broken", f"{type(exc).__name__}: {exc}"[:300]
