"""``redyn export fmu`` and ``export_fmu``: the errors that name what is wrong (no C
compiler, no hydraulics, an existing output, bad arguments), and the command itself on
the luffing boom (joint coordinates, underactuated), whose FMI 3.0 co-simulation FMU runs
like ``redyn.simulate`` with the same held inputs (positions within 1e-6 m).

Skipped without FMPy (the ``test`` extra) or a C compiler.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")

from commands import run_command  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from fmu_compare import errors, experiment_signals, outputs_of  # noqa: E402
from fmu_runtime import Instance  # noqa: E402

import redyn  # noqa: E402
from redyn.export.fmu import export_fmu  # noqa: E402
from redyn.export.fmu.hold import held  # noqa: E402
from redyn.native.cache import compiler  # noqa: E402

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")
RTOL = 1e-8


def test_errors_name_what_is_wrong(forging, tmp_path, monkeypatch):
    existing = tmp_path / "there.fmu"
    existing.write_text("not mine")
    with pytest.raises(redyn.OutputExistsError):
        export_fmu(forging, existing)
    assert existing.read_text() == "not mine"
    for kwargs, words in [({"kind": "hybrid"}, "kind"), ({"fmi_version": 1}, "FMI version")]:
        with pytest.raises(redyn.InputError, match=words):
            export_fmu(forging, tmp_path / "x.fmu", **kwargs)
    with pytest.raises(redyn.InputError, match=r"\.fmu"):
        export_fmu(forging, tmp_path / "x.zip")
    with pytest.raises(redyn.InputError, match=r"FMI version.*; kind.*; .*x\.zip.*\.fmu"):
        export_fmu(forging, tmp_path / "x.zip", fmi_version=1, kind="hybrid")   # all at once
    # A model file without hydraulics.
    text = (Path(redyn.__file__).parent / "models" / "forging_manipulator.toml").read_text()
    keep, skip = [], False
    for line in text.splitlines():
        if line.startswith("["):
            skip = line.startswith("[hydraulics]")
        key = line.split("=")[0].strip()
        if not skip and key not in ("area_cap", "area_rod", "dead_volume_cap", "dead_volume_rod",
                                    "leakage", "coulomb_friction", "viscous_friction",
                                    "valve_gain", "deadband", "gmax_cap", "gmax_rod"):
            keep.append(line)
    path = tmp_path / "dry.toml"
    path.write_text("\n".join(keep))
    # One message lists every part in the way and says what to write.
    with pytest.raises(redyn.InputError, match=r"FMU.*lacks the \[hydraulics\] section; the "
                       r"hydraulic fields of \[actuators\.lift\]; the hydraulic fields of "
                       r"\[actuators\.horizontal\]\. Write them"):
        export_fmu(redyn.load_model(str(path)), tmp_path / "dry.fmu")
    # No C compiler: a CC that does not exist, or none on the PATH.
    monkeypatch.setenv("CC", str(tmp_path / "no-cc"))
    with pytest.raises(redyn.RedynError, match="no C compiler.*no-cc"):
        export_fmu(forging, tmp_path / "x.fmu")
    monkeypatch.delenv("CC")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(redyn.RedynError, match="no C compiler.*neither gcc nor cc"):
        export_fmu(forging, tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


def test_cli_export_fmu(tmp_path, capsys, shared_cache):
    """The command on the luffing boom (joint coordinates, underactuated): FMI 3.0
    co-simulation only (model exchange refused); it runs like redyn.simulate; it refuses
    to overwrite."""
    from redyn.cli import main

    boom = redyn.load_model("luffing_boom")
    out = tmp_path / "boom.fmu"
    assert run_command(["export", "fmu", "luffing_boom", "--fmi", "3", "--kind", "cs",
                        "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}" in printed and "FMI 3.0 co-simulation" in printed
    assert "u_lift" in printed and "q_theta2" in printed
    assert validate_fmu(str(out)) == []
    md = fmpy.read_model_description(str(out))
    assert md.modelExchange is None and md.coSimulation is not None
    zipfile.ZipFile(out).extractall(tmp_path / "unzipped")     # its binary refuses the other
    messages = []                                              # kind, saying why
    with pytest.raises(Exception, match="Failed to instantiate"):
        Instance(tmp_path / "unzipped", "me", messages=messages)
    assert messages == [("error", "this FMU was exported for co-simulation only "
                                  "(redyn export fmu --kind cs)")]
    duration, h = 4.0, 0.01
    res = fmpy.simulate_fmu(str(out), stop_time=duration, output_interval=h,
                            input=experiment_signals(boom, h, duration),
                            start_values={"rtol": RTOL}, output=outputs_of(boom))
    ref = redyn.simulate(boom, inputs=held(boom, h), duration=duration, rtol=RTOL,
                         output_period=h)
    err = errors(res, ref, boom)
    assert err["d"] < 1e-6 and err["p_cap"] < 100 and err["q"] < 1e-5, err
    with pytest.raises(redyn.OutputExistsError):
        run_command(["export", "fmu", "luffing_boom", "--out", str(out)])
    assert main(["export", "fmu", "luffing_boom", "--out", str(out)]) == 2
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert len(err_lines) == 1 and "output exists" in err_lines[0]
