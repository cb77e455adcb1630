"""A run's bad duration, output period or rtol named by its option on the command line
(``--output-period``), by its argument in Python (``InputError.argument``, cli/common.py
``named_option``): before, ``redyn sweep --output-period 0`` said "the output period must
be ..." without naming the option."""

from __future__ import annotations

import pytest

import redyn
from redyn.cli.app import main
from redyn.errors import InputError


@pytest.mark.parametrize("argv, option", [
    (["sweep", "forging_manipulator", "--param", "payload.mass=1,2", "--output-period", "0"],
     "--output-period"),
    (["sweep", "forging_manipulator", "--param", "payload.mass=1,2", "--rtol", "2"], "--rtol"),
    (["sweep", "forging_manipulator", "--param", "payload.mass=1,2", "--duration", "-1"],
     "--duration"),
    (["simulate", "--output-period", "0"], "--output-period"),
    (["simulate", "--rtol", "1e-30"], "--rtol"),
    (["simulate", "--controller", "pi", "--control-period", "-0.01"], "--control-period"),
])
def test_cli_names_the_option(argv, option, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"error: {option}: " in err and "Traceback" not in err, err
    assert not out.exists() or not any(out.iterdir())


def test_python_names_the_argument():
    with pytest.raises(InputError, match="^the output period must") as e:
        redyn.simulate(redyn.load_model("forging_manipulator"), output_period=0)
    assert e.value.argument == "output_period" and "--" not in str(e.value)
    with pytest.raises(InputError, match="^rtol must") as e:
        redyn.sweep("forging_manipulator", {"payload.mass": [1, 2]}, rtol=5)
    assert e.value.argument == "rtol"
