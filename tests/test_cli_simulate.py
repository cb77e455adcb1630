"""`redyn simulate` as a user runs it: the first run and the traceback request as a
subprocess of ``python -m redyn``, the others by the CLI's ``main`` in-process
(tests/commands.run_cli: the same exit code, stdout and stderr, without a fresh interpreter
per command).

The subprocesses share the parent's compilation cache ($REDYN_CACHE), so the paper's
experiment compiles at most once for the whole test session.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from commands import run_cli

from redyn.native.cache import cache_dir


def run(*args, cwd, subprocess_=False):
    """``redyn ARGS`` in ``cwd``: in-process, or as a ``python -m redyn`` subprocess."""
    if not subprocess_:
        return run_cli(*args, cwd=cwd)
    env = dict(os.environ, REDYN_CACHE=str(cache_dir()), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "redyn", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def fingerprint(folder: Path):
    return {p.name: (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(folder.iterdir())}


def error_lines(proc):
    """The lines of stderr from the first 'redyn: error:' on."""
    lines = proc.stderr.strip().splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith("redyn: error:")]
    assert starts, proc.stderr
    return lines[starts[0]:]


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("cli")


@pytest.fixture(scope="module")
def first_run(work):
    proc = run("simulate", "--out", "out", cwd=work, subprocess_=True)
    return proc, work / "out"


def test_simulate_writes_csv_and_figures(first_run):
    proc, out = first_run
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["simulation.csv", "simulation.png",
                                                     "simulation.svg"]
    lines = (out / "simulation.csv").read_text().splitlines()
    assert lines[0].startswith("#") and "status: ok" in lines[0]
    header = [h.strip() for h in lines[1].split(",")]
    for col in ("t [s]", "d_lift [m]", "d_horizontal [m]", "ddot_lift [m/s]",
                "p_cap_lift [Pa]", "p_rod_horizontal [Pa]", "q_a_lift [m^3/s]", "u_lift [V]"):
        assert col in header, col
    data = np.loadtxt(out / "simulation.csv", delimiter=",", skiprows=2)
    assert data.shape == (1201, len(header))              # the paper's 12 s at 10 ms
    t = data[:, header.index("t [s]")]
    assert t[0] == 0 and t[-1] == pytest.approx(12.0)
    d = data[:, header.index("d_lift [m]")]
    assert d[0] == pytest.approx(1.3021312615, abs=1e-8)
    assert 0.902 < d.min() and d.max() < 1.502
    assert (out / "simulation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (out / "simulation.svg").read_bytes()[:2000]
    assert "simulation.csv" in proc.stdout and "(bdf," in proc.stdout


def test_method_cvodes_gives_the_same_run(first_run, work):
    proc = run("simulate", "--out", "cvodes", "--method", "cvodes", cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert "(cvodes," in proc.stdout
    bdf = np.loadtxt(first_run[1] / "simulation.csv", delimiter=",", skiprows=2)
    cvodes = np.loadtxt(work / "cvodes" / "simulation.csv", delimiter=",", skiprows=2)
    assert bdf.shape == cvodes.shape
    assert np.abs(bdf[:, 3:5] - cvodes[:, 3:5]).max() < 1e-6     # d_lift, d_horizontal


def test_second_run_refuses_to_overwrite(first_run, work):
    proc0, out = first_run
    assert proc0.returncode == 0
    before = fingerprint(out)
    proc = run("simulate", "--out", "out", cwd=work)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    lines = error_lines(proc)
    assert len(lines) == 1 and "exists" in lines[0] and "--force" in lines[0]
    assert fingerprint(out) == before


def test_force_replaces_the_files(work):
    out = work / "forced"
    first = run("simulate", "--out", "forced", "--duration", "0.5", cwd=work)
    assert first.returncode == 0, first.stderr
    before = fingerprint(out)
    again = run("simulate", "--out", "forced", "--duration", "1", "--force", cwd=work)
    assert again.returncode == 0, again.stderr
    after = fingerprint(out)
    assert set(after) == set(before)
    assert after["simulation.csv"] != before["simulation.csv"]
    data = np.loadtxt(out / "simulation.csv", delimiter=",", skiprows=2)
    assert data[-1, 0] == pytest.approx(1.0)


@pytest.mark.parametrize("args,message", [
    (["--input", "foo=1"], "unknown input 'foo'"),
    (["--input", "lift"], "NAME=EXPR"),
    (["--input", "lift=table:missing.csv"], "missing.csv"),
    (["--input", "lift=table:bad.csv"], "line 3"),
    (["--duration", "-1"], "duration"),
    (["--duration", "0"], "duration"),
    (["--duration", "nan"], "duration"),
    (["no_such_model"], "no built-in model"),
    (["--coordinates", "actuator", "luffing_boom"], "joint"),
])
def test_bad_arguments_give_one_line(work, args, message):
    (work / "bad.csv").write_text("t [s], u [V]\n0, 1\n1, abc\n")
    proc = run("simulate", *args, "--out", "bad_out", cwd=work)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    lines = error_lines(proc)
    assert len(lines) == 1, proc.stderr
    assert message in lines[0]
    assert not any((work / "bad_out").glob("simulation.*"))


BAD_EXPRESSIONS = {"lift=sin(t": "input 'lift'", "lift=__import__('os')": "__import__"}


@pytest.fixture(scope="module")
def bad_expression_runs(work):
    return {e: run("simulate", "--input", e, "--out", "bad_out", cwd=work)
            for e in BAD_EXPRESSIONS}


@pytest.mark.parametrize("expr", list(BAD_EXPRESSIONS))
def test_bad_expression_is_reported_without_traceback(bad_expression_runs, expr):
    proc = bad_expression_runs[expr]
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert BAD_EXPRESSIONS[expr] in error_lines(proc)[0]


@pytest.mark.parametrize("expr", list(BAD_EXPRESSIONS))
def test_bad_expression_message_is_one_message_with_a_caret(bad_expression_runs, expr):
    """cli.py documents it: one message line, then the expression and a caret under the
    bad column, nothing else (no traceback, no usage)."""
    lines = error_lines(bad_expression_runs[expr])
    text = expr.partition("=")[2]
    assert len(lines) in (1, 3), lines
    if len(lines) == 3:
        assert lines[1].strip() == text
        assert lines[2].strip() == "^"
        col = lines[2].index("^") - (len(lines[1]) - len(lines[1].lstrip()))
        assert 0 <= col <= len(text)


def test_unparseable_duration_is_rejected_by_the_parser(work):
    proc = run("simulate", "--duration", "abc", "--out", "bad_out", cwd=work)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "invalid float value: 'abc'" in proc.stderr.strip().splitlines()[-1]


def test_warnings_are_printed(work):
    proc = run("simulate", "--out", "violent", "--input", "lift=10*step(t-4)",
               "--input", "horizontal=-10*step(t-0.2)", cwd=work)
    assert proc.returncode == 0, proc.stderr
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("warning: ")]
    assert any("'horizontal' runs into an end stop at t = " in w for w in warnings)
    assert any("theta2 leaves its working range" in w for w in warnings)


def test_a_failed_run_keeps_its_partial_result(work, monkeypatch, capsys, forging):
    """The integrator gives up (max_steps tiny at the valve step): the command exits with 2
    and one message, and writes the run up to the failure (status: failed)."""
    import importlib

    from redyn import SimulationError
    from redyn.cli.app import main
    from redyn.plant.system import HydraulicSystem

    sim_module = importlib.import_module("redyn.plant.simulate")   # redyn.plant.simulate is the function
    sim = sim_module.Simulator(HydraulicSystem(forging),
                               sim_module.valve_inputs(forging, {"lift": "10*step(t-0.2)", "horizontal": "0"}),
                               1e-6, None, max_steps=10)
    with pytest.raises(SimulationError) as info:
        sim_module.simulate(forging, duration=1.0, simulator=sim)
    failure = info.value
    monkeypatch.setattr(sim_module, "simulate", lambda *a, **k: (_ for _ in ()).throw(failure))
    out = work / "failed"
    assert main(["simulate", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("redyn: error:")]
    assert len(lines) == 1 and "the integrator failed" in lines[0]
    assert f"is in {out / 'simulation.csv'}" in lines[0] and "Traceback" not in err
    text = (out / "simulation.csv").read_text().splitlines()
    assert "status: failed" in text[0]
    assert len(text) - 2 == len(failure.result.t)


def test_traceback_on_request(work):
    """Errors are one line; --traceback shows the Python traceback for a bug report."""
    plain = run("simulate", "--duration", "-1", cwd=work, subprocess_=True)
    assert plain.returncode == 2 and "Traceback" not in plain.stderr
    full = run("--traceback", "simulate", "--duration", "-1", cwd=work, subprocess_=True)
    assert full.returncode != 0 and "Traceback" in full.stderr and "InputError" in full.stderr
