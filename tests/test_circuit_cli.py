"""The commands on a circuit written in the model file (tests/data/crane_circuit.toml: zero
dead volumes, 4/3 valves, a formula bulk modulus, Stribeck friction, a spool, both chamber
pressures at the start): synth and identify (written back into the file's inline edge
tables), feedforward and closed-loop simulate; what they cannot handle is refused by name."""

from pathlib import Path

import numpy as np
import pytest
from commands import run_cli

import redyn

FILE = Path(__file__).parent / "data" / "crane_circuit.toml"
REST = ('initial_pressures = { lift = { cap = "8 MPa", rod = "2 MPa" }, jib = { cap = "3 MPa",'
        ' rod = "4 MPa" } }')
PUMP = ('kind = "pump_relief"\npump_flow = "30 L/min"\nrelief_setting = "15 MPa"\n'
        'relief_override = "1.5 MPa"\nline_volume = "0.5 L"')


def crane(tmp_path, name="crane", old=REST, new='initial_rod_pressure = "2 MPa"'):
    path = tmp_path / f"{name}.toml"
    path.write_text(FILE.read_text().replace(old, new))
    return path


def test_synth_and_identify_write_inline_edge_fields_back(tmp_path):
    path = crane(tmp_path)
    r = run_cli("synth", str(path), "--out", "run.csv", "--duration", "1", "--no-spool",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "lift.dead_volume_cap                        0   (+0 absolute" in r.stdout
    r = run_cli("identify", "run.csv", "--model", str(path), "--param", "jib.valve.PA.area",
                "lift.valve.PA.overlap", "jib.valve.PB.overlap", "--starts", "1",
                "--out", "fit", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    written = (tmp_path / "fit" / "crane_circuit_identified.toml").read_text()
    line = next(x for x in written.splitlines() if x.startswith('PA = { area = "6 mm^2"'))
    assert line.startswith('PA = { area = "6 mm^2", overlap = 0.0') and "# identified" in line
    assert 'PB = { area = "4 mm^2", overlap = ' in written         # a default field added
    fit = redyn.load_model(tmp_path / "fit" / "crane_circuit_identified.toml")
    edges = fit.mechanism.actuators["jib"].hydraulics.valve.values
    assert edges["PA.area"] == pytest.approx(4e-6, rel=1e-2) and edges["PA.area"] != 4e-6


def test_identify_fails_before_the_fit_on_a_field_it_cannot_write(tmp_path):
    # an edge written with TOML dotted keys: no inline table, no [ ... .PA] table to edit
    path = crane(tmp_path, "dotted", 'PA = { area = "4 mm^2" }\nAT', 'PA.area = "4 mm^2"\nAT')
    r = run_cli("synth", str(path), "--out", "run.csv", "--duration", "0.2", "--no-spool",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = run_cli("identify", "run.csv", "--model", str(path), "--param", "jib.valve.PA.area",
                cwd=tmp_path)
    assert r.returncode != 0
    assert "to write 'jib.valve.PA.area'" in r.stderr and "identifying [" not in r.stderr


def test_control_commands_on_the_crane(tmp_path):
    r = run_cli("feedforward", str(FILE), "--trajectory", "lift=1.12+0.02*sin(t)",
                "--duration", "0.5", "--out", "ff", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    head = (tmp_path / "ff" / "feedforward.csv").read_text().splitlines()
    assert "u_lift [V]" in next(x for x in head if x.startswith("t [s]"))
    r = run_cli("simulate", str(FILE), "--controller", "model-based", "--reference",
                "lift=1.12+0.02*sin(t)", "--duration", "0.5", "--out", "mb", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "tracking error" in r.stdout


def test_closed_loop_starts_from_the_experiments_chamber_pressures():
    """The PI controller (its valve gain and deadband read from the 4/3 valves) from the
    experiment's initial_pressures form."""
    from redyn.control import simulate_closed_loop

    model = redyn.load_model(FILE)
    r = simulate_closed_loop(model, "pi", 1e-3, duration=0.05)
    assert r.status == "ok"
    assert np.allclose([r.p_cap[0, 0], r.p_rod[0, 0], r.p_cap[0, 1], r.p_rod[0, 1]],
                       [8e6, 2e6, 3e6, 4e6])


def test_feedforward_inverts_a_supply_with_a_pressure_state(tmp_path):
    """Refused before (issue 22): the pump with relief valve's steady pressure along the
    motion (control/supply_inverse.py)."""
    path = crane(tmp_path, "pump", 'kind = "constant"\npressure = "16 MPa"', PUMP)
    r = run_cli("feedforward", str(path), "--duration", "0.2", "--out", "ff", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "ff" / "feedforward.csv").exists()


def test_design_limits_of_a_pump_supply_use_its_highest_pressure(tmp_path):
    from redyn.hydraulics.pump_relief import PumpReliefSupply
    from redyn.identification.design_limits import DesignLimits, resolve_limits
    from types import SimpleNamespace

    from redyn.plant.system import HydraulicSystem

    model = redyn.load_model(crane(tmp_path, "pump", 'kind = "constant"\npressure = "16 MPa"',
                                   PUMP))
    s = HydraulicSystem(model)
    pm = SimpleNamespace(system=s, p_nominal=s.parameter_vector())
    lim = resolve_limits(model, DesignLimits(), pm, None)
    relief = PumpReliefSupply(30e-3 / 60, 15e6, 1.5e6, 0.5e-3, 2e5).highest_pressure()
    assert lim["pressure_ceiling"] == relief
    assert np.allclose(lim["voltage"], [10.0, 10.0])       # 1/k_v of the [valve] tables
