"""Drawings of machines (redyn.draw): pins where model.points puts them, animations with one
frame per 1/fps, working-range boundaries that enclose the samples, clear errors."""

from __future__ import annotations

import dataclasses

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

import redyn  # noqa: E402
from redyn.cli.app import main  # noqa: E402
from redyn.draw import draw_machine, draw_mechanism, pin_positions  # noqa: E402
from redyn.draw.animate import Animator, Run, animate, frame_times  # noqa: E402
from redyn.draw.workspace import workspace  # noqa: E402
from redyn.errors import InputError, ModelFileError, OutputExistsError  # noqa: E402
from redyn.io.load import load_model, model_path  # noqa: E402
from redyn.io.modelfile import read_model  # noqa: E402

MODELS = redyn.builtin_models()


@pytest.fixture(scope="module")
def models():
    return {name: load_model(name) for name in MODELS}


def _configurations(model, k=3):
    """The reference and k configurations drawn inside the ranges (rad)."""
    mech = model.mechanism
    lo = np.array([c.lower for c in mech.coordinates])
    hi = np.array([c.upper for c in mech.coordinates])
    rng = np.random.default_rng(1)
    return [mech.q_reference] + [lo + (hi - lo) * rng.uniform(0.1, 0.9, mech.n) for _ in range(k)]


@pytest.mark.parametrize("name", MODELS)
def test_every_pin_is_drawn_where_the_model_puts_it(models, name):
    model = models[name]
    for q in _configurations(model):
        try:
            expected = model.points(q)
        except redyn.errors.RedynError:
            continue
        fig = draw_machine(model, q)
        drawn = pin_positions(fig)
        plt.close(fig)
        assert set(drawn) == set(expected)
        for k, p in expected.items():
            np.testing.assert_allclose(drawn[k], p, atol=1e-12, err_msg=k)


def test_a_payload_with_a_mass_is_drawn_where_it_rides():
    """tests/data/palletizer.toml carries 200 kg at upper.T: a square there, moving with the
    arm (it was not drawn); the excavator's massless [payload] draws nothing."""
    from pathlib import Path
    model = load_model(Path(__file__).parent / "data" / "palletizer.toml")
    for q in _configurations(model, 2):
        fig = draw_machine(model, q)
        (square,) = [ln for ln in fig.axes[0].lines if ln.get_gid() == "payload"]
        at = np.array([square.get_xdata()[0], square.get_ydata()[0]])
        plt.close(fig)
        np.testing.assert_allclose(at, model.points(q)["upper.T"], atol=1e-12)
    fig = draw_machine(load_model("excavator"), load_model("excavator").mechanism.q_reference)
    assert not [ln for ln in fig.axes[0].lines if ln.get_gid() == "payload"]
    plt.close(fig)


def test_a_loop_that_does_not_close_is_drawn_with_its_gap():
    # A file's loops close by construction (redyn closes parallelograms exactly), so the
    # open loop is made by hand: link_BF's B 0.1 m off.
    mech = read_model(model_path("forging_manipulator"))
    bf = mech.links["link_BF"]
    wrong = dataclasses.replace(bf, points={**bf.points, "B": bf.points["B"] + [0.1, 0.0]})
    mech = dataclasses.replace(mech, links={**mech.links, "link_BF": wrong})
    with pytest.raises(ModelFileError, match="loop does not close"):
        redyn.Model(mech)
    fig = draw_mechanism(mech)
    gaps = {ln.get_gid(): ln for ln in fig.axes[0].lines if (ln.get_gid() or "").startswith("gap:")}
    assert gaps["gap:rocker_AB-link_BF"].get_visible()
    assert gaps["gap:rocker_AB-link_BF"].get_color() == "red"
    y, z = gaps["gap:rocker_AB-link_BF"].get_data()
    assert np.hypot(y[1] - y[0], z[1] - z[0]) == pytest.approx(0.1, abs=1e-9)
    assert not gaps["gap:link_HI-rocker_AB"].get_visible()            # the others close
    plt.close(fig)


def _run(model, duration=2.0, rate=100.0):
    """A synthetic run (q swinging inside the ranges, pressures) sampled at ``rate`` Hz."""
    mech = model.mechanism
    t = np.arange(0, duration * rate + 0.5) / rate
    lo = np.array([c.lower for c in mech.coordinates])
    hi = np.array([c.upper for c in mech.coordinates])
    mid, amp = mech.q_reference, 0.2 * np.minimum(mech.q_reference - lo, hi - mech.q_reference)
    q = mid + amp * np.sin(2 * np.pi * t[:, None] / duration)
    p = 1e6 * (5 + np.cos(t))[:, None] * np.ones((1, model.n_act))
    return Run(t, q, None, p, 0.5 * p, "synthetic")


def test_an_animation_has_one_frame_per_period_and_ends_at_the_run_states(models, tmp_path):
    from PIL import Image

    model = models["excavator"]
    run = _run(model, duration=2.0)
    fps = 10
    out = animate(model, run, tmp_path / "a.gif", fps=fps)
    gif = Image.open(out)
    assert gif.n_frames == round(2.0 * fps) + 1
    assert gif.info["duration"] == 1000 // fps
    np.testing.assert_allclose(np.diff(frame_times(run.t, fps)), 1 / fps)
    np.testing.assert_allclose(frame_times(run.t, 25, speed=2)[[0, -1]], [0, 2])
    anim = Animator(model, run, fps=fps)
    for k, frame_index in ((0, 0), (len(anim) - 1, gif.n_frames - 1)):
        state = run.q[0] if k == 0 else run.q[-1]
        np.testing.assert_allclose(anim.q[k], state, atol=1e-12)
        still = anim.still(k)[..., :3].astype(int)             # a full drawing at that state
        gif.seek(frame_index)
        shown = np.asarray(gif.convert("RGB")).astype(int)
        assert shown.shape == still.shape
        assert np.mean(np.abs(shown - still).max(axis=-1) > 40) < 0.01
        drawn = {ln.get_gid()[4:]: np.array([ln.get_xdata()[0], ln.get_ydata()[0]])
                 for ln in anim.fig.axes[0].lines if (ln.get_gid() or "").startswith("pin:")}
        for name, p in model.points(state).items():
            np.testing.assert_allclose(drawn[name], p, atol=1e-12)
    anim.close()


