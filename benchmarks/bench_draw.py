"""Drawings: one drawing of the machine (figure + PNG), the animation of the paper's 12 s
experiment at 25 fps (GIF), one working-range diagram (envelope, figures, PNG); medians
over repeats, the simulation and model loading outside the clock.

    .venv/bin/python benchmarks/bench_draw.py [--quick] [--repeat R]

Targets: drawing <= 0.5 s, animation <= 15 s, workspace diagram <= 5 s.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import fmt_time, median, table, wall_s  # noqa: E402

TARGETS = {"drawing": 0.5, "animation (12 s, 25 fps)": 15.0, "workspace diagram": 5.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, a 2 s run (CI)")
    ap.add_argument("--repeat", type=int, help="repeats per figure (default 3; quick 1)")
    args = ap.parse_args(argv)
    repeat = args.repeat or (1 if args.quick else 3)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from redyn.draw.animate import Run, animate
    from redyn.draw.machine import draw_machine
    from redyn.draw.workspace import workspace, workspace_figure
    from redyn.io.load import load_model
    from redyn.plant.simulate import simulate

    model = load_model("forging_manipulator")
    excavator = load_model("excavator")
    result = simulate(model, {}, 2.0 if args.quick else None)
    run = Run(result.t, result.q, None, result.p_cap, result.p_rod, "simulation")
    folder = Path(tempfile.mkdtemp(prefix="bench_draw_"))

    def drawing():
        fig = draw_machine(excavator)
        fig.savefig(folder / "d.png", dpi=130)
        plt.close(fig)

    def animation():
        animate(model, run, folder / "a.gif", fps=25, overwrite=True)

    def diagram():
        ws = workspace(excavator, "bucket.tip")
        fig = workspace_figure(ws, excavator)
        fig.savefig(folder / "w.png", dpi=130)
        plt.close(fig)

    drawing()                                     # warm-up: fonts, Matplotlib caches
    rows, ok = [], True
    for name, fn in (("drawing", drawing), ("animation (12 s, 25 fps)", animation),
                     ("workspace diagram", diagram)):
        t = median(wall_s(fn, repeat))
        passed = t <= TARGETS[name]
        ok &= passed
        rows.append((name, fmt_time(t), f"<= {TARGETS[name]:g} s", "ok" if passed else "SLOW"))
    print(f"run: {result.t[-1]:g} s, {len(result.t)} samples; machine load shared")
    print(table(rows, ("figure", "median", "target", "")))
    return 0 if ok or args.quick else 1


if __name__ == "__main__":
    sys.exit(main())
