"""A sweep refuses, before any run, a distribution that draws outside what its parameter
admits (sweep/spec.py ``check_distributions``, by ``mechanism.admissible_parameter``; a
normal or lognormal up to 6 standard deviations, beyond which 2e-9 of draws lie):
before, ``normal`` for a leakage or ``uniform(0, ...)`` for a link's mass started the sweep
and reported the runs that drew a refused value as errors."""

from __future__ import annotations

import math

import pytest

import redyn
from redyn.cli.app import main
from redyn.errors import InputError
from redyn.sweep import engine
from redyn.sweep.spec import Distribution, check_distributions

NAMES = ("lift.leakage", "links.gripper.mass", "lift.deadband", "links.gripper.com_x",
         "supply_pressure", "payload.mass")


@pytest.fixture
def no_runs(monkeypatch):
    def run(*args, **kwargs):
        raise AssertionError("a run started")
    monkeypatch.setattr(engine, "run", run)


@pytest.mark.parametrize("name, spec, words", [
    ("lift.leakage", "normal(1e-13, 5e-14)",
     ["'lift.leakage' must be ≥ 0", "normal(1e-13, 5e-14)", "lognormal(1e-13, 0.5)"]),
    ("links.gripper.mass", "uniform(0, 2000)", ["'links.gripper.mass'", "uniform(0, 2000)",
                                                "> 0 (a link has mass"]),
    ("lift.deadband", "lognormal(0.3, 0.5)", ["'lift.deadband' must be in [0, 1)",
                                              "reaches 0.01494 .. 6.026", "uniform(low, high)"]),
    ("supply_pressure", "normal(2e7, 4e6)", ["must be > 0", "reaches -4e+06 .. 4.4e+07",
                                             "lognormal(2e+07, 0.2)"]),
    ("lift.deadband", "uniform(0.5, 1)", ["uniform(0.5, 1) draws values outside"]),
])
def test_refused_before_any_run(name, spec, words, no_runs):
    with pytest.raises(InputError) as e:
        redyn.sweep("forging_manipulator", {name: spec}, n=3, duration=0.2, workers=0)
    assert all(w in str(e.value) for w in words), str(e.value)


@pytest.mark.parametrize("name, spec", [
    ("lift.leakage", "lognormal(1e-13, 0.5)"), ("lift.leakage", "uniform(0, 1e-12)"),
    ("links.gripper.mass", "uniform(1, 2000)"), ("links.gripper.mass", "lognormal(900, 0.1)"),
    ("lift.deadband", "uniform(0, 0.2)"), ("links.gripper.com_x", "normal(0.1, 0.5)"),
    ("supply_pressure", "uniform(1e7, 2e7)"), ("supply_pressure", "normal(2e7, 3e6)"),
    ("lift.deadband", "lognormal(0.05, 0.2)"),    # 0.05 e^1.2 = 0.17 < 1
    ("not_a_parameter", "normal(0, 1)"),          # a variable of an input: any number
])
def test_admitted(name, spec):
    check_distributions({name: spec}, NAMES)


def test_the_supports():
    assert Distribution("uniform", 1, 2).support == (1, 2)
    lo, hi = Distribution("lognormal", 1, 2).support
    assert 0 < lo < 1e-300 and hi > 1e300
    lo, hi = Distribution("normal", 1, 2).support
    assert lo == -hi and hi > 1e300
    assert Distribution("normal", 1, 2).bulk == (-11, 13)
    assert Distribution("lognormal", 2, 0.5).bulk == pytest.approx((2 * math.exp(-3),
                                                                    2 * math.exp(3)))


def test_cli_refuses_with_exit_2(tmp_path, capsys, no_runs):
    out = tmp_path / "s"
    assert main(["sweep", "forging_manipulator", "--param", "lift.leakage=normal(1e-13,5e-14)",
                 "--n", "2", "--duration", "0.2", "--workers", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "lift.leakage" in err and "normal" in err and "Traceback" not in err, err
    assert not out.exists() or not any(out.iterdir())
