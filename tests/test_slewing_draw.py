"""Drawings of a slewing machine (issue 26): the side view of its front and the plan view
from above, each pin where the model puts it; an animation with both."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from test_draw import _run  # noqa: E402

import redyn  # noqa: E402
from redyn.draw import draw_machine, pin_positions  # noqa: E402
from redyn.draw.animate import Animator, animate  # noqa: E402
from redyn.draw.plan import plan_pin_positions  # noqa: E402

DEG = np.pi / 180


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.mark.parametrize("psi", [0.0, 30.0, 135.0, -90.0])
def test_side_and_plan_views(model, psi):
    q = np.array([psi, 10.0, -100.0, -40.0]) * DEG
    fig = draw_machine(model, q)
    assert len(fig.axes) == 2
    side, plan = pin_positions(fig), plan_pin_positions(fig)
    for k, p in model.points(q).items():
        np.testing.assert_allclose(side[k], p, atol=1e-12, err_msg=k)
    xyz = model.positions(q)
    for k, p in plan.items():
        if k in xyz:
            np.testing.assert_allclose(p, xyz[k][:2], atol=1e-12, err_msg=k)
    assert {"bucket.tip", "carriage.A", "boom.C"} <= set(plan)
    plt.close(fig)


def test_animation_with_both_views(model, tmp_path):
    from PIL import Image
    run = _run(model, duration=1.0)
    run.q[:, 0] = np.linspace(0, np.pi / 2, len(run.t))          # swing 90 deg
    out = animate(model, run, tmp_path / "a.gif", fps=5)
    gif = Image.open(out)
    assert gif.n_frames == 6
    anim = Animator(model, run, fps=5)
    assert anim.plan is not None
    frame = anim.frame(len(anim) - 1)
    still = anim.still(len(anim) - 1)
    assert frame.shape == still.shape and np.mean(frame != still) < 0.01
    first, last = (anim.plan.plan.pins(anim.scenes[k])["bucket.tip"] for k in (0, -1))
    assert abs(np.degrees(np.arctan2(last[1], last[0]) - np.arctan2(first[1], first[0])) - 90) < 3
    anim.close()
