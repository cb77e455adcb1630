"""``redyn feedforward``, ``redyn control-demo`` and ``redyn simulate --controller``: thin
commands over redyn.control.

    redyn feedforward [MODEL] --trajectory lift="1.30 - 0.02*(1-cos(pi*t/2))" ...
                      [--duration S] [--sample-period S] --out DIR [--force]
    redyn control-demo [MODEL] [--reference NAME=EXPR ...] [--duration S] [--control-period S]
                       --out DIR [--force]
    redyn simulate [MODEL] --controller pi|model-based [--reference NAME=EXPR ...]
                   [--control-period S] [--kp K[,K...]] [--ki K[,K...]] [--kd K[,K...]]
                   [--duration S] [--rtol R] --out DIR [--force]

Gains not given are tuned from the linearized plant at the start (the run says how).
"""

from __future__ import annotations

import sys
from pathlib import Path

from redyn.cli.common import brake_line, check_free, name_expressions, out_option
from redyn.errors import RedynError


GAINS = (("kp", "V/m"), ("ki", "V/(m s)"), ("kd", "V s/m"))
#: s, the control period of ``--controller`` and ``control-demo`` when none is given.
DEFAULT_CONTROL_PERIOD = 1e-3


def add_gain_arguments(parser) -> None:
    """--kp, --ki, --kd of ``redyn simulate --controller``."""
    for name, unit in GAINS:
        parser.add_argument(f"--{name}", metavar="K[,K...]",
                            help=f"with --controller: gain {name} in {unit}, one number or "
                            "one per cylinder (default: tuned from the linearized plant)"
                            + (" (model-based only)" if name == "kd" else ""))


def gains_given(args) -> bool:
    return any(getattr(args, k, None) is not None for k, _ in GAINS)


def _gain(text: str, flag: str):
    """The numbers of a --kp/--ki/--kd value ("1000" or "1000,800")."""
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise RedynError(f"{flag} needs a number or numbers separated by commas (one per "
                         f"cylinder), got '{text}'") from None
    return values[0] if len(values) == 1 else values


def controller_from_args(args):
    """The controller of ``redyn simulate``: the name, or an instance with the gains given
    (checked by the controller: InputError naming the gain)."""
    if not gains_given(args):
        return args.controller
    from redyn.control.controllers import ModelBasedController, PIController

    gains = {k: _gain(getattr(args, k), f"--{k}") for k, _ in GAINS
             if getattr(args, k, None) is not None}
    if args.controller != "model-based" and "kd" in gains:
        raise RedynError("--kd needs --controller model-based (the PI controller has no "
                         "derivative gain)")
    return (ModelBasedController if args.controller == "model-based" else PIController)(**gains)


