"""Drawings check what they are given (issue 23): a run file's cells as the measurement
reader checks them, the frame rate, speed and frame count bounded before any frame is
drawn, the ground level of a workspace finite and within reach."""

from __future__ import annotations

import numpy as np
import pytest
from commands import run_cli

import redyn
from redyn.draw.animate import MAX_FRAMES, frame_times
from redyn.errors import InputError


def _run_file(tmp_path, model, t, name="run.csv", q=None):
    """A run CSV as ``redyn simulate`` writes it: t and q_<coordinate> columns (rad)."""
    q = np.tile(model.mechanism.q_reference, (len(t), 1)) if q is None else q
    path = tmp_path / name
    cols = ["t [s]"] + [f"q_{c} [rad]" for c in model.coordinate_names]
    np.savetxt(path, np.column_stack([t, q]), delimiter=", ", header=", ".join(cols),
               comments="")
    return path


@pytest.fixture(scope="module")
def boom():
    return redyn.load_model("luffing_boom")


def test_a_run_file_with_a_non_finite_cell_is_refused_by_name(tmp_path, boom):
    t = np.linspace(0, 1, 11)
    for bad in ("nan", "inf", "-inf"):
        q = np.tile(boom.mechanism.q_reference, (11, 1)).astype(object)
        q[4, 1] = bad
        path = tmp_path / f"run_{bad}.csv"
        cols = ["t [s]"] + [f"q_{c} [rad]" for c in boom.coordinate_names]
        rows = [", ".join(cols)] + [", ".join(str(x) for x in [ti, *qi]) for ti, qi in zip(t, q)]
        path.write_text("\n".join(rows) + "\n")
        r = run_cli("animate", str(path), "--model", "luffing_boom", "--out", "a.gif",
                    cwd=tmp_path)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert "column 'q_theta2'" in r.stderr and "not a finite number" in r.stderr
        assert not (tmp_path / "a.gif").exists()


def test_frame_rate_speed_and_frame_count_are_bounded(tmp_path, boom):
    t = np.linspace(0, 2, 21)
    for fps, speed, message in [(np.inf, 1.0, "--fps"), (1e6, 1.0, "--fps"),
                                (0.0, 1.0, "--fps"), (25.0, 1e-300, "--speed"),
                                (25.0, 1e-6, "--speed"), (25.0, np.inf, "--speed"),
                                (np.nan, 1.0, "--fps")]:
        with pytest.raises(InputError, match=message):
            frame_times(t, fps, speed)
    with pytest.raises(InputError, match=f"more than {MAX_FRAMES}"):
        frame_times(t * 1e300, 25.0, 1.0)                  # "Maximum allowed size" before
    assert len(frame_times(t, 25.0, 1.0)) == 51
    path = _run_file(tmp_path, boom, t * 1e300)
    for argv in (["--fps", "inf"], ["--speed", "1e-300"], ["--fps", "1e6"],
                 ["--speed", "1e-6"], ["--speed", "inf"], []):
        r = run_cli("animate", str(path), "--model", "luffing_boom", "--out", "a.gif",
                    *argv, cwd=tmp_path)
        assert r.returncode == 2 and "Traceback" not in r.stderr, (argv, r.stderr)
    assert not (tmp_path / "a.gif").exists()


def test_the_ground_level_of_a_workspace_is_checked(tmp_path):
    for ground in ("nan", "1e300", "inf"):
        r = run_cli("model", "workspace", "excavator", "--ground", ground, "--out", "w.png",
                    cwd=tmp_path)
        assert r.returncode == 2 and "--ground" in r.stderr and "Traceback" not in r.stderr, \
            r.stderr
        assert not (tmp_path / "w.png").exists()
