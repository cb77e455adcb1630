"""Supplies whose pressure is a state: a fixed-displacement pump with a relief valve, and a
load-sensing pump shared by two valves (flow sharing when it saturates).

The crane of tests/data/crane_circuit.toml with its supply replaced; the supply line's
equation and the valves' edge flows are written again by hand (test_circuits.hand_rhs's
helpers), and the runs are checked against their physics: the relief holds its setting,
the pump's flow balances, the LS pump keeps its margin and shares its flow, and the oil
volume balances over a run.
"""

import math

import numpy as np
import pytest
from scipy.integrate import trapezoid
from test_circuits import CYL, FILE, P_T, RHO, beta, edges, root

import redyn
from redyn.plant.system import HydraulicSystem

SUPPLY = 'kind = "constant"\npressure = "16 MPa"'
PUMP = ('kind = "pump_relief"\npump_flow = "30 L/min"\nrelief_setting = "15 MPa"\n'
        'relief_override = "1.5 MPa"\nline_volume = "0.5 L"')
QP, PCR, DPOV, VS = 30e-3 / 60, 15e6, 1.5e6, 0.5e-3
LS = ('kind = "load_sensing"\nmargin = "2 MPa"\nflow_limit = "10 L/min"\n'
      'max_pressure = "18 MPa"\nline_volume = "0.5 L"\nregulator_band = "0.3 MPa"')
QMAX, MARGIN, BAND = 10e-3 / 60, 2e6, 0.3e6
PC_GAIN = 2e-6                   # m², both sections: 8.1 l/min each at the 2 MPa margin


def crane_with(tmp_path, supply, name, inputs=None, compensated=False, initial=None):
    text = FILE.read_text().replace(SUPPLY, supply)
    if compensated:                       # both valves: pressure-compensated (LUDV)
        for a, nxt in (("lift", "[actuators.jib]"), ("jib", "[experiment]")):
            start = text.index(f"[actuators.{a}.valve]\n") + len(f"[actuators.{a}.valve]\n")
            text = (text[:start] + f'kind = "pressure_compensated"\nvalve_gain = 0.1\n'
                    f'gmax_cap = {PC_GAIN}\ngmax_rod = {PC_GAIN}\nflow_gain_polynomial = [1.0]'
                    "\n\n" + text[text.index(nxt):])
    if inputs:
        text = text.replace('inputs = { lift = "3*sin(pi*t)", jib = "-2*sin(2*pi*t)" }',
                            f"inputs = {inputs}")
    if initial:
        text = text.replace("sample_period = 0.01", f"sample_period = 0.01\n{initial}")
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return redyn.load_model(path)


def smooth_ramp(x, w):
    c = min(max(x, 0.0), w)
    return c * c / (2 * w) + max(x - w, 0.0)


def drawn(x_lift, x_jib, p, ps):
    """Flow [m³/s] each 4/3 valve draws from the supply line (P->A + P->B), by hand."""
    out = []
    for i, x in enumerate((x_lift, x_jib)):
        pa, _, pb, _ = edges(i, x)
        k = CYL[i]["Cd"] * math.sqrt(2 / RHO)
        out.append(k * (pa * root(ps - p[2 * i]) + pb * root(ps - p[2 * i + 1])))
    return out


def test_pump_supply_line_against_the_hand_written_equation(tmp_path):
    s = HydraulicSystem(crane_with(tmp_path, PUMP, "pump"), "joint")
    assert s.state_names()[-1] == "p_supply" and s.n_z == 10
    assert {"supply.pump_flow", "supply.relief_setting", "supply.line_volume"} <= set(
        s.parameter_names)
    pv, rng = s.parameter_vector(), np.random.default_rng(3)
    for _ in range(30):
        p = rng.uniform(0.5e6, 15e6, 4)
        ps, u = rng.uniform(0.5e6, 18e6), rng.uniform(-10, 10, 2)
        xs = rng.uniform(-1, 1)
        z = np.concatenate([np.radians([30, -70]), [0.1, -0.1], p, [xs, ps]])
        q_r = QP * smooth_ramp(ps - PCR, 1e5) / DPOV
        ref = beta(ps) / VS * (QP - q_r - sum(drawn(0.1 * u[0], xs, p, ps)))
        ours = float(np.array(s.rhs(0, z, u, pv)).ravel()[-1])
        assert ours == pytest.approx(ref, rel=1e-9, abs=1e-3)