def cmd_feedforward(args) -> int:
    from redyn.control.feedforward import feedforward
    from redyn.io.files import output_folder
    from redyn.io.load import load_model
    from redyn.plots import plt, save

    model = load_model(args.model)
    out = Path(args.out)
    csv = out / "feedforward.csv"
    check_free([csv, out / "feedforward.png", out / "feedforward.svg"], args.force)
    ff = feedforward(model, name_expressions(args.trajectory, "--trajectory"), duration=args.duration,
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
    cmp = compare_controllers(model, reference=name_expressions(args.reference, "--reference")
                              or None, duration=args.duration,
                              control_period=args.control_period)
    paths = write_comparison(cmp, out, overwrite=args.force)
    print(cmp.markdown())
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_simulate_closed_loop(args) -> int:
    """``redyn simulate --controller``: the closed loop's CSV (with d_ref and the tracking
    error per cylinder) and figure (the simulation's, the reference and the error added)."""
    from redyn.simulation import simulate
    from redyn.errors import SimulationError
    from redyn.io.files import output_folder
    from redyn.io.load import load_model
    from redyn.plots import save, simulation_figure

    if not args.controller:
        given = ["--reference"] * bool(args.reference) + [
            f"--{k}" for k, _ in GAINS if getattr(args, k, None) is not None] + [
            "--control-period"] * (args.control_period is not None)
        raise RedynError(f"{', '.join(given)} need{'s' if len(given) == 1 else ''} "
                         "--controller (pi or model-based)")
    for flag, given in (("--input", args.input), ("--animate", args.animate),
                        ("--method", args.method),
                        ("--coordinates", args.coordinates not in (None, "actuator"))):
        if given:
            raise RedynError(f"{flag} cannot be given with --controller (the controller "
                             "gives the inputs; redyn's BDF in actuator coordinates)")
    if args.control_period is None:
        args.control_period = DEFAULT_CONTROL_PERIOD
    model = load_model(args.model)
    exp = model.mechanism.experiment
    duration = args.duration if args.duration is not None else (exp.duration if exp else None)
    if duration is not None and args.control_period is not None and args.control_period > 0:
        from redyn.control.closed_loop import check_periods
        check_periods(args.control_period, duration)         # before any file or allocation
    controller = controller_from_args(args)
    reference = name_expressions(args.reference, "--reference") or None   # before any folder
    out = Path(args.out)
    csv = out / "simulation.csv"
    check_free([csv, out / "simulation.png", out / "simulation.svg"], args.force)
    print(f"simulating {model.name} under {args.controller} control every "
          f"{args.control_period:g} s (compiling on first use; cached)...", file=sys.stderr)
    try:
        r = simulate(model, duration=args.duration, rtol=args.rtol,
                     output_period=args.output_period, controller=controller,
                     control_period=args.control_period,
                     reference=reference)
    except SimulationError as exc:
        if exc.result is None or len(exc.result.t) < 2:
            raise
        output_folder(out)
        exc.result.to_csv(csv, overwrite=args.force)
        raise SimulationError(f"{exc} (the run up to t = {exc.result.t[-1]:.6g} s is in "
                              f"{csv})") from None
    output_folder(out)
    r.to_csv(csv, overwrite=args.force)
    fig = simulation_figure(r, f"{model.mechanism.title}: {args.controller} control")
    tracking_overlay(fig, r)
    figs = save(fig, out / "simulation", overwrite=args.force)
    for w in r.warnings:
        print(f"warning: {w}", file=sys.stderr)
    st = r.stats
    print(f"initial state: {st['initial_state']}", file=sys.stderr)
    if st.get("tuning"):
        print(f"gains {st['tuning']}", file=sys.stderr)
    print(f"simulated {r.t[-1]:g} s in {st['wall_seconds'] * 1e3:.1f} ms ({args.controller}, "
          f"{st['control_period']:g} s period); wrote {csv}, " + ", ".join(str(f) for f in figs))
    rotary = [a for a in model.actuator_names if a not in model.mechanism.cylinders]
    for a, e in r.tracking().items():
        unit, k = ("mrad", 1e3) if a in rotary else ("mm", 1e3)
        print(f"  {a:12s} tracking error max {e['max'] * k:.3f} {unit}, RMS "
              f"{e['rms'] * k:.3f} {unit}")
    if brake_line(r):
        print(brake_line(r))
    return 0


def tracking_overlay(fig, result) -> None:
    """The reference (dashed) over each cylinder's position panel of ``simulation_figure``
    and the tracking error (mm) on a second axis of it."""
    top = [ax for ax in fig.axes if ax.get_ylabel().startswith("d_")]
    for i, ax in enumerate(top):
        ax.plot(result.t, result.d_ref[:, i], "--", color="k", lw=0.8, label="reference")
        err = ax.twinx()
        err.plot(result.t, result.error[:, i] * 1e3, color="C3", lw=0.8)
        err.set_ylabel("tracking error [mm]", color="C3")
        ax.legend(loc="best", fontsize=8)


def register(sub) -> None:
    ff = sub.add_parser("feedforward", help="valve inputs of a desired cylinder motion "
                        "(the inverse model: forces, pressures, flows, inputs)")
    ff.add_argument("model", nargs="?", default="forging_manipulator")
    ff.add_argument("--trajectory", action="append", metavar="NAME=EXPR",
                    help="desired length of a cylinder in m: an expression of t or "
                    "table:file.csv[:column] (its values in m, cm or mm; default: hold the "
                    "reference length)")
    ff.add_argument("--duration", type=float, help="s (default: the model's experiment)")
    ff.add_argument("--sample-period", type=float, default=1e-3, help="s (default 0.001)")
    ff.add_argument("--out", type=out_option, default="redyn-out", help="output folder (default redyn-out)")
    ff.add_argument("--force", action="store_true", help="replace existing output files")
    ff.set_defaults(func=cmd_feedforward)
    demo = sub.add_parser("control-demo", help="model-based control against PI alone on a "
                          "demanding motion: tracking errors, table and figure")
    demo.add_argument("model", nargs="?", default="forging_manipulator")
    demo.add_argument("--reference", action="append", metavar="NAME=EXPR",
                      help="desired length of a cylinder in m, an expression of t (default: "
                      "the paper's motion on the forging manipulator; on another machine "
                      "each cylinder strokes 40 mm from the experiment's start and back)")
    demo.add_argument("--duration", type=float, default=12.0, help="s (default 12)")
    demo.add_argument("--control-period", type=float, default=DEFAULT_CONTROL_PERIOD,
                      help=f"s (default {DEFAULT_CONTROL_PERIOD:g})")
    demo.add_argument("--out", type=out_option, default="redyn-out", help="output folder (default redyn-out)")
    demo.add_argument("--force", action="store_true", help="replace existing output files")
    demo.set_defaults(func=cmd_control_demo)
