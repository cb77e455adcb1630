"""``redyn feedforward`` and ``redyn control-demo``: thin commands over redyn.control.

    redyn feedforward [MODEL] --trajectory lift="1.30 - 0.02*(1-cos(pi*t/2))" ...
                      [--duration S] [--sample-period S] --out DIR [--force]
    redyn control-demo [MODEL] [--duration S] [--control-period S] --out DIR [--force]
"""

from __future__ import annotations

import sys
from pathlib import Path

from redyn.cli.common import check_free
from redyn.errors import RedynError


def _specs(items, flag: str) -> dict[str, str]:
    out = {}
    for spec in items or []:
        name, sep, expr = spec.partition("=")
        if not sep or not name.strip():
            raise RedynError(f"{flag} needs NAME=EXPR, got '{spec}'")
        out[name.strip()] = expr
    return out


def cmd_feedforward(args) -> int:
    from redyn.control.feedforward import feedforward
    from redyn.io.files import output_folder
    from redyn.io.load import load_model
    from redyn.plots import plt, save

    model = load_model(args.model)
    out = Path(args.out)
    csv = out / "feedforward.csv"
    check_free([csv, out / "feedforward.png", out / "feedforward.svg"], args.force)
    ff = feedforward(model, _specs(args.trajectory, "--trajectory"), duration=args.duration,
                     sample_period=args.sample_period)
    output_folder(out)
    ff.to_csv(csv, overwrite=args.force)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, a in enumerate(ff.actuators):
        axes[0].plot(ff.t, ff.d[:, i], label=a)
        axes[1].plot(ff.t, ff.p_cap[:, i] / 1e6, label=f"p_cap {a}")
        axes[1].plot(ff.t, ff.p_rod[:, i] / 1e6, "--", label=f"p_rod {a}")
        axes[2].plot(ff.t, ff.u[:, i], label=a)
    for ax, lab in zip(axes, ("d [m]", "pressure [MPa]", "u [V]")):
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"feedforward (inverse model): {model.name}")
    figs = save(fig, out / "feedforward", overwrite=args.force)
    print(f"wrote {csv}, " + ", ".join(str(f) for f in figs))
    for w in ff.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return 0


def cmd_control_demo(args) -> int:
    from redyn.control.demo import compare_controllers, write_comparison
    from redyn.io.load import load_model

    model = load_model(args.model)
    out = Path(args.out)
    check_free([out / "tracking.csv", out / "tracking.md", out / "tracking.png"], args.force)
    cmp = compare_controllers(model, duration=args.duration, control_period=args.control_period)
    paths = write_comparison(cmp, out, overwrite=args.force)
    print(cmp.markdown())
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def register(sub) -> None:
    ff = sub.add_parser("feedforward", help="valve inputs of a desired cylinder motion "
                        "(the inverse model: forces, pressures, flows, inputs)")
    ff.add_argument("model", nargs="?", default="forging_manipulator")
    ff.add_argument("--trajectory", action="append", metavar="NAME=EXPR",
                    help="desired length of a cylinder in m: an expression of t or "
                    "table:file.csv[:column] (default: hold the reference length)")
    ff.add_argument("--duration", type=float, help="s (default: the model's experiment)")
    ff.add_argument("--sample-period", type=float, default=1e-3, help="s (default 0.001)")
    ff.add_argument("--out", default="redyn-out", help="output folder (default redyn-out)")
    ff.add_argument("--force", action="store_true", help="replace existing output files")
    ff.set_defaults(func=cmd_feedforward)
    demo = sub.add_parser("control-demo", help="model-based control against PI alone on a "
                          "demanding motion: tracking errors, table and figure")
    demo.add_argument("model", nargs="?", default="forging_manipulator")
    demo.add_argument("--duration", type=float, default=12.0, help="s (default 12)")
    demo.add_argument("--control-period", type=float, default=1e-3, help="s (default 0.001)")
    demo.add_argument("--out", default="redyn-out", help="output folder (default redyn-out)")
    demo.add_argument("--force", action="store_true", help="replace existing output files")
    demo.set_defaults(func=cmd_control_demo)