def test_relief_holds_its_setting_and_the_pump_flow_balances(tmp_path):
    model = crane_with(tmp_path, PUMP, "relief", inputs='{ lift = "0", jib = "0" }',
                       initial="initial_supply_pressure = \"4 MPa\"")
    r = redyn.simulate(model, duration=0.5, rtol=1e-8)
    out = _outputs(model, r)
    # all of the pump flow over the relief: Q_p = Q_p ramp(p - P_cr)/dP_ov, the linear
    # characteristic with its cracking corner rounded over 0.1 MPa, solved here by Brent
    from scipy.optimize import brentq

    held = brentq(lambda p: QP * smooth_ramp(p - PCR, 1e5) / DPOV - QP, PCR, PCR + 3 * DPOV,
                  xtol=1e-6)
    assert abs(held - (PCR + DPOV)) <= 0.5e5     # the unrounded law's P_cr + dP_ov
    assert out["p_supply"][0] == 4e6
    assert abs(out["p_supply"][-1] - held) < 1e3
    assert out["p_supply"].max() < held + 1e3
    assert out["q_relief"][-1] == pytest.approx(QP, rel=1e-4)
    # the rest state of a pump supply is the relief's
    s = HydraulicSystem(model)
    assert s.equilibrium(model.mechanism.experiment.initial_q, 2e6)[-1] == pytest.approx(held)


def test_oil_volume_balances_over_a_run_of_the_pump_supply(tmp_path):
    model = crane_with(tmp_path, PUMP, "balance", inputs='{ lift = "6*sin(pi*t)", jib = '
                       '"-5*sin(2*pi*t)" }')
    r = redyn.simulate(model, duration=1.0, rtol=1e-9, output_period=1e-3)
    s, out = HydraulicSystem(model), _outputs(model, r)
    pv = s.parameter_vector()
    zdot = np.array([np.array(s.rhs(0, z, u, pv)).ravel() for z, u in zip(r.z, r.u)])
    rate = {n: zdot[:, k] for k, n in enumerate(s.state_names())}
    # what enters the line's volumes from the pump, minus relief and the tank returns of
    # the valves' A->T, B->T edges (by hand) ...
    tank = []
    for k in range(len(r.t)):
        q = []
        for i, x in enumerate((0.1 * r.u[k, 0], r.z[k, s.state_names().index("x_v_jib")])):
            _, at, _, bt = edges(i, x)
            kk = CYL[i]["Cd"] * math.sqrt(2 / RHO)
            q.append(kk * (at * root(r.p_cap[k, i] - P_T) + bt * root(r.p_rod[k, i] - P_T)))
        tank.append(sum(q))
    net_in = trapezoid(out["q_pump"] - out["q_relief"] - np.array(tank), r.t)
    # ... is what the chambers and the line stored: dV and V dp/beta
    stored, V_line = 0.0, VS
    for i, (c, a) in enumerate(zip(CYL, ("lift", "jib"))):
        x = r.d[:, i] - c["s_min"]
        v1, v2 = c["A"] * x, c["A"] * (c["stroke"] - x)
        stored += (v1[-1] - v1[0]) + (v2[-1] - v2[0])
        stored += trapezoid(v1 * rate[f"p_cap_{a}"] / [beta(p) for p in r.p_cap[:, i]], r.t)
        stored += trapezoid(v2 * rate[f"p_rod_{a}"] / [beta(p) for p in r.p_rod[:, i]], r.t)
    stored += trapezoid(V_line * rate["p_supply"] / [beta(p) for p in out["p_supply"]], r.t)
    gross = trapezoid(out["q_pump"], r.t)
    assert abs(net_in - stored) < 1e-9 * gross, (net_in, stored, gross)
    assert np.ptp(r.d[:, 0]) > 0.05


def test_load_sensing_keeps_its_margin_and_shares_its_flow(tmp_path):
    model = crane_with(tmp_path, LS, "ls", compensated=True)
    r = redyn.simulate(model, {"lift": "step(t - 0.05)*4.9", "jib": "step(t - 0.05)*0.0"},
                       duration=0.6, rtol=1e-8)
    out = _outputs(model, r)
    assert out["p_supply"][0] == pytest.approx(P_T + MARGIN)          # standby
    late = r.t > 0.3
    margin = out["p_supply"][late] - out["p_ls"][late]
    assert np.all(margin <= MARGIN + 1e3) and np.all(margin > MARGIN - BAND)
    assert np.allclose(out["p_ls"][late], r.p_cap[late, 0], rtol=1e-9)  # the lift's load
    q = out["q_supply"][late, 0]
    demand = 0.49 * PC_GAIN * math.sqrt(2 * MARGIN / RHO)     # x_v = 0.49, the full margin
    assert np.all(q < QMAX) and q.mean() == pytest.approx(demand, rel=0.05)

    r = redyn.simulate(model, {"lift": "step(t - 0.05)*9.9", "jib": "step(t - 0.05)*-9.9"},
                       duration=0.6, rtol=1e-8)
    out = _outputs(model, r)
    late = r.t > 0.45
    q = out["q_supply"][late]
    # the demand, 2 x 8 l/min at the margin, exceeds the pump's 10 l/min: it saturates,
    # the line's oil evening out what the pump cannot (decaying oscillations)
    assert np.all(out["q_pump"][late] > 0.99 * QMAX)
    assert q.sum(axis=1).mean() == pytest.approx(QMAX, rel=0.02)
    # equal sections share equally: each meters with the drop p_s - p_LS, bounded by its
    # own p_s - P_port (the rounded min, by hand, over the valve's 0.1 MPa band)
    ps, pls = out["p_supply"][late], out["p_ls"][late]
    drops = [hand_ls_drop(ps, pls, port) for port in (r.p_cap[late, 0], r.p_rod[late, 1])]
    assert np.all(drops[0] > 1e5) and np.all(drops[1] > 1e5)     # turbulent: q ~ sqrt(dp)
    assert np.allclose(q[:, 0] / q[:, 1], np.sqrt(drops[0] / drops[1]), rtol=1e-9)
    sharing = out["p_supply"][late] - out["p_ls"][late]
    assert np.all(sharing < 0.5 * MARGIN)                 # the drop of every section sank