def _optimized_extremes(model, point):
    """Max Y, max Z, min Z of the point by L-BFGS-B from several starts (independent)."""
    mech = model.mechanism
    bounds = [(c.lower, c.upper) for c in mech.coordinates]
    rng = np.random.default_rng(3)
    starts = [rng.uniform(*np.array(bounds).T) for _ in range(8)]
    out = []
    for c in (np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([0.0, -1.0])):
        best = min((minimize(lambda q: -c @ model.points(q)[point], q0, bounds=bounds,
                             method="L-BFGS-B") for q0 in starts), key=lambda r: r.fun)
        out.append(model.points(best.x)[point])
    return out


@pytest.mark.parametrize("name", ["excavator", "wheel_loader", "forging_manipulator"])
def test_workspace_boundary_encloses_the_samples_and_reaches_the_extremes(models, name):
    model = models[name]
    ws = workspace(model)
    assert MplPath(ws.boundary).contains_points(ws.samples).all()
    for p in _optimized_extremes(model, ws.point):
        assert np.min(np.linalg.norm(ws.boundary - p, axis=1)) <= 2 * ws.resolution
    value, p, q = ws.figures["maximum reach (Y)"]
    assert value == pytest.approx(_optimized_extremes(model, ws.point)[0][0], abs=1e-4)


def test_a_one_coordinate_machine_has_its_path_as_working_range():
    """The counterbalance boom (one pin, tip T 3 m from it, 0-55°): the working range is
    the arc of radius 3 m, its ends and the data-sheet figures those of the circle (before:
    refused, "its points move on a curve")."""
    model = load_model("counterbalance_boom")
    ws = workspace(model, "boom.T")
    assert ws.curve and len(ws.boundary) > 50
    np.testing.assert_allclose(np.linalg.norm(ws.boundary, axis=1), 3.0, atol=1e-9)
    angles = np.degrees(np.arctan2(ws.boundary[:, 1], ws.boundary[:, 0]))
    assert angles[0] == pytest.approx(0.0, abs=1e-9) and angles[-1] == pytest.approx(55.0)
    assert np.all(np.diff(angles) > 0)
    assert np.linalg.norm(np.diff(ws.boundary, axis=0), axis=1).max() <= ws.resolution
    assert ws.figures["maximum reach (Y)"][0] == pytest.approx(3.0, abs=1e-6)
    assert ws.figures["maximum height above ground"][0] == pytest.approx(
        3.0 * np.sin(np.radians(55.0)), abs=1e-6)


def test_workspace_marks_configurations_near_a_toggle(models):
    ws = workspace(models["forging_manipulator"])
    assert len(ws.toggles) > 0


def test_bad_input_gives_a_clear_error(models, tmp_path, capsys):
    model = models["excavator"]
    with pytest.raises(InputError, match="outside its range"):
        draw_machine(model, np.radians([100.0, -90.0, -40.0]))
    with pytest.raises(InputError, match="not a point"):
        workspace(model, "bucket.nope")
    out = tmp_path / "x.png"
    out.write_bytes(b"")
    assert main(["model", "draw", "excavator", "--out", str(out)]) == 2
    assert "output exists" in capsys.readouterr().err
    assert main(["model", "draw", "excavator", "--q", "100,-90,-40", "--out",
                 str(tmp_path / "y.png")]) == 2
    assert "outside its range" in capsys.readouterr().err
    gif = tmp_path / "x.gif"
    gif.write_bytes(b"")
    with pytest.raises(OutputExistsError):
        animate(model, _run(model, 0.2), gif, fps=5)
    with pytest.raises(InputError, match=".gif or .mp4"):
        animate(model, _run(model, 0.2), tmp_path / "a.avi", fps=5)


def test_cli_writes_drawing_workspace_and_animation(tmp_path):
    assert main(["model", "draw", "wheel_loader", "--out", str(tmp_path / "d.svg")]) == 0
    assert (tmp_path / "d.svg").stat().st_size > 0
    assert main(["model", "workspace", "excavator", "--point", "bucket.tip",
                 "--out", str(tmp_path / "w.png")]) == 0
    table = (tmp_path / "w.csv").read_text()
    assert "maximum depth below ground" in table and "maximum reach at ground level" in table
    assert (tmp_path / "w_boundary.csv").exists()
    run = tmp_path / "run.csv"
    model = load_model("luffing_boom")
    r = _run(model, 1.0, 50.0)
    cols = ["t [s]"] + [f"q_{c} [rad]" for c in model.coordinate_names]
    np.savetxt(run, np.column_stack([r.t, r.q]), delimiter=", ", header=", ".join(cols),
               comments="")
    assert main(["animate", str(run), "--model", "luffing_boom", "--out",
                 str(tmp_path / "a.gif"), "--fps", "10"]) == 0


def test_simulate_animate_writes_the_gif_beside_the_csv(tmp_path):
    from commands import run_command

    out = tmp_path / "run"
    assert run_command(["simulate", "--duration", "1", "--animate", "--out", str(out)]) == 0
    assert (out / "simulation.gif").stat().st_size > 0 and (out / "simulation.csv").exists()
