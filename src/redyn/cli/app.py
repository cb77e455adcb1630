"""The ``redyn`` command line: a thin layer that parses, calls the library, writes files.

Every error redyn raises on purpose is printed as one message on stderr (an expression
error adds its text and a caret under the bad column) with exit code 2, never a traceback;
nothing is overwritten without asking.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from redyn.cli.common import (Progress, brake_line, check_free, name_expressions,
                              name_numbers, named_option, out_option)
from redyn.errors import RedynError, RedynWarning, SimulationError
from redyn.io.files import output_folder
from redyn.plant.simulate import DEFAULT_RTOL


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got '{text}'")


def cmd_model_show(args) -> int:
    from redyn.cli.describe import describe_model
    from redyn.io.load import load_model
    from redyn.mechanics.mechanism import from_display

    model = load_model(args.model)
    q = None if args.q is None else from_display(model.mechanism.coordinates, args.q)
    qdot = None if args.qdot is None else np.asarray(args.qdot)
    for what, v in (("--q", q), ("--qdot", qdot)):
        if v is not None and v.shape != (model.n,):
            raise RedynError(f"{what} needs {model.n} values ({', '.join(model.coordinate_names)})")
    print(describe_model(model, q, qdot))
    return 0


def cmd_model_list(args) -> int:
    from redyn.cli.describe import describe_model_list

    print(describe_model_list())
    return 0


def cmd_simulate(args) -> int:
    from redyn.cli.control import gains_given
    from redyn.io.load import load_model
    from redyn.plant.simulate import simulate

    model = load_model(args.model)
    if args.cylinder_force or args.joint_torque or model.mechanism.supply is None:
        from redyn.cli.mechanical import cmd_simulate_mechanism   # no [hydraulics]
        return cmd_simulate_mechanism(args, model)
    if (args.controller or args.reference or gains_given(args)    # closed (cli/control.py)
            or args.control_period is not None):
        from redyn.cli.control import cmd_simulate_closed_loop
        return cmd_simulate_closed_loop(args)
    inputs = name_expressions(args.input, "--input")   # parsed by simulate
    parameters = name_numbers(args.param)   # checked by simulate (names, admissible values)
    out = Path(args.out)
    csv_path = out / "simulation.csv"
    gif = out / "simulation.gif"
    check_free([csv_path, out / "simulation.png", out / "simulation.svg"]
               + ([gif] if args.animate else []), args.force)
    print(f"simulating {model.name} (compiling its equations on first use; cached)...",
          file=sys.stderr)
    try:
        result = simulate(model, inputs, args.duration, rtol=args.rtol,
                          output_period=args.output_period, coordinates=args.coordinates,
                          method=args.method, progress=Progress("simulating"),
                          parameters=parameters or None,
                          initial_rod_pressure=args.rod_pressure)
    except SimulationError as exc:
        if exc.result is None or len(exc.result.t) < 2:
            raise
        # Keep what was computed (the CSV header says "status: failed") and say why.
        _write_simulation(exc.result, model, out, csv_path, args.force)
        raise SimulationError(f"{exc} (the run up to t = {exc.result.t[-1]:.6g} s is in "
                              f"{csv_path})") from None
    figs = _write_simulation(result, model, out, csv_path, args.force)
    if args.animate:          # the machine moving through the run, pressures beside it
        from redyn.draw.animate import Run, animate

        animate(model, Run(result.t, result.q, None, result.p_cap, result.p_rod, str(csv_path)),
                gif, overwrite=args.force)
        figs.append(gif)
    st = result.stats
    print(f"simulated {result.t[-1]:g} s in {st['wall_seconds'] * 1e3:.1f} ms "
          f"({st['method']}, compile {st['compile_seconds']:.2f} s); wrote {csv_path}, "
          + ", ".join(str(f) for f in figs))
    for i, a in enumerate(result.actuators):
        print(f"  {a:12s} d {result.d[0, i]:.4f} -> {result.d[-1, i]:.4f} "
              f"{result.unit('d', a)}, "
              f"p_cap {result.p_cap[:, i].min() / 1e6:.2f}..{result.p_cap[:, i].max() / 1e6:.2f} MPa, "
              f"p_rod {result.p_rod[:, i].min() / 1e6:.2f}..{result.p_rod[:, i].max() / 1e6:.2f} MPa")
    if brake_line(result):
        print(brake_line(result))
    return 0


def _write_simulation(result, model, out: Path, csv_path: Path, force: bool) -> list[Path]:
    """The CSV and figures of a run, then its warnings on stderr; the figure paths."""
    from redyn.plots import save, simulation_figure

    output_folder(out)
    result.to_csv(csv_path, overwrite=force)
    figs = save(simulation_figure(result, model.mechanism.title), out / "simulation",
                overwrite=force)
    for w in result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return figs


def build_parser() -> argparse.ArgumentParser:
    from redyn.cli.control import DEFAULT_CONTROL_PERIOD, add_gain_arguments
    from redyn.cli.control import register as register_control
    from redyn.cli.design import register as register_design
    from redyn.cli.draw import register as register_draw
    from redyn.cli.export import register as register_export
    from redyn.cli.mjcf import register as register_mjcf
    from redyn.cli.sweep import register as register_sweep
    from redyn.cli.weigh import register as register_weigh
    from redyn.cli.workflow import register as register_workflow

    p = argparse.ArgumentParser(prog="redyn", description="Reduced closed-form dynamics of "
                                "hydraulic manipulators with multi-closed-loop mechanisms.")
    p.add_argument("--traceback", action="store_true",
                   help="on an error, show the Python traceback (for reporting a bug)")
    sub = p.add_subparsers(dest="command", required=True)

    mp = sub.add_parser("model", help="inspect a machine")
    msub = mp.add_subparsers(dest="action", required=True)
    show = msub.add_parser("show", help="print the machine and its dynamic terms at a state")
    show.add_argument("model", nargs="?", default="forging_manipulator",
                      help="built-in name or model file (default: forging_manipulator)")
    show.add_argument("--q", type=_floats, help="coordinates in deg (m for a slider), e.g. -10,-80 "
                      "(default: the reference configuration)")
    show.add_argument("--qdot", type=_floats, help="coordinate rates in rad/s (default 0)")
    show.set_defaults(func=cmd_model_show)
    lst = msub.add_parser("list", help="list the built-in and gallery machines and their files")
    lst.set_defaults(func=cmd_model_list)
    register_draw(sub, msub, _floats)

    sim = sub.add_parser("simulate", help="simulate the machine with its hydraulic drives "
                         "(default: the paper's validation experiment)")
    sim.add_argument("model", nargs="?", default="forging_manipulator")
    sim.add_argument("--input", action="append", metavar="NAME=EXPR",
                     help="valve input of a cylinder in V: an expression of t, "
                     "step(t0,a,b), ramp(t0,t1,a,b) or table:file.csv[:column]")
    sim.add_argument("--cylinder-force", action="append", metavar="NAME=EXPR",
                     help="for a machine without [hydraulics]: the force of a cylinder in "
                     "N (+ extends), an expression of t (default 0)")
    sim.add_argument("--joint-torque", action="append", metavar="NAME=EXPR",
                     help="for a machine without [hydraulics]: a torque on a coordinate "
                     "in N m, an expression of t (default 0)")
    sim.add_argument("--param", action="append", metavar="NAME=NUMBER",
                     help="a parameter's value in SI, e.g. payload.mass=1200 or "
                     "lift.coulomb_friction=3000 (no recompilation)")
    sim.add_argument("--rod-pressure", type=float, metavar="PA", help="rod pressures of the "
                     "initial rest (default: the experiment's; a payload may need more)")
    sim.add_argument("--duration", type=float, help="s (default: the model's experiment)")
    sim.add_argument("--rtol", type=float, default=DEFAULT_RTOL,
                     help=f"relative tolerance (default {DEFAULT_RTOL:g})")
    sim.add_argument("--output-period", type=float, default=0.01, help="s (default 0.01)")
    sim.add_argument("--coordinates", choices=("actuator", "joint"),
                     help="state coordinates (default: actuator when fully actuated)")
    sim.add_argument("--method", choices=("bdf", "cvodes"),
                     help="integrator: redyn's native BDF (default) or CVODES")
    sim.add_argument("--controller", choices=("pi", "model-based"),
                     help="close the loop: a built-in controller sampled every "
                     "--control-period tracks --reference (tracking error in the CSV)")
    sim.add_argument("--reference", action="append", metavar="NAME=EXPR",
                     help="with --controller: desired length of a cylinder in m, an "
                     "expression of t (default: hold the initial length)")
    sim.add_argument("--control-period", type=float,
                     help=f"with --controller: s (default {DEFAULT_CONTROL_PERIOD:g})")
    add_gain_arguments(sim)
    sim.add_argument("--out", type=out_option, default="redyn-out", help="output folder (default redyn-out)")
    sim.add_argument("--animate", action="store_true",
                     help="also write simulation.gif: the machine moving through the run")
    sim.add_argument("--force", action="store_true", help="replace existing output files")
    sim.set_defaults(func=cmd_simulate)

    register_export(sub)
    register_mjcf(sub)
    register_sweep(sub)
    register_workflow(sub)
    register_control(sub)
    register_design(sub)
    register_weigh(sub)
    return p


def _join_negative_values(argv: list[str]) -> list[str]:
    """'--q -10,-80' reads as an option to argparse; make it '--q=-10,-80'."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in ("--q", "--qdot") and i + 1 < len(argv) and argv[i + 1][:2].lstrip("-")[:1].isdigit():
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


