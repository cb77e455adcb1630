"""`redyn model show` as a user runs it: `python -m redyn` in a subprocess for the first
command, the CLI's ``main`` in-process for the others (tests/commands.run_cli: the same
exit code and output without a fresh interpreter each).

Output of the built-ins contains M and the canonical check values (to the digits printed);
bad or missing model files exit non-zero with one line on stderr naming the file and the
field, and never a traceback.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import oracle  # noqa: E402
from commands import run_cli  # noqa: E402
from test_dynamics import check_table  # noqa: E402

REFERENCE = oracle.FORGING_TOML
FORGING_TEXT = (resources.files("redyn.models") / "forging_manipulator.toml").read_text()
_NUM = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def run(*args, subprocess_=False):
    """``redyn ARGS``: in-process, or as a ``python -m redyn`` subprocess."""
    if not subprocess_:
        return run_cli(*args, cwd=Path.cwd())
    return subprocess.run([sys.executable, "-m", "redyn", *args], capture_output=True,
                          text=True, timeout=120)


def blocks(stdout: str) -> dict[str, list[tuple[float, float]]]:
    """{label: [(value, half a unit in its last printed digit)]} of the "label:" blocks
    (a label line ends with ':' and is followed by the numpy print of an array)."""
    out, label = {}, None
    for line in stdout.splitlines():
        if line.endswith(":") and not line[:1].isspace():
            label = None if line.startswith("at q") else line[:-1]
            if label is not None:
                out[label] = []
        elif label is not None and line.lstrip().startswith("["):
            for tok in _NUM.findall(line):
                mant, _, e = tok.lower().partition("e")
                dec = len(mant.split(".")[1]) if "." in mant else 0
                out[label].append((float(tok), 0.5 * 10.0 ** ((int(e) if e else 0) - dec)))
        elif line.strip():
            label = None
    return out


def assert_printed(printed, expected, what, rel=0.0):
    """Each printed value equals the expected one to the printed digits (plus the digits
    of the expected value when it is itself a rounded (value, half) pair)."""
    assert len(printed) == len(expected), f"{what}: {len(printed)} values, expected {len(expected)}"
    for (v, half), e in zip(printed, expected):
        want, ehalf = e if isinstance(e, tuple) else (e, 0.0)
        assert abs(v - want) <= half + ehalf + rel * abs(want), f"{what}: printed {v}, want {want}"


@pytest.fixture(scope="module")
def forging_out():
    r = run("model", "show", subprocess_=True)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def boom_out():
    r = run("model", "show", "luffing_boom")
    assert r.returncode == 0, r.stderr
    return r


def test_show_forging_contains_M_and_check_values(forging_out):
    out = forging_out.stdout
    assert "Traceback" not in out + forging_out.stderr
    assert "forging_manipulator" in out and "M (kg m^2):" in out
    b = blocks(out)
    chk = check_table(REFERENCE)
    for label, key in (("d (m)", "d"), ("J = dd/dq (m/rad)", "J"), ("M (kg m^2)", "M"),
                       ("G (N m)", "G"), ("D_d (kg)", "D_actuator"), ("G_d (N)", "G_actuator")):
        assert label in b, f"missing block {label!r} in\n{out}"
        assert_printed(b[label], chk[key], label)
    assert_printed(b["C qdot (N m)"], [0.0, 0.0], "C qdot at rest")
    assert len(b["H (m/rad^2), per cylinder"]) == 8


def test_show_forging_explicit_state():
    """--q (deg) and --qdot (rad/s): M, C qdot, G at that state against the oracle."""
    r = run("model", "show", "forging_manipulator", "--q=-20,-70", "--qdot=0.1,-0.2")
    assert r.returncode == 0, r.stderr
    o = oracle.build_forging(REFERENCE)
    q, qd = np.radians([-20.0, -70.0]), np.array([0.1, -0.2])
    b = blocks(r.stdout)
    assert_printed(b["M (kg m^2)"], o.M(q).ravel(), "M", rel=1e-12)
    assert_printed(b["C qdot (N m)"], o.Cqdot(q, qd), "C qdot", rel=1e-12)
    assert_printed(b["G (N m)"], o.G(q), "G", rel=1e-12)
    assert_printed(b["d (m)"], o.d(q), "d", rel=1e-12)


def test_show_q_with_space_separated_negative_value():
    """`--q -10,-80`, the form the help text shows, must work like `--q=-10,-80`."""
    r = run("model", "show", "--q", "-10,-80")
    assert r.returncode == 0, r.stderr
    assert "M (kg m^2):" in r.stdout


def test_show_luffing_boom(boom_out):
    out = boom_out.stdout
    assert "Traceback" not in out + boom_out.stderr
    assert "luffing_boom" in out and "M (kg m^2):" in out
    assert "counterbalance valve on the cap side: setting 10 MPa, pilot ratio 2" in out
    o = oracle.luffing_boom()
    q = np.radians([20.0, -90.0])
    b = blocks(out)
    assert_printed(b["M (kg m^2)"], o.M(q).ravel(), "M", rel=1e-12)
    assert_printed(b["d (m)"], o.d(q), "d", rel=1e-12)
    assert_printed(b["G (N m)"], o.G(q), "G", rel=1e-12)
    assert "actuator space: not available" in out


def test_model_list():
    """Every built-in and gallery machine, each with the file it is read from."""
    from redyn.io.load import builtin_models, gallery_models

    r = run("model", "list")
    assert r.returncode == 0
    lines = r.stdout.splitlines()
    gallery = lines.index(next(x for x in lines if x.startswith("gallery")))
    names = [x.split()[0] for x in lines[1:gallery] if not x.strip().startswith("/")]
    assert names == builtin_models()
    assert {"excavator", "excavator_arm", "forging_manipulator", "loader_crane", "luffing_boom",
            "slewing_excavator", "wheel_loader"} <= set(names)
    paths = [Path(x.strip()) for x in lines if x.strip().startswith("/")]
    assert [p.stem for p in paths] == names + gallery_models()
    assert all(p.is_file() for p in paths)
    assert {p.stem for p in paths if p.parent.name == "gallery"} >= {
        "knuckle_crane", "load_sensing_arm", "counterbalance_boom", "double_rod_crane",
        "rope_crane"}


def _assert_one_line_error(r, *words):
    assert r.returncode != 0
    assert "Traceback" not in r.stderr + r.stdout
    lines = r.stderr.strip().splitlines()
    # One line; an expression error adds its text and a caret under the bad column.
    assert len(lines) == 1 or (len(lines) == 3 and lines[2].strip() == "^"), \
        f"stderr is not one message:\n{r.stderr}"
    for w in words:
        assert w in lines[0], f"{w!r} not in {lines[0]!r}"
    assert r.stdout == ""


@pytest.mark.parametrize("old,new,field", [
    ("mass = 2500.0", "mass = -2500.0", "links.gripper.mass"),
    ('eye = { body = "rocker_GF", point = "K" }', 'eye = { body = "rocker_GF", point = "X" }',
     "actuators.lift.eye"),
    ("A = [-0.424264, 0.424264]", "A = [-0.424264, 0.524264]", "links.rocker_AB"),
    ("mass = 2500.0", 'mass = "heavy"', "links.gripper.mass"),
], ids=["negative-mass", "unknown-point", "open-parallelogram", "expression-error"])
def test_bad_model_file_exits_with_one_line(tmp_path, old, new, field):
    assert FORGING_TEXT.count(old) == 1
    path = tmp_path / "bad_machine.toml"
    path.write_text(FORGING_TEXT.replace(old, new))
    r = run("model", "show", str(path))
    _assert_one_line_error(r, str(path), field)


def test_invalid_toml_exits_with_one_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(FORGING_TEXT.replace("mass = 2500.0", "mass = = 2500.0"))
    _assert_one_line_error(run("model", "show", str(path)), str(path), "TOML")


@pytest.mark.parametrize("name", ["no_such_machine", "missing_file.toml"])
def test_nonexistent_model(tmp_path, name):
    target = str(tmp_path / name) if name.endswith(".toml") else name
    _assert_one_line_error(run("model", "show", target), target)


def test_wrong_number_of_coordinates():
    _assert_one_line_error(run("model", "show", "--q=1"), "--q", "2")


def test_show_gives_each_cylinders_lengths_over_the_working_range(tmp_path):
    """``redyn model show`` says where the coordinates' range takes a cylinder beyond its
    stroke (nothing at load does: the paper's machine itself works past its strokes' ends,
    on the end stops), by how much, and what to change; inside it, only the span; and the
    payload the machine carries."""
    text = (Path(__file__).parent / "data" / "palletizer.toml").read_text()
    short = tmp_path / "short.toml"
    short.write_text(text.replace("s_min = 0.8\nstroke = 0.45", "s_min = 0.95\nstroke = 0.2", 1))
    r = run_cli("model", "show", str(short), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    lift = lines[next(i for i, s in enumerate(lines) if s.strip().startswith("lift ")) + 1]
    m = re.search(r"d runs ([\d.]+)\.\.([\d.]+): ([\d.]+) mm below s_min and ([\d.]+) mm "
                  r"beyond s_min \+ stroke", lift)
    assert m, lift
    import redyn
    from redyn.plant.strokes import reach
    lo, hi = (float(v[0]) for v in reach(redyn.load_model(short)))
    assert abs(float(m.group(1)) - lo) < 1e-3 and abs(float(m.group(2)) - hi) < 1e-3
    assert abs(float(m.group(3)) - (0.95 - lo) * 1e3) < 0.1
    assert abs(float(m.group(4)) - (hi - 1.15) * 1e3) < 0.1
    assert "narrow the coordinates' range or lengthen the stroke" in lift
    tilt = lines[next(i for i, s in enumerate(lines) if s.strip().startswith("tilt ")) + 1]
    assert "over the coordinates' range d runs" in tilt and "beyond" not in tilt
    assert "payload: 200 kg on upper at point T [1.8 0. ] m" in r.stdout   # it said nothing


def test_a_closed_pipe_ends_quietly(tmp_path):
    """``redyn model show ... | head`` (the reader gone before redyn writes): exit 141, as
    a tool the pipe stopped, without the "internal error ... a bug in redyn" it printed."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(__file__).parents[1] / "src"), os.environ.get("PYTHONPATH", "")])}
    p = subprocess.Popen([sys.executable, "-m", "redyn", "model", "show", "luffing_boom"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path, env=env)
    p.stdout.close()                       # nobody reads: the first write fails (EPIPE)
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141, err
    assert "internal error" not in err and "Traceback" not in err and "Exception" not in err
