"""Files in and out (redyn.io.files): bounded reads that refuse special files, atomic
writes that never replace without asking, output names that stay in their folder, and the
command line's three kinds of ending (done, the input's fault, redyn's bug)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from commands import run_command

import redyn
from redyn.errors import InputError, ModelFileError, OutputError, OutputExistsError
from redyn.io import files
from redyn.plant.inputs import TableInput


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/null"])
def test_special_files_are_refused_by_every_reader(special):
    with pytest.raises(ModelFileError, match=f"{special}: .*not a regular file"):
        redyn.load_model(special)
    with pytest.raises(InputError, match=f"{special}: .*not a regular file"):
        TableInput.from_csv(special)
    with pytest.raises(redyn.MeasurementError, match=f"{special}: .*not a regular file"):
        redyn.read_measurement(special)


def test_a_folder_is_not_a_file(tmp_path):
    with pytest.raises(ModelFileError, match="it is a folder"):
        redyn.load_model(str(tmp_path))


def test_size_bound(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (5 * 1024**2) + "\n")
    with pytest.raises(ModelFileError, match="larger than the 4 MiB"):
        redyn.load_model(str(big))
    with pytest.raises(InputError, match="larger than"):
        files.read_text(big, InputError, "table file", limit=1024)


def test_deeply_nested_toml_is_a_model_file_error(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(ModelFileError, match="deep.toml"):
        redyn.load_model(str(deep))


def test_atomic_write_leaves_no_half_file(tmp_path):
    target = tmp_path / "out.csv"
    with pytest.raises(ZeroDivisionError):
        with files.atomic_write(target) as fh:
            fh.write("half a table")
            1 / 0
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []        # the temporary file is gone too


def test_written_files_have_the_permissions_of_open(tmp_path):
    """Not the private 0600 of a temporary file: what open(path, "w") gives, under any
    umask."""
    for umask in (0o022, 0o077, 0o002):
        old = os.umask(umask)
        try:
            with open(tmp_path / f"plain{umask}", "w"):
                pass
        finally:
            os.umask(old)
        expected = (tmp_path / f"plain{umask}").stat().st_mode & 0o777
        files_mode = files.FILE_MODE
        try:
            files.FILE_MODE = 0o666 & ~umask       # as read at import under that umask
            for binary in (False, True):
                target = tmp_path / f"out{umask}{binary}"
                with files.atomic_write(target, mode="wb" if binary else "w") as fh:
                    fh.write(b"x" if binary else "x")
                assert target.stat().st_mode & 0o777 == expected
        finally:
            files.FILE_MODE = files_mode
    umask = os.umask(0)
    os.umask(umask)
    assert files.FILE_MODE == 0o666 & ~umask


def test_atomic_write_never_replaces_without_asking(tmp_path):
    target = tmp_path / "out.txt"
    files.write_text(target, "first")
    with pytest.raises(OutputExistsError):
        files.write_text(target, "second")
    assert target.read_text() == "first"
    with pytest.raises(OutputExistsError):          # a file that appears while writing
        with files.atomic_write(tmp_path / "late.txt") as fh:
            fh.write("mine")
            (tmp_path / "late.txt").write_text("theirs")
    assert (tmp_path / "late.txt").read_text() == "theirs"
    files.write_text(target, "second", overwrite=True)
    assert target.read_text() == "second"


def test_output_folder_that_is_a_file(tmp_path):
    (tmp_path / "afile").write_text("")
    with pytest.raises(OutputError, match="afile: exists and is not a folder"):
        files.output_folder(tmp_path / "afile")


@pytest.mark.parametrize("name, stem", [("../escaped_by_name", "escaped_by_name"),
                                        ("/etc/passwd", "etc_passwd"), ("", "model"),
                                        ("forging_manipulator", "forging_manipulator"),
                                        ("a b/c\\d", "a_b_c_d"), ("..", "model")])
def test_output_names_stay_in_their_folder(tmp_path, name, stem):
    got = files.output_name(name)
    assert got == stem
    assert (tmp_path / got).resolve().parent == tmp_path.resolve()


def test_cli_output_folder_is_a_file_fails_before_the_run(tmp_path, capsys):
    from redyn.cli import main

    (tmp_path / "afile").write_text("")
    assert main(["simulate", "--duration", "1e5", "--out", str(tmp_path / "afile")]) == 2
    err = capsys.readouterr().err
    assert "afile: exists and is not a folder" in err and "simulating" not in err
    with pytest.raises(OutputError):
        run_command(["simulate", "--out", str(tmp_path / "afile" / "x")])


def test_cli_bug_is_reported_as_a_bug(monkeypatch, capsys):
    import redyn.cli.app as cli_app

    def broken(args):
        raise ZeroDivisionError("division by zero")
    monkeypatch.setattr(cli_app, "cmd_model_list", broken)
    assert cli_app.main(["model", "list"]) == 1
    err = capsys.readouterr().err
    assert "internal error: ZeroDivisionError" in err and "--traceback" in err


def test_cli_under_an_ascii_locale(tmp_path):
    env = dict(os.environ, PYTHONIOENCODING="ascii", LC_ALL="C", LANG="C")
    proc = subprocess.run([sys.executable, "-m", "redyn", "model", "show"], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "forging" in proc.stdout


def test_outputs_named_after_a_hostile_model_name_stay_in_their_folder(tmp_path, monkeypatch):
    from redyn.export.latex import write_equations
    from redyn.io.load import model_path

    text = Path(model_path("luffing_boom")).read_text(encoding="utf-8")
    name = text.split('name = "', 1)[1].split('"', 1)[0]
    hostile = tmp_path / "hostile.toml"
    hostile.write_text(text.replace(f'name = "{name}"', 'name = "../escaped_by_name"', 1))
    model = redyn.load_model(str(hostile))
    out = tmp_path / "out"
    written = write_equations(model, out)
    assert written and all(p.resolve().parent == out.resolve() for p in written)
    monkeypatch.chdir(out)
    assert run_command(["export", "mjcf", str(hostile)]) == 0
    assert (out / "escaped_by_name.xml").exists() and not (tmp_path / "escaped_by_name.xml").exists()
