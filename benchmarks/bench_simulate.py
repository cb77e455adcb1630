"""Wall time of the 12 s electro-hydraulic experiment of the forging manipulator.

redyn: ``redyn.plant.simulate.simulate(model)`` (rtol 1e-6; redyn's BDF integrator compiled in C
with the right-hand side and its Jacobian), median of N runs after a warm-up, reported
three ways:

* ``simulate(model, simulator=sim)`` — the whole call with a reused Simulator (the
  compiled right-hand side and the integrator already built): the steady-state cost;
* the integration loop alone (``result.stats["wall_seconds"]``);
* ``simulate(model)`` from scratch — also builds the state-space model, generates the C
  source and loads the cached native library.

The same run with ``method="cvodes"`` (CVODES through CasADi, the same compiled
right-hand side) is timed interleaved with the default, and both runs are compared.

Also timed: the experiment through the exported C model (``redyn codegen``): ``step`` once
per 10 ms control period with the inputs held, as a controller-side plant model runs.

The one-time compilation is measured separately: a first ``simulate(model)`` in a fresh
cache directory (``REDYN_CACHE`` set to a temporary directory) against a second one that
finds the library in the cache.

Baseline, measured in the same process: a naive implementation written without redyn —
the joint-space model M(q), C(q, q̇) q̇, G(q), d(q), J(q), H(q) of the forging manipulator
from a SymPy whole-system Lagrangian (the body positions of tests/oracle.py, ported to
SymPy, not simplified), turned into NumPy by ``sympy.lambdify(..., cse=True)`` (without
common-subexpression elimination the unsimplified Lagrangian's C q̇ alone is some 38 000
operations and every right-hand side call costs milliseconds), plus the hydraulics of
redyn's equations (valve eq. 27-29 with the polynomial flow gains and compensator
saturation, orifice laminar core, chambers eq. 30 with volume guard and cavitation floor,
friction eq. 31, end stops) re-written in plain NumPy, integrated by
``scipy.integrate.solve_ivp(method="Radau", rtol=1e-8)`` with a finite-difference
Jacobian. Its state is [θ1, θ2, θ̇1, θ̇2, P11, P21, P12, P22] (joint coordinates; redyn
integrates the same system in actuator coordinates [d, ḋ, P1, P2] per cylinder).
Parameters come from the project's reference file (/work/shared/reference, read by
tests/oracle.py). The two runs must agree: max |Δd| over the run is printed (and d̈ of
the baseline, from J q̈ + q̇ᵀ H q̇, against redyn's). redyn's timed runs are spread
between the baseline's runs, so that a drift of the machine's speed affects both alike.

With --quick the baseline covers only the first second and is scaled to 12 s: a rough,
high estimate, since the start transient costs the stiff integrator more steps per second
than the rest of the run.

    python benchmarks/bench_simulate.py            # full run
    python benchmarks/bench_simulate.py --quick    # seconds (CI): baseline over 1 s, scaled
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _timing import fmt_time, median, table, wall_s  # noqa: E402

MODEL = "forging_manipulator"
FLOW_GAIN_POLYNOMIAL = (0.3, 0.5, 0.2)   # p(sigma), from the reference file's comments
# redyn's regularization constants (SystemOptions and component defaults), replicated:
COULOMB_SMOOTHING = 1e-3     # m/s, tanh scale
DP_LAMINAR = 1e5             # Pa, laminar core of the orifice roots
SATURATION_BAND = 1e5        # Pa, rounding of the compensator saturation
CAVITATION_FLOOR = 0.0       # Pa
CAVITATION_BAND = 1e5        # Pa
END_STOP_K, END_STOP_C, END_STOP_W = 1e9, 1e7, 1e-4   # N/m, N s/m, m


# =========================================================================== baseline
def _reference_config() -> dict:
    tests = HERE.parent / "tests"
    if str(tests) not in sys.path:
        sys.path.insert(0, str(tests))
    import oracle  # noqa: PLC0415  (only its reference-file reader and point layout)
    return oracle.load_forging_toml()


def sympy_joint_model(cfg: dict):
    """Lambdified NumPy function (q1, q2, qd1, qd2) -> (M, Cqd, G, d, J) and
    q -> (H1, H2), from a SymPy whole-system Lagrangian (no simplification)."""
    import sympy as sp  # noqa: PLC0415

    geo = cfg["geometry"]
    th1, th2, w1, w2 = sp.symbols("theta1 theta2 thetadot1 thetadot2", real=True)
    q, qd = sp.Matrix([th1, th2]), sp.Matrix([w1, w2])
    deg = sp.pi / 180

    def direction(a):
        return sp.Matrix([sp.cos(a), sp.sin(a)])

    l1, l2, l4, l5, l6 = (sp.Float(geo[k]) for k in ("l1", "l2", "l4", "l5", "l6"))
    phi4, phi5 = sp.Float(geo["phi4"]) * deg, sp.Float(geo["phi5"]) * deg
    P = {k: sp.Matrix([sp.Float(x) for x in geo[k]]) for k in ("G", "A", "Q", "L")}
    P["F"] = P["G"] + l1 * direction(th1)
    P["B"] = P["A"] + l1 * direction(th1)
    P["H"] = P["G"] + l5 * direction(th1 + phi4)
    P["I"] = P["A"] + l5 * direction(th1 + phi4)
    P["K"] = P["G"] + l6 * direction(th1 + phi5)
    P["D"] = P["F"] + l2 * direction(th1 + th2)
    P["E"] = P["F"] + l4 * direction(th1 + th2)
    P["C"] = P["B"] + l2 * direction(th1 + th2)

    g = sp.Float(cfg["hydraulics"]["gravity"])
    T, V = sp.Integer(0), sp.Integer(0)
    for spec in cfg["bodies"].values():
        com = spec["com"]
        if "along" in com:
            a, b = P[com["along"][0]], P[com["along"][1]]
            seg = b - a
            p = a + sp.Float(com["distance"]) * seg / sp.sqrt(seg.dot(seg))
            phi = sp.atan2(seg[1], seg[0])
        else:
            p = P[com["from"]] + sp.Matrix([sp.Float(x) for x in com["offset"]])
            phi = None
        v = p.jacobian(q) * qd
        T += sp.Rational(1, 2) * sp.Float(spec["mass"]) * v.dot(v)
        if phi is not None:
            w = (sp.Matrix([phi]).jacobian(q) * qd)[0]
            T += sp.Rational(1, 2) * sp.Float(spec["inertia"]) * w**2
        V += sp.Float(spec["mass"]) * g * p[1]

    dT_dqd = sp.Matrix([T]).jacobian(qd).T
    M = dT_dqd.jacobian(qd)
    Cqd = dT_dqd.jacobian(q) * qd - sp.Matrix([T]).jacobian(q).T
    G = sp.Matrix([V]).jacobian(q).T
    KQ, LE = P["K"] - P["Q"], P["E"] - P["L"]
    d = sp.Matrix([sp.sqrt(KQ.dot(KQ)), sp.sqrt(LE.dot(LE))])
    J = d.jacobian(q)
    H = [sp.hessian(d[k], q) for k in range(2)]
    joint = sp.lambdify((th1, th2, w1, w2), (M, Cqd, G, d, J), modules="numpy", cse=True)
    hess = sp.lambdify((th1, th2), H, modules="numpy", cse=True)
    return joint, hess


class NaiveForging:
    """ż = F(t, z) of the electro-hydraulic forging manipulator in plain NumPy around the
    lambdified SymPy joint-space model; z = [θ1, θ2, θ̇1, θ̇2, P11, P21, P12, P22]."""

    def __init__(self, cfg: dict, joint, hess):
        self.joint, self.hess = joint, hess
        h = cfg["hydraulics"]
        self.ps, self.pt = h["supply_pressure"], h["tank_pressure"]
        self.dp, self.rho, self.beta = h["compensator_dp"], h["density"], h["bulk_modulus"]
        self.acts = [cfg["actuators"][k] for k in ("lift", "horizontal")]
        # The paper's section V.C inputs, written out (checked against redyn's below).
        self.inputs = [lambda t: -(0.5 * np.sin(np.pi * t / 3) + 3.8),
                       lambda t: -(0.35 * np.sin(np.pi * t / 3) + 2.3)]

    # -- redyn's smooth primitives, in NumPy ------------------------------------------
    @staticmethod
    def smooth_min(a, b, w):
        gap = a - b
        if abs(gap) < w:
            return (a + b) / 2 - (gap**2 + w**2) / (4 * w)
        return min(a, b)

    def smooth_max(self, a, b, w):
        return -self.smooth_min(-a, -b, w)

    @staticmethod
    def signed_sqrt(dp, lam=DP_LAMINAR):
        if abs(dp) < lam:
            r = dp / lam
            return np.sqrt(lam) * r * (5 - r**2) / 4
        return np.sign(dp) * np.sqrt(max(abs(dp), lam / 2))

    def orifice(self, area, dp):
        return area * np.sqrt(2 / self.rho) * self.signed_sqrt(dp)

    @staticmethod
    def flow_gain(x_v, gmax, x0):
        sigma = min(max((abs(x_v) - x0) / (1 - x0), 0.0), 1.0)
        p = 0.0
        for c in reversed(FLOW_GAIN_POLYNOMIAL):
            p = (p + c) * sigma
        return np.sign(x_v) * gmax * p

    @staticmethod
    def ramp(x, w):
        return min(max(x, 0.0), w) ** 2 / (2 * w) + max(x - w, 0.0)

    @staticmethod
    def step(x, w):
        s = min(max(x / w, 0.0), 1.0)
        return s**2 * (3 - 2 * s)

    @staticmethod
    def stretchable(qn, p):
        s = (p - CAVITATION_FLOOR) / CAVITATION_BAND
        phi = 2 * s if s < 0 else 1 - (1 - min(s, 1.0)) ** 2
        return max(qn, 0.0) + phi * min(qn, 0.0)

    # -- one cylinder: valve (27-29, 32), chambers (30), force (31), end stops --------
    def cylinder(self, a, u, d, dd, p1, p2):
        x_v = a["valve_gain"] * u
        g1 = self.flow_gain(x_v, a["gmax_cap"], a["deadband"])
        g2 = self.flow_gain(x_v, a["gmax_rod"], a["deadband"])
        if x_v >= 0:
            q_a = self.orifice(g1, self.smooth_min(self.dp, self.ps - p1, SATURATION_BAND))
            q_b = -self.orifice(g2, p2 - self.pt)
        else:
            q_a = self.orifice(g1, p1 - self.pt)
            q_b = -self.orifice(g2, self.smooth_min(self.dp, self.ps - p2, SATURATION_BAND))
        A1, A2, smin, stroke = a["area_cap"], a["area_rod"], a["s_min"], a["stroke"]
        v01, v02 = a["dead_volume_cap"], a["dead_volume_rod"]
        x = d - smin
        v1 = self.smooth_max(v01 + A1 * x, v01 / 4, v01 / 2)
        v2 = self.smooth_max(v02 + A2 * (stroke - x), v02 / 4, v02 / 2)
        leak = a["leakage"] * (p1 - p2)
        p1dot = self.beta / v1 * self.stretchable(q_a - A1 * dd - leak, p1)
        p2dot = self.beta / v2 * self.stretchable(q_b + A2 * dd + leak, p2)
        friction = a["coulomb_friction"] * np.tanh(dd / COULOMB_SMOOTHING) \
            + a["viscous_friction"] * dd
        below, beyond = smin - d, d - (smin + stroke)
        push_up = max(0.0, END_STOP_K * self.ramp(below, END_STOP_W)
                      - END_STOP_C * self.step(below, END_STOP_W) * dd)
        push_down = max(0.0, END_STOP_K * self.ramp(beyond, END_STOP_W)
                        + END_STOP_C * self.step(beyond, END_STOP_W) * dd)
        force = A1 * p1 - A2 * p2 - friction + push_up - push_down
        return force, p1dot, p2dot

    def rhs(self, t, z):
        M, Cqd, G, d, J = (np.asarray(x, float) for x in self.joint(*z[:4]))
        Cqd, G, d = Cqd.ravel(), G.ravel(), d.ravel()
        qd = z[2:4]
        dd = J @ qd
        f, pdot = np.empty(2), np.empty(4)
        for i, a in enumerate(self.acts):
            f[i], pdot[2 * i], pdot[2 * i + 1] = self.cylinder(
                a, self.inputs[i](t), d[i], dd[i], z[4 + 2 * i], z[5 + 2 * i])
        qdd = np.linalg.solve(M, J.T @ f - Cqd - G)
        return np.concatenate([qd, qdd, pdot])

    def initial_state(self, q0, p_rod):
        """At rest at q0 with rod pressures p_rod, cap pressures from Jᵀ f = G."""
        _, _, G, _, J = (np.asarray(x, float) for x in self.joint(q0[0], q0[1], 0.0, 0.0))
        f = np.linalg.solve(J.T, G.ravel())
        p_cap = [(f[i] + a["area_rod"] * p_rod) / a["area_cap"] for i, a in enumerate(self.acts)]
        return np.array([q0[0], q0[1], 0.0, 0.0, p_cap[0], p_rod, p_cap[1], p_rod])

    def lengths(self, t, Z):
        """d, ḋ, d̈ (N, 2) at the times t (N,) and states Z (N, 8): d̈ = J q̈ + q̇ᵀ H q̇."""
        out = []
        for tk, z in zip(t, Z):
            _, _, _, d, J = (np.asarray(x, float) for x in self.joint(*z[:4]))
            qd, qdd = z[2:4], self.rhs(tk, z)[2:4]
            H = [np.asarray(h, float) for h in self.hess(z[0], z[1])]
            out.append((d.ravel(), J @ qd, J @ qdd + np.array([qd @ h @ qd for h in H])))
        return tuple(np.array(x) for x in zip(*out))


def run_baseline(naive: NaiveForging, z0, duration, dt=0.01):
    from scipy.integrate import solve_ivp  # noqa: PLC0415
    t_eval = np.linspace(0.0, duration, int(round(duration / dt)) + 1)
    sol = solve_ivp(naive.rhs, (0.0, duration), z0, method="Radau", rtol=1e-8, t_eval=t_eval)
    if not sol.success:
        raise RuntimeError(f"baseline integration failed: {sol.message}")
    return sol


# =========================================================================== benchmark
def _compile_first_second(model, simulate):
    """Wall time of simulate(model) in a fresh cache dir (compiles) and again (cached)."""
    old = os.environ.get("REDYN_CACHE")
    with tempfile.TemporaryDirectory(prefix="redyn-bench-cache-") as tmp:
        os.environ["REDYN_CACHE"] = tmp
        try:
            start = time.perf_counter()
            first = simulate(model)
            t_first = time.perf_counter() - start
            start = time.perf_counter()
            second = simulate(model)
            t_second = time.perf_counter() - start
            n_libs = len(list(Path(tmp).glob("*.so")))
        finally:
            if old is None:
                os.environ.pop("REDYN_CACHE", None)
            else:
                os.environ["REDYN_CACHE"] = old
    return t_first, first.stats, t_second, second.stats, n_libs


def exported_step(model, period: float, repeats: int):
    """The experiment through ``redyn codegen``'s ``step`` (gcc -O2, ctypes): one call per
    control period with the inputs held at their value at its start. Returns the wall
    times (s) of the whole run per repeat and the cylinder lengths (N, m)."""
    import ctypes  # noqa: PLC0415
    import subprocess  # noqa: PLC0415

    from redyn.export.c import export_c  # noqa: PLC0415
    from redyn.native.cache import compiler  # noqa: PLC0415
    from redyn.plant.simulate import simulate, valve_inputs  # noqa: PLC0415
    from redyn.plant.system import HydraulicSystem  # noqa: PLC0415

    with tempfile.TemporaryDirectory(prefix="redyn-bench-step-") as tmp:
        c_path, _ = export_c(model, tmp)
        lib = Path(tmp, "libstep.so")
        subprocess.run([compiler(), "-O2", "-shared", "-fPIC", str(c_path), "-o", str(lib),
                        "-lm"], check=True, capture_output=True)
        fn = getattr(ctypes.CDLL(str(lib)), f"redyn_{model.name}_step")
    fn.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_double, ctypes.c_double, ctypes.c_long]
    system = HydraulicSystem(model)
    p = system.parameter_vector()
    z0 = simulate(model, duration=period).z[0]
    t = np.arange(int(round(model.mechanism.experiment.duration / period))) * period
    U = np.ascontiguousarray(np.column_stack([u.evaluate(t) for u in valve_inputs(model, None)]))
    walls, D = [], None
    for _ in range(repeats):
        z, rows = z0.copy(), [z0[0::4].copy()]
        start = time.perf_counter()
        for u in U:
            if fn(z.ctypes.data, u.ctypes.data, p.ctypes.data, period, 1e-6, 0) != 0:
                raise RuntimeError("the exported step failed")
            rows.append(z[0::4].copy())
        walls.append(time.perf_counter() - start)
        D = np.array(rows)
    return walls, D


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="seconds (CI): few redyn runs, baseline over 1 s and scaled")
    ap.add_argument("--runs", type=int, default=None, help="redyn runs (median)")
    ap.add_argument("--baseline-runs", type=int, default=None, help="baseline runs (median)")
    ap.add_argument("--baseline-duration", type=float, default=None,
                    help="simulated seconds of the baseline (default: 1 with --quick, "
                         "else the whole experiment); shorter runs are scaled linearly")
    args = ap.parse_args(argv)
    runs = args.runs or (3 if args.quick else 21)
    base_runs = args.baseline_runs or (1 if args.quick else 3)

    import redyn  # noqa: PLC0415
    from redyn.plant.simulate import (  # noqa: PLC0415
        DEFAULT_RTOL,
        Simulator,
        simulate,
        valve_inputs,
    )
    from redyn.plant.system import HydraulicSystem  # noqa: PLC0415

    model = redyn.load_model(MODEL)
    exp = model.mechanism.experiment
    duration = float(exp.duration)
    rtol = DEFAULT_RTOL

    # -- redyn: one-time compilation, fresh cache vs cached -------------------------------
    t_first, st_first, t_second, st_second, n_libs = _compile_first_second(model, simulate)

    # -- redyn: steady state, the native BDF (default) and CVODES, interleaved ---------------
    system = HydraulicSystem(model)
    sims = {m: Simulator(system, valve_inputs(model, None), rtol, None, method=m)
            for m in ("bdf", "cvodes")}
    ref = simulate(model, rtol=rtol, simulator=sims["bdf"])     # warm-up
    ref_cvodes = simulate(model, rtol=rtol, simulator=sims["cvodes"])
    walls = {m: [] for m in sims}
    loops = {m: [] for m in sims}

    def reused():
        for m, sim in sims.items():
            start = time.perf_counter()
            r = simulate(model, rtol=rtol, simulator=sim)
            walls[m].append(time.perf_counter() - start)
            loops[m].append(r.stats["wall_seconds"])
    bdf_vs_cvodes = float(np.abs(ref.d - ref_cvodes.d).max())
    t_scratch = wall_s(lambda: simulate(model, rtol=rtol), max(1, min(runs, 5)))

    # -- baseline ---------------------------------------------------------------------------
    cfg = _reference_config()
    start = time.perf_counter()
    joint, hess = sympy_joint_model(cfg)
    t_sympy = time.perf_counter() - start
    naive = NaiveForging(cfg, joint, hess)
    q0 = np.asarray(exp.initial_q, float)
    z0 = naive.initial_state(q0, float(cfg["experiment"]["initial_rod_pressure"]))
    base_duration = min(duration, args.baseline_duration or (1.0 if args.quick else duration))
    # The machine's speed drifts: redyn's runs are spread between the baseline's, so that
    # both see the same conditions.
    sols, t_base = [], []
    for k in range(base_runs):
        wall_s(reused, runs // base_runs + (k < runs % base_runs))
        t_base += wall_s(lambda: sols.append(run_baseline(naive, z0, base_duration)), 1)
    sol = sols[-1]
    t_reused, loop = walls["bdf"], loops["bdf"]
    rest = [a - b for a, b in zip(t_reused, loop)]
    scale = duration / base_duration
    t_base_12 = median(t_base) * scale

    # -- agreement --------------------------------------------------------------------------
    d_base, dd_base, ddd_base = naive.lengths(sol.t, sol.y.T)
    n = len(sol.t)
    if not np.allclose(ref.t[:n], sol.t, atol=1e-9):
        raise RuntimeError("output grids differ")
    dd_err = np.abs(ref.d[:n] - d_base)
    max_dd = float(dd_err.max())
    at = float(sol.t[np.unravel_index(dd_err.argmax(), dd_err.shape)[0]])
    max_ddot = float(np.abs(ref.ddot[:n] - dd_base).max())
    max_dddot = float(np.abs(ref.dddot[:n] - ddd_base).max())
    max_dddot_rel = max_dddot / float(np.abs(ddd_base).max())
    max_p = float(max(np.abs(ref.p_cap[:n] - sol.y[[4, 6]].T).max(),
                      np.abs(ref.p_rod[:n] - sol.y[[5, 7]].T).max()))
    max_q = float(np.abs(ref.q[:n] - sol.y[:2].T).max())
    p0_err = float(np.abs(ref.p_cap[0] - z0[[4, 6]]).max())
    u_err = float(max(np.abs(ref.u[:, i] - naive.inputs[i](ref.t)).max() for i in range(2)))

    # -- report -----------------------------------------------------------------------------
    med_reused, med_loop, med_scratch = median(t_reused), median(loop), median(t_scratch)
    print(f"bench_simulate: {MODEL}, {duration:g} s experiment, redyn rtol {rtol:g} "
          f"(native BDF; CVODES for comparison), baseline SymPy+lambdify(cse)+NumPy, solve_ivp Radau rtol 1e-8 "
          f"(atol default 1e-6, finite-difference Jacobian)"
          f"{'  [--quick]' if args.quick else ''}")
    rows = [
        ("redyn simulate(model, simulator=sim)", fmt_time(med_reused), f"median of {runs}",
         f"min {fmt_time(min(t_reused)).strip()}"),
        ("redyn  of which integration loop", fmt_time(med_loop), f"median of {runs}",
         "stats['wall_seconds']"),
        ("redyn  of which the rest", fmt_time(median(rest)), f"median of {runs}",
         "initial state, output series"),
        ("redyn with method='cvodes'", fmt_time(median(walls["cvodes"])), f"median of {runs}",
         f"integration {fmt_time(median(loops['cvodes'])).strip()}; "
         f"max |Δd| to the BDF {bdf_vs_cvodes:.1e} m"),
        ("redyn simulate(model) from scratch", fmt_time(med_scratch),
         f"median of {len(t_scratch)}", "system + codegen + cached .so"),
        ("redyn first call, fresh REDYN_CACHE", fmt_time(t_first), "1 call",
         f"{n_libs} .so built; first - second = {t_first - t_second:.3f} s"),
        ("redyn second call, cached", fmt_time(t_second), "1 call",
         f"stats compile_seconds {st_first['compile_seconds']:.3f} s -> "
         f"{st_second['compile_seconds']:.3f} s"),
        ("baseline SymPy Lagrangian + lambdify", fmt_time(t_sympy), "1 build", "not in ratios"),
        (f"baseline solve_ivp over {base_duration:g} s", fmt_time(median(t_base)),
         f"median of {base_runs}", f"nfev {sol.nfev}, njev {sol.njev}"),
        (f"baseline scaled to {duration:g} s", fmt_time(t_base_12),
         f"x {scale:g}" if scale != 1 else "measured",
         "rough upper estimate: the start transient is costlier" if scale != 1 else ""),
    ]
    print(table(rows, ("what", "wall", "stat", "note")))
    print()
    ratios = [
        ("baseline / redyn simulate(simulator=sim)", t_base_12 / med_reused),
        ("baseline / redyn integration loop", t_base_12 / med_loop),
        ("baseline / redyn simulate(model) from scratch", t_base_12 / med_scratch),
        ("baseline / redyn simulate(simulator=sim), CVODES", t_base_12 / median(walls["cvodes"])),
        ("redyn CVODES / redyn BDF (simulate)", median(walls["cvodes"]) / med_reused),
    ]
    print(table([(k, f"{v:.0f}x" if v >= 10 else f"{v:.2f}x") for k, v in ratios],
                ("speed ratio", "value")))
    target = "met" if med_reused <= 0.010 else "NOT met"
    verdict = ("not judged (baseline scaled from a shorter run)" if scale != 1
               else "met" if ratios[0][1] >= 500 else "NOT met")
    print(f"target redyn <= 10 ms per run (simulate with simulator): {target} "
          f"({med_reused * 1e3:.2f} ms); target ratio >= 500x: {verdict}")
    print()
    agree = [
        ("max |Δd| [m]", f"{max_dd:.3e}", f"at t = {at:.2f} s"),
        ("max |Δḋ| [m/s]", f"{max_ddot:.3e}", ""),
        ("max |Δd̈| [m/s²]", f"{max_dddot:.3e}", f"{max_dddot_rel:.1e} of max |d̈|"),
        ("max |Δq| [rad]", f"{max_q:.3e}", ""),
        ("max |ΔP| [Pa]", f"{max_p:.3e}", ""),
        ("|ΔP_cap(0)| [Pa]", f"{p0_err:.3e}", "initial static balance"),
    ]
    print(f"agreement redyn vs baseline over {sol.t[-1]:g} s ({n} samples), "
          f"max |Δu| of the inputs {u_err:.1e} V")
    print(table(agree, ("quantity", "max", "note")))
    print(f"agreement max |Δd| <= 1e-4 m: {'yes' if max_dd <= 1e-4 else 'NO'}")
    print()

    # -- the BDF's Newton tolerance: redyn's 0.03 against SciPy's min(0.03, sqrt(rtol)) -------
    from redyn.native.bdf import NEWTON_TOL  # noqa: PLC0415
    fine = simulate(model, simulator=Simulator(system, valve_inputs(model, None), 1e-9, None,
                                               method="cvodes"))
    bdf, scale_z = sims["bdf"].bdf, sims["bdf"].scale
    p_t0 = sims["bdf"].ode_parameters(system.parameter_vector(), 0.0)
    d_cols = [i for i, name in enumerate(system.state_names()) if name.startswith("d_")]
    rows = []
    for label, tol in ((f"redyn's {NEWTON_TOL:g}", NEWTON_TOL), ("SciPy's", None)):
        sol = bdf.solve(ref.z[0] / scale_z, p_t0, ref.t[1:], rtol=rtol, atol=rtol, newton_tol=tol)
        err = np.abs(sol.x * scale_z - fine.z[1:])[:, d_cols].max()
        rows.append((f"BDF, Newton tolerance {label}", str(sol.stats["nfev"]),
                     str(sol.stats["steps"]), f"{err:.2e} m"))
    print(table(rows, ("integration", "evaluations", "steps",
                       "max |Δd| to CVODES at rtol 1e-9")))
    print()

    # -- the exported C model's step, one call per 10 ms control period ----------------------
    step_walls, D_step = exported_step(model, 0.01, 1 if args.quick else 5)
    n_steps = len(D_step) - 1
    print(table([
        ("exported step(), 12 s in 10 ms periods", fmt_time(median(step_walls)),
         f"median of {len(step_walls)}", f"{fmt_time(median(step_walls) / n_steps).strip()} "
         f"per period, ctypes call included"),
        ("  max |Δd| to simulate(model)", f"{np.abs(D_step - ref.d).max():.1e} m", "",
         "inputs held over each period vs continuous"),
    ], ("what", "value", "stat", "note")))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
