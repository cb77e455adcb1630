"""``redyn model draw``, ``redyn model workspace`` and ``redyn animate``: figures of the
machine itself (the library is ``redyn.draw``)."""

from __future__ import annotations

from pathlib import Path

from redyn.cli.common import check_free, out_option
from redyn.errors import InputError

FIGURE_SUFFIXES = (".png", ".svg")


def _figure_path(out: str) -> Path:
    path = Path(out)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise InputError(f"--out {out}: a drawing is written as .png or .svg")
    return path


def _save(fig, path: Path, force: bool) -> None:
    import matplotlib.pyplot as plt

    from redyn.io.files import save_figure

    try:
        save_figure(fig, path, force, dpi=130)
    finally:
        plt.close(fig)


def cmd_draw(args) -> int:
    from redyn.draw.machine import draw_machine
    from redyn.io.load import load_model
    from redyn.mechanics.mechanism import from_display

    path = _figure_path(args.out)
    check_free([path], args.force)
    model = load_model(args.model)
    q = None if args.q is None else from_display(model.mechanism.coordinates, args.q)
    _save(draw_machine(model, q), path, args.force)
    print(f"wrote {path}")
    return 0


def cmd_workspace(args) -> int:
    from redyn.draw.workspace import boundary_table, workspace, workspace_figure, workspace_table
    from redyn.io.files import write_text
    from redyn.io.load import load_model

    path = _figure_path(args.out)
    table, outline = path.with_suffix(".csv"), path.with_name(f"{path.stem}_boundary.csv")
    check_free([path, table, outline], args.force)
    model = load_model(args.model)
    ws = workspace(model, args.point, ground=args.ground)
    _save(workspace_figure(ws, model), path, args.force)
    write_text(table, workspace_table(ws, model), args.force)
    write_text(outline, boundary_table(ws), args.force)
    for name, (value, _, _) in ws.figures.items():
        print(f"  {name:32s} {value:8.3f} m")
    print(f"wrote {path}, {table}, {outline}")
    return 0


def cmd_animate(args) -> int:
    from redyn.draw.animate import animate, read_run
    from redyn.io.load import load_model

    out = Path(args.out)
    check_free([out], args.force)
    model = load_model(args.model)
    run = read_run(args.run, model)
    animate(model, run, out, fps=args.fps, speed=args.speed, overwrite=args.force)
    print(f"wrote {out} ({run.t[-1] - run.t[0]:g} s of run at {args.fps:g} fps, "
          f"speed {args.speed:g})")
    return 0


def register(sub, model_sub, floats) -> None:
    """Add ``model draw``, ``model workspace`` (to ``model_sub``) and ``animate`` (to ``sub``)."""
    dr = model_sub.add_parser("draw", help="draw the machine at a configuration")
    dr.add_argument("model", nargs="?", default="forging_manipulator")
    dr.add_argument("--q", type=floats,
                    help="coordinates in deg, m for a slider (default: the reference)")
    dr.add_argument("--out", type=out_option, required=True, help="FILE.png or FILE.svg")
    dr.add_argument("--force", action="store_true", help="replace an existing file")
    dr.set_defaults(func=cmd_draw)

    ws = model_sub.add_parser("workspace", help="the working-range diagram of a point, "
                              "with its data-sheet figures (and a CSV table)")
    ws.add_argument("model", nargs="?", default="forging_manipulator")
    ws.add_argument("--point", help="link.point (default: the tool point, e.g. bucket.tip)")
    ws.add_argument("--ground", type=float, default=0.0,
                    help="ground level Z in m, base frame (default 0: the base origin)")
    ws.add_argument("--out", type=out_option, required=True, help="FILE.png or FILE.svg (and FILE.csv, "
                    "FILE_boundary.csv beside it)")
    ws.add_argument("--force", action="store_true", help="replace existing files")
    ws.set_defaults(func=cmd_workspace)

    an = sub.add_parser("animate", help="animate a simulated or measured run")
    an.add_argument("run", help="simulation.csv of 'redyn simulate', or a measured run")
    an.add_argument("--model", default="forging_manipulator",
                    help="built-in name or model file (default forging_manipulator)")
    an.add_argument("--out", type=out_option, required=True, help="FILE.gif (or FILE.mp4 where ffmpeg exists)")
    an.add_argument("--fps", type=float, default=25.0, help="frames per second (default 25)")
    an.add_argument("--speed", type=float, default=1.0,
                    help="run seconds per second of animation (default 1)")
    an.add_argument("--force", action="store_true", help="replace an existing file")
    an.set_defaults(func=cmd_animate)
