"""The benchmark scripts run (``main(["--quick"])``) and print their tables, so they cannot
rot. No timing assertions here: the targets live in the benchmarks' printed ratios."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
NUMBER = re.compile(r"\d+(\.\d+)?(e[+-]?\d+)?")


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(name: str, capsys) -> str:
    assert _load(name).main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert out.strip(), f"{name} printed nothing"
    return out


def test_bench_dynamics_quick(capsys):
    out = _run("bench_dynamics", capsys)
    for label in ("model.forward_dynamics", "model.actuator_space", "model.joint_space",
                  "model._fd (raw CasADi)", "model._fd.map(10000)", "redyn.load_model",
                  "ratio redyn / baseline", "n_instructions"):
        assert label in out
    ratios = [line for line in out.splitlines() if line.startswith(("raw per call",
                                                                   "batch per state"))]
    assert len(ratios) == 2 and all(NUMBER.search(r) for r in ratios)


def test_bench_simulate_quick(capsys):
    pytest.importorskip("sympy")
    out = _run("bench_simulate", capsys)
    for label in ("redyn simulate(model, simulator=sim)", "fresh REDYN_CACHE",
                  "second call, cached", "baseline solve_ivp", "baseline / redyn",
                  "redyn with method='cvodes'", "redyn CVODES / redyn BDF", "max |Δd| [m]",
                  "exported step(), 12 s in 10 ms periods"):
        assert label in out
    line = next(x for x in out.splitlines() if x.startswith("max |Δd| [m]"))
    assert NUMBER.search(line.split("]", 1)[1])


def test_bench_peers_quick(capsys):
    out = _run("bench_peers", capsys)
    assert "redyn" in out and NUMBER.search(out)


def test_bench_design_quick(capsys):
    out = _run("bench_design", capsys)
    for label in ("baseline: one sensitivity simulation", "design_experiment, 2 s",
                  "design / baseline"):
        assert label in out
    assert NUMBER.search(out.split("design / baseline:", 1)[1])


def test_bench_control_quick(capsys):
    out = _run("bench_control", capsys)
    for label in ("model.forward_dynamics", "linearize", "built-in pi",
                  "built-in model-based", "Python P (callable)", "BDF carried across",
                  "repeated plain redyn.simulate(model)"):
        assert label in out


def test_bench_draw_quick(capsys):
    out = _run("bench_draw", capsys)
    for label in ("drawing", "animation", "workspace diagram"):
        assert label in out


def test_bench_inertial_quick(capsys):
    out = _run("bench_inertial", capsys)
    for label in ("masses as parameters", "masses as numbers (before)",
                  "compile-cache files added by the sweep", "payloads / 20 plain runs"):
        assert label in out
    line = next(x for x in out.splitlines() if x.startswith("compile-cache files added"))
    assert line.split()[-1] == "0"


def test_lagrangian_baseline_skips_slewing_machine_with_reason():
    """The planar Lagrangian baseline has no slewing machine (it used to fail deep inside
    with "'SwingDrive' object has no attribute 'barrel_link'"): a NoBaseline naming the
    machine and why, which bench_peers prints as "oracle baseline skipped"."""
    import redyn  # noqa: PLC0415

    lb = _load("lagrangian_baseline")
    model = redyn.load_model("slewing_excavator")
    with pytest.raises(lb.NoBaseline, match=r"'slewing_excavator' slews .*'psi'.* planar"):
        lb.baseline(model)
    assert "oracle baseline skipped" in (BENCHMARKS / "bench_peers.py").read_text()