def hand_ls_drop(ps, pls, port, w=1e5):
    """The meter-in drop [Pa] of a compensated section on a load-sensing supply: min(p_s -
    p_LS, p_s - P_port), rounded by the parabola (a+b)/2 - ((a-b)² + w²)/(4w) where
    |a - b| < w, then clamped at 0 (2x²/w - x³/w² on [0, w])."""
    a, b = np.asarray(ps - pls, float), np.asarray(ps - port, float)
    m = np.where(np.abs(a - b) < w, (a + b) / 2 - ((a - b) ** 2 + w * w) / (4 * w),
                 np.minimum(a, b))
    c = np.clip(m, 0, w)
    return np.where(m >= w, m, c * c * (2 * w - c) / (w * w))


def _outputs(model, r):
    """The supply's series of a run (p_supply, q_pump, q_relief, q_supply (N, m), p_ls)."""
    s = HydraulicSystem(model)
    names = list(s.outputs)
    f = s.output_function.map(len(r.t))
    vals = f(r.t[None, :], r.z.T, r.u.T, np.repeat(s.parameter_vector()[:, None], len(r.t), 1))
    return {k: (np.array(v).T if np.array(v).shape[0] > 1 else np.ravel(np.array(v)))
            for k, v in zip(names, vals) if k.startswith(("p_supply", "q_", "p_ls"))}


