"""Command-line subcommands of the paper's section V workflow: synth, identify, validate.

``register(subparsers)`` adds them to the ``redyn`` parser; each is a thin layer over
:mod:`redyn.identification.synth`, :mod:`redyn.identification.identify` and :mod:`redyn.identification.validate`. No file is ever
overwritten unless ``--force`` is given, and the model file read is never written.

    redyn synth [MODEL] --out FILE [--seed N] [--inputs FILE]   a synthetic measured run
    redyn identify DATA [--model MODEL] [--param NAME ...] [--out DIR]
    redyn validate [MODEL] DATA [--out DIR]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from redyn.cli.common import Progress, check_free, name_expressions, out_option
from redyn.errors import RedynError
from redyn.identification.sensors import RIG_POSITION_NOISE, RIG_PRESSURE_NOISE, RIG_QUANTIZATION
from redyn.io.files import output_name

DEFAULT_OUT = "redyn-out"


def _model_and_measurement(data_path: str, model_arg: str | None):
    """(model, measurement): the model named on the command line, else the one recorded
    in the data file's metadata (model_file if it exists, else model), else the forging
    manipulator; and the data file, read once, with a column set for every cylinder of
    the model and no other."""
    from redyn.io.load import builtin_models, load_model
    from redyn.io.measurement import read_measurement

    if model_arg:
        model = load_model(model_arg)
        return model, read_measurement(data_path, model.actuator_names)
    measurement = read_measurement(data_path)
    meta = measurement.metadata
    if meta.get("model_file") and Path(meta["model_file"]).is_file():
        model = load_model(meta["model_file"])
    elif meta.get("model") in builtin_models():
        model = load_model(meta["model"])
    else:
        model = load_model("forging_manipulator")
    if set(measurement.actuators) != set(model.actuator_names):
        # read again against the model's cylinders: raises, naming the column at fault
        measurement = read_measurement(data_path, model.actuator_names)
    return model, measurement


#: The spool's damping ratio when --spool-frequency is given without --spool-damping.
DEFAULT_SPOOL_DAMPING = 0.7


def _spool_dynamics(args, default=None):
    """The valve spool of --spool-frequency (Hz) and --spool-damping, else ``default``
    (with --spool-damping alone: the default's frequency at that damping). A damping
    with no spool to damp is refused, not ignored."""
    from redyn.hydraulics import SpoolDynamics

    damping, hz = args.spool_damping, args.spool_frequency
    if hz is not None and not (math.isfinite(hz) and hz > 0):
        raise RedynError(f"--spool-frequency must be a positive number of Hz, got {hz:g}")
    if damping is not None and not (math.isfinite(damping) and damping >= 0):
        raise RedynError(f"--spool-damping must be a finite number >= 0, got {damping:g}")
    if hz is None:
        if damping is None:
            return default
        if default is None:
            raise RedynError(f"--spool-damping {damping:g} needs --spool-frequency: "
                             "without it the valves have no spool dynamics to damp")
        return SpoolDynamics(default.natural_frequency, damping)
    return SpoolDynamics(2 * math.pi * hz,
                         DEFAULT_SPOOL_DAMPING if damping is None else damping)


def _spool(args):
    """SystemOptions with the spool of the command line, or None (the paper's valve)."""
    spool = _spool_dynamics(args)
    if spool is None:
        return None
    from redyn.plant.system import SystemOptions

    return SystemOptions(spool=spool)


# -- synth ---------------------------------------------------------------------------------
def _synth_inputs(args, model) -> dict | None:
    """The valve inputs of --inputs FILE (a column u_<cylinder> per cylinder, as
    ``redyn design-experiment`` writes) and --input NAME=SPEC (these win), else None.
    With --inputs, --duration and --sample-period default to the table's length and step."""
    from redyn.identification.excitation import read_input_table

    inputs = dict(read_input_table(args.inputs, model.actuator_names)) if args.inputs else {}
    if inputs:
        t = next(iter(inputs.values())).t
        args.duration = float(t[-1]) if args.duration is None else args.duration
        args.sample_period = (float(t[1] - t[0]) if args.sample_period is None
                              else args.sample_period)
    inputs.update(name_expressions(args.input, "--input"))   # parsed by synthesize
    return inputs or None


def cmd_synth(args) -> int:
    from redyn.identification.synth import DEFAULT_SPOOL, synthesize
    from redyn.io.load import load_model
    from redyn.io.measurement import write_measurement
    from redyn.plant.system import nominal_parameters

    out = Path(args.out)
    check_free([out], args.force)
    model = load_model(args.model)
    if args.no_spool and (args.spool_frequency is not None or args.spool_damping is not None):
        raise RedynError("--no-spool cannot be given with --spool-frequency or "
                         "--spool-damping (an ideal valve has no spool)")
    spool = None if args.no_spool else _spool_dynamics(args, DEFAULT_SPOOL)
    print(f"synthesizing a run of {model.name} (seed {args.seed}; compiling on first use)...",
          file=sys.stderr)
    inputs = _synth_inputs(args, model)
    m, true = synthesize(model, seed=args.seed, perturbation=args.perturbation, spool=spool,
                         position_noise=args.position_noise, quantization=args.quantization,
                         pressure_noise=None if args.no_pressures else args.pressure_noise,
                         sample_period=args.sample_period, duration=args.duration,
                         include_velocity=args.true_velocity, inputs=inputs,
                         payload=args.payload, initial_rod_pressure=args.rod_pressure)
    write_measurement(out, m, overwrite=args.force)
    print(f"wrote {out}: {len(m.t)} samples every {m.t[1] - m.t[0]:.4g} s over "
          f"{m.t[-1] - m.t[0]:.4g} s, cylinders {', '.join(m.actuators)}"
          + ("" if m.p_cap is None else ", with pressures"))
    nominal = nominal_parameters(model)
    print("true parameters of the synthetic rig (also in the file's metadata):")
    for k, v in true.items():
        print(f"  {k:32s} {v:12.5g}   ({deviation(v, nominal[k])} from the model file)")
    return 0


def deviation(value: float, reference: float) -> str:
    """value's deviation from reference: "+3.1 %", or "+2e-05 absolute" where the
    reference is 0 (no relative deviation exists)."""
    if reference == 0:
        return f"{value - reference:+.3g} absolute"
    return f"{100 * (value / reference - 1):+5.1f} %"


# -- identify ------------------------------------------------------------------------------
def cmd_identify(args) -> int:
    from redyn.identification.identify import identify
    from redyn.identification.model_update import check_writable
    from redyn.identification.report import report_paths, write_report

    model, measurement = _model_and_measurement(args.data, args.model)
    out = Path(args.out)
    model_path = out / f"{output_name(model.name)}_identified.toml"
    check_free([*report_paths(out), model_path], args.force)
    if args.param:               # each fitted value must be writable: fail before the fit
        check_writable(model, args.param)
    print(f"identifying {', '.join(args.param) if args.param else 'V01, V02, C_t, F_c, beta of every cylinder'}"
          f" of {model.name} from {args.data} (compiling on first use)...", file=sys.stderr)
    result = identify(model, measurement, fit=args.param or None, starts=args.starts,
                      seed=args.seed, tolerance=args.tolerance, options=_spool(args),
                      progress=Progress("identifying"))
    files = write_report(result, out, overwrite=args.force)
    files.append(_write_identified(result, model_path, model, args.force))
    print(f"{result.status}: cost {result.cost:.6g} (chi2/dof {result.chi2_per_dof:.3f}), "
          f"{result.n_evaluations} simulations with sensitivities, "
          f"{result.wall_seconds:.1f} s")
    for row in result.rows():
        flag = ("identifiable" if row["identifiable"] else "determined" if row["determined"]
                else "NOT determined")
        truth = (f"  true {row['true']:.5g} ({deviation(row['identified'], row['true'])})"
                 if "true" in row else "")
        print(f"  {row['parameter']:32s} {row['nominal']:11.5g} -> {row['identified']:11.5g}"
              f" ± {row['std_error']:.2g} ({row['relative_std_error_percent']:.1f} %) "
              f"{flag}{truth}")
    for name, combination in result.combinations.items():
        print(f"  {name} = {combination}")
    for w in result.warnings:
        print(f"  warning: {w}")
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def _write_identified(result, path, model, force):
    """The identified model file: every fitted value; for base parameters without a
    physically consistent point (base_fit.consistent_point), the identifiable ones, said."""
    from redyn.errors import InputError
    from redyn.identification.model_update import write_model

    try:
        return write_model(result, path, model, overwrite=force)
    except InputError as exc:
        if not result.combinations or "physically consistent" not in str(exc):
            raise
        kept = [n for n, ok in zip(result.names, result.identifiable) if ok]
        print(f"  warning: {exc}; wrote the identifiable values instead "
              f"({', '.join(kept) or 'none'}), the other base parameters at the prior")
        return write_model(result, path, model, overwrite=force, which="identifiable")


# -- validate ------------------------------------------------------------------------------
def cmd_validate(args) -> int:
    from redyn.identification.validate import output_paths, validate, write_outputs

    model, measurement = _model_and_measurement(args.data, args.model)
    out = Path(args.out)
    check_free(output_paths(out), args.force)
    print(f"validating {model.name} against {args.data} (compiling on first use)...",
          file=sys.stderr)
    result = validate(model, measurement, settle=args.settle, tail=args.tail,
                      options=_spool(args))
    files = write_outputs(result, out, overwrite=args.force)
    print(result.summary())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


# -- the parser ----------------------------------------------------------------------------
def _spool_options(p, default_help: str) -> None:
    p.add_argument("--spool-frequency", type=float, metavar="HZ",
                   help=f"valve spool natural frequency in Hz ({default_help})")
    p.add_argument("--spool-damping", type=float,
                   help=f"valve spool damping ratio (default {DEFAULT_SPOOL_DAMPING:g})")


def register(subparsers) -> None:
    """Add the subcommands synth, identify and validate to an argparse subparsers object."""
    s = subparsers.add_parser("synth", help="write a synthetic measured run: the model with "
                              "perturbed hydraulic parameters, valve spool dynamics and noisy, "
                              "quantized sensors")
    s.add_argument("model", nargs="?", default="forging_manipulator",
                   help="built-in name or model file (default: forging_manipulator)")
    s.add_argument("--out", type=out_option, required=True, metavar="FILE", help="measurement CSV to write")
    s.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    s.add_argument("--perturbation", type=float, default=0.3,
                   help="relative perturbation of V01, V02, C_t, F_c, beta (default 0.3)")
    s.add_argument("--input", action="append", metavar="NAME=EXPR",
                   help="valve input of a cylinder in V, as for simulate (default: the "
                   "model's experiment)")
    s.add_argument("--inputs", metavar="FILE", help="a table of every cylinder's input "
                   "(columns t, u_<cylinder>), as design-experiment writes")
    s.add_argument("--duration", type=float, help="s (default: the model's experiment)")
    s.add_argument("--sample-period", type=float, help="s (default: the experiment's)")
    s.add_argument("--position-noise", type=float, default=RIG_POSITION_NOISE,
                   help=f"m (default {RIG_POSITION_NOISE:g})")
    s.add_argument("--quantization", type=float, default=RIG_QUANTIZATION,
                   help=f"m (default {RIG_QUANTIZATION:g})")
    pressures = s.add_mutually_exclusive_group()     # a record without pressures has no
    pressures.add_argument("--pressure-noise", type=float, default=RIG_PRESSURE_NOISE,
                           help=f"Pa (default {RIG_PRESSURE_NOISE:g})")   # pressure sensors
    pressures.add_argument("--no-pressures", action="store_true", help="record positions only")
    s.add_argument("--payload", type=float, metavar="KG", help="the payload the machine "
                   "carries, at its [payload] place (e.g. soil in the bucket; default none)")
    s.add_argument("--rod-pressure", type=float, metavar="PA", help="rod pressures of the "
                   "initial rest (default: the experiment's; a payload may need more)")
    s.add_argument("--true-velocity", action="store_true", help="also record the rig's true "
                   "cylinder velocities (v_ columns), to judge the velocity estimators")
    _spool_options(s, "for every valve, replacing the file's; default 8")
    s.add_argument("--no-spool", action="store_true", help="the model file's valves (ideal unless "
                   "its [valve] tables give spool dynamics)")
    s.add_argument("--force", action="store_true", help="replace an existing file")
    s.set_defaults(func=cmd_synth)

    i = subparsers.add_parser("identify", help="identify hydraulic parameters from a "
                              "measured run (paper section V.B)")
    i.add_argument("data", help="measurement CSV (t, u_*, d_*, optional p_cap_*, p_rod_*)")
    i.add_argument("--model", help="built-in name or model file (default: the one named in "
                   "the data's metadata, else forging_manipulator)")
    i.add_argument("--param", action="extend", nargs="+", metavar="NAME",
                   help="parameters to identify, e.g. lift.leakage, links.arm.com_x, or "
                   "'base' for the inertial base parameters (default: dead volumes, "
                   "leakage, Coulomb and viscous friction of every cylinder)")
    i.add_argument("--starts", type=int, default=3, help="multi-start count (default 3)")
    i.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    i.add_argument("--tolerance", type=float, default=0.05,
                   help="relative precision (2 sigma) for 'identifiable' (default 0.05)")
    _spool_options(i, "replaces every valve's; default: the model file's valves, "
                       "ideal unless its [valve] tables give spool dynamics")
    i.add_argument("--out", type=out_option, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    i.add_argument("--force", action="store_true", help="replace existing output files")
    i.set_defaults(func=cmd_identify)

    v = subparsers.add_parser("validate", help="compare the model with a measured run "
                              "(paper section V.C, Fig. 8)")
    v.add_argument("model", nargs="?", default=None,
                   help="built-in name or model file (default: the one named in the data's "
                   "metadata, else forging_manipulator)")
    v.add_argument("data", help="measurement CSV")
    v.add_argument("--settle", type=float, default=1.0,
                   help="s of start-up transient left out of the metrics (default 1)")
    v.add_argument("--tail", type=float, default=0.5,
                   help="s at the end left out of the metrics (default 0.5)")
    _spool_options(v, "replaces every valve's; default: the model file's valves, "
                       "ideal unless its [valve] tables give spool dynamics")
    v.add_argument("--out", type=out_option, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    v.add_argument("--force", action="store_true", help="replace existing output files")
    v.set_defaults(func=cmd_validate)
