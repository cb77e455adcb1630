"""The cache of compiled FMU binaries (export/fmu/package._compile): the same sources,
compiler and flags give the binary compiled before, copied; anything else compiles."""

from __future__ import annotations

import zipfile

import pytest

import redyn
from redyn.export.fmu import package
from redyn.export.fmu.package import export_fmu


def _binary(path) -> bytes:
    with zipfile.ZipFile(path) as z:
        (name,) = [n for n in z.namelist() if n.startswith("binaries/")]
        return z.read(name)


def test_a_repeated_export_copies_the_binary_and_a_changed_flag_compiles(tmp_path,
                                                                          monkeypatch):
    model = redyn.load_model("forging_manipulator")
    export_fmu(model, tmp_path / "a.fmu", fmi_version=2, kind="cs")

    def compiler_called(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(package.subprocess, "run", compiler_called)
    export_fmu(model, tmp_path / "b.fmu", fmi_version=2, kind="cs")
    assert _binary(tmp_path / "b.fmu") == _binary(tmp_path / "a.fmu")
    monkeypatch.setattr(package, "CFLAGS", package.CFLAGS + ("-DREDYN_CACHE_PROBE=1",))
    with pytest.raises(AssertionError, match="compiled again"):
        export_fmu(model, tmp_path / "c.fmu", fmi_version=2, kind="cs")