def test_codegen_exports_the_pump_circuit(tmp_path):
    """The exported C of a circuit with a pump supply (its pressure a state) and spool
    agrees with the library to 1e-12 and documents the supply pressure state."""
    import ctypes
    import subprocess

    from redyn.export.c import export_c
    from redyn.native.cache import compiler

    cc = compiler()
    if cc is None:
        pytest.skip("no C compiler")
    model = crane_with(tmp_path, PUMP, "cg")
    export_c(model, tmp_path / "c")
    c_file, lib_file = tmp_path / "c" / "redyn_crane_circuit.c", tmp_path / "libcg.so"
    proc = subprocess.run([cc, "-O0", "-shared", "-fPIC", str(c_file), "-o", str(lib_file),
                           "-lm"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    header = (tmp_path / "c" / "redyn_crane_circuit.h").read_text()
    assert "p_supply [Pa]" in header and "supply.relief_setting" in header
    lib, s = ctypes.CDLL(str(lib_file)), HydraulicSystem(model)
    fn, nz = lib.redyn_crane_circuit_rhs, s.n_z
    fn.restype = ctypes.c_int
    ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    rng, pv = np.random.default_rng(5), s.parameter_vector()
    for _ in range(5):
        z = s.state(np.radians([rng.uniform(15, 45), rng.uniform(-95, -45)]),
                    rng.uniform(-0.2, 0.2, 2), rng.uniform(1e6, 15e6, 2),
                    rng.uniform(1e6, 15e6, 2), spool=[rng.uniform(-1, 1)],
                    supply=rng.uniform(5e6, 16e6))
        u, out = rng.uniform(-10, 10, 2), np.zeros(nz)
        assert fn(ctypes.c_double(0.0), ptr(z), ptr(u), ptr(pv), ptr(out)) == 0
        ref = np.array(s.rhs(0, z, u, pv)).ravel()
        assert np.max(np.abs(out - ref) / (np.abs(ref) + 1e-9 * np.abs(ref).max())) < 1e-12


def test_fmu_export_carries_a_pump_supply(tmp_path):
    """The FMU of a pump supply (once refused): p_supply a state and an output, its start
    tunable (tests/test_fmu_circuits.py runs such FMUs)."""
    from redyn.export.fmu.csource import fmu_sources

    model = crane_with(tmp_path, PUMP, "fmu")
    names = [v.name for v in fmu_sources(model, 2, "both").interface.variables]
    assert {"p_supply", "initial.p_supply", "z.p_supply", "supply.relief_setting"} <= set(names)


def test_load_sensing_pump_returns_to_standby_when_the_valve_closes(tmp_path):
    """4/3 valves on load sensing: the lift opens from 0.05 s to 0.5 s; once it closes
    the pump destrokes and its unloading valve bleeds the line down to P_T + margin."""
    model = crane_with(tmp_path, LS, "standby", inputs='{ lift = "4*step(0.5-t)*step(t-0.05)",'
                       ' jib = "0" }')
    r = redyn.simulate(model, duration=1.0, rtol=1e-8, output_period=1e-3)
    assert set(r.supply) == {"p_supply", "q_pump", "q_relief", "q_supply", "p_ls"}
    ps = r.supply["p_supply"]
    assert ps[np.searchsorted(r.t, 0.45)] > P_T + MARGIN + 2e6       # loaded while open
    late = r.t > 0.8
    assert np.all(np.abs(ps[late] - (P_T + MARGIN)) < 1e4), ps[late].max()
    assert np.all(r.supply["p_ls"][late] == P_T)
    assert r.supply["q_relief"][(r.t > 0.5) & (r.t < 0.6)].max() > 0   # the bleed opened


def test_no_oil_flows_uphill_into_the_load_sensing_line(tmp_path):
    """Both compensated sections step open from rest at 0.1 s: no section ever pushes oil
    from its chamber into the supply line (the reviewer's -1.7 l/min at 0.1017 s)."""
    model = crane_with(tmp_path, LS, "uphill", compensated=True,
                       inputs='{ lift = "8*step(t-0.1)", jib = "-5*step(t-0.1)" }')
    text = model.mechanism.source
    r = redyn.simulate(model, duration=0.4, rtol=1e-8, output_period=1e-4)
    assert r.status == "ok", text
    assert r.supply["q_supply"].min() >= 0.0


def test_flow_sharing_of_two_sections_at_different_openings_by_hand(tmp_path):
    """A saturated LS pump (p_s 0.5 MPa above p_LS), two compensated sections at different
    openings and loads: each passes g sigma sqrt(2/rho) sqrt(drop) with its drop written
    by hand (p_s - p_LS, bounded by its own p_s - P_port); the line's rate is the pump's
    regulator minus their sum."""
    model = crane_with(tmp_path, LS, "share", compensated=True)
    s = HydraulicSystem(model, "joint")
    pv = s.parameter_vector()
    p = np.array([9e6, 2e6, 3e6, 5e6])          # lift cap 9 MPa: the highest load
    ps = 9.5e6
    z = np.concatenate([np.radians([30, -70]), [0, 0], p, [ps]])
    u = np.array([7.0, -3.0])                   # x_v = 0.7 (P->A) and -0.3 (P->B)
    out = dict(zip(s.outputs, (np.ravel(np.array(v)) for v in s.output_function(0, z, u, pv))))
    pls = p[0]                                   # both LS ports open: the lift's cap
    assert out["p_ls"][0] == pytest.approx(pls, rel=1e-15)
    k = math.sqrt(2 / RHO)
    q_lift = PC_GAIN * 0.7 * k * math.sqrt(float(hand_ls_drop(ps, pls, p[0])))
    q_jib = PC_GAIN * 0.3 * k * math.sqrt(float(hand_ls_drop(ps, pls, p[3])))
    assert float(hand_ls_drop(ps, pls, p[3])) == ps - pls   # the jib: p_s - p_LS exactly
    assert out["q_supply"] == pytest.approx([q_lift, q_jib], rel=1e-12)
    # the pump at full flow: its target p_LS + 2 MPa lies a regulator band (0.3 MPa) above
    rate = np.array(s.rhs(0, z, u, pv)).ravel()[-1]
    assert rate == pytest.approx(beta(ps) / VS * (QMAX - q_lift - q_jib), rel=1e-9)


def test_simulate_reports_the_supply_series(tmp_path):
    model = crane_with(tmp_path, PUMP, "series")
    r = redyn.simulate(model, duration=0.05, rtol=1e-8)
    names = [c[0] for c in r.columns()]
    for col in ("p_supply", "q_pump", "q_relief", "q_supply_lift", "q_supply_jib"):
        assert col in names, col
    units = {n: u for n, u, _ in r.columns()}
    assert units["p_supply"] == "Pa" and units["q_supply_lift"] == "m^3/s"
    ref = _outputs(model, r)
    assert np.array_equal(r.supply["p_supply"], ref["p_supply"])
    assert np.array_equal(r.supply["q_supply"], ref["q_supply"])
    assert "p_ls" not in r.supply
    assert redyn.simulate(redyn.load_model(FILE), duration=0.02).supply == {}
