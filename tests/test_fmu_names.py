"""``redyn export fmu`` of models named with spaces, punctuation and XML characters, and
outputs that cannot be written (issue 23): the FMU exports with sanitized C identifiers
and its name escaped in the XML, its default file stays in the current folder, and a
destination below a file is a one-line error (exit 2) before any work.

Skipped without FMPy (the ``test`` extra) or a C compiler.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
import zipfile
from importlib import resources

import pytest

fmpy = pytest.importorskip("fmpy")

from commands import run_cli  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from redyn.export.c import c_identifier  # noqa: E402
from redyn.io.files import output_name  # noqa: E402
from redyn.native.cache import compiler  # noqa: E402

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")
BOOM = (resources.files("redyn.models") / "luffing_boom.toml").read_text()
NAMES = ["test - rig 2", 'rig <2> & "the old one"', "../../x"]     # (more: c_identifier)


@pytest.mark.parametrize("name", NAMES)
def test_any_model_name_exports(name, tmp_path, shared_cache):
    path = tmp_path / "machine.toml"
    path.write_text(BOOM.replace('name = "luffing_boom"', f"name = {json.dumps(name)}", 1))
    done = run_cli("export", "fmu", str(path), "--kind", "cs", "--fmi", "2", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    fmu = tmp_path / f"{output_name(name)}.fmu"
    assert fmu.is_file() and fmu.parent == tmp_path              # the file stays in its folder
    assert [p for p in tmp_path.parent.iterdir() if p.suffix == ".fmu"] == []
    assert validate_fmu(str(fmu)) == []
    xml = zipfile.ZipFile(fmu).read("modelDescription.xml").decode()
    root = ET.fromstring(xml)
    assert root.get("modelName") == name                         # escaped, read back intact
    identifier = root.find("CoSimulation").get("modelIdentifier")
    assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", identifier) and "__" not in identifier
    assert identifier == c_identifier(name)
    res = fmpy.simulate_fmu(str(fmu), stop_time=0.1, output_interval=0.05, output=["d_lift"])
    assert len(res) == 3


def test_c_identifiers_casadi_accepts():
    assert c_identifier("test - rig 2") == "test_rig_2"
    assert c_identifier("../../x") == "x"
    assert c_identifier("9 lives__ü") == "m9_lives"
    assert c_identifier("***") == "model"


def test_out_below_a_file_or_a_folder_is_refused_before_any_work(tmp_path):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("mine")
    for out in (blocker / "boom.fmu", blocker / "deeper" / "boom.fmu"):
        done = run_cli("export", "fmu", "luffing_boom", "--out", str(out), cwd=tmp_path)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1, done.stderr
        assert "notes.txt is a file" in lines[0] and "Traceback" not in done.stderr
        assert "exporting" not in done.stderr                    # refused before the work
    assert blocker.read_text() == "mine"
    folder = tmp_path / "already.fmu"
    folder.mkdir()
    done = run_cli("export", "fmu", "luffing_boom", "--out", str(folder), "--force",
                   cwd=tmp_path)
    assert done.returncode == 2 and "is a folder" in done.stderr
    assert folder.is_dir()