BUG_REPORT = ("this is a bug in redyn, not in your input: please report it with the output "
              "of the same command run with --traceback")


@contextlib.contextmanager
def _redyn_warnings():
    """redyn's own warnings (RedynWarning) as one line each on stderr, in its words."""
    with warnings.catch_warnings():
        shown = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, RedynWarning):
                print(f"redyn: warning: {message}", file=sys.stderr)
            else:
                shown(message, category, filename, lineno, file, line)
        warnings.showwarning = show
        yield


def _quiet_stdout() -> None:
    """Point stdout at os.devnull: the interpreter's flush at exit must not raise
    BrokenPipeError again (the Python documentation's advice, signal module, SIGPIPE)."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def main(argv=None) -> int:
    """Run one command; 0 on success, 2 on an error of the input (one line on stderr,
    naming the file, field or time), 1 on a bug of redyn, 130 when interrupted, 141
    (quietly) when the reader of its output has gone (a pipe into ``head``)."""
    for stream in (sys.stdout, sys.stderr):     # an ASCII locale must not fail on "θ"
        with contextlib.suppress(AttributeError, ValueError):
            stream.reconfigure(errors="backslashreplace")
    parser = build_parser()
    argv = _join_negative_values(sys.argv[1:] if argv is None else list(argv))
    args = parser.parse_args(argv)
    try:
        with _redyn_warnings():
            return args.func(args)
    except RedynError as exc:
        if args.traceback:
            raise
        print(f"redyn: error: {named_option(parser, argv, exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("redyn: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:        # stdout's reader left (redyn model show ... | head)
        _quiet_stdout()
        return 141                 # 128 + SIGPIPE, as a tool the closed pipe stopped
    except Exception as exc:       # noqa: BLE001  (anything else is redyn's fault)
        if args.traceback:
            raise
        print(f"redyn: internal error: {type(exc).__name__}: {exc}\nredyn: {BUG_REPORT}",
              file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
