"""docs/own-machine.md (issue 22, point 8): its TOML blocks, joined in order, are the
gallery file it claims to build, and every command it shows works when pasted (run in
an empty folder on the file built so far)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from commands import run_cli

from redyn.io.load import model_path

DOC = Path(__file__).parents[1] / "docs" / "own-machine.md"
FENCE = re.compile(r"```(toml|sh)\n(.*?)```", re.S)


def _steps():
    """[(kind, text)] of the fenced blocks, in order."""
    return FENCE.findall(DOC.read_text(encoding="utf-8"))


def test_the_blocks_are_the_gallery_file():
    blocks = [text.rstrip("\n") for kind, text in _steps() if kind == "toml"]
    built = "\n\n".join(blocks) + "\n"
    assert built == Path(model_path("counterbalance_boom")).read_text(encoding="utf-8")


def test_every_command_works_when_pasted(tmp_path):
    pytest.importorskip("fmpy")
    so_far, ran = [], 0
    for kind, text in _steps():
        if kind == "toml":
            so_far.append(text.rstrip("\n"))
            continue
        (tmp_path / "boom.toml").write_text("\n\n".join(so_far) + "\n", encoding="utf-8")
        for line in text.strip().splitlines():
            argv = shlex.split(line)
            assert argv[0] == "redyn", line
            r = run_cli(*argv[1:], cwd=tmp_path)
            assert r.returncode == 0, f"{line}\n{r.stderr}"
            ran += 1
    assert ran >= 7
    for out in ("boom.png", "run/simulation.csv", "rest/simulation.csv",
                "loop/simulation.csv", "boom.fmu"):
        assert (tmp_path / out).is_file(), out
    rest = (tmp_path / "rest" / "simulation.csv").read_text().splitlines()
    header = [c.split(" [")[0] for c in rest[1].split(", ")]
    d = [float(r.split(", ")[header.index("d_lift")]) for r in rest[2:]]
    assert max(d) - min(d) < 1e-4          # held at rest by the closed valve
