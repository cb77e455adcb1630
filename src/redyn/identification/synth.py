"""A synthetic test rig: measurements from a machine deliberately richer than the model.

The paper (section V) identifies V01, V02, C_t, F_c and β of each cylinder on the real
forging manipulator and then validates the model against measured positions. To test
that workflow without the rig, :func:`synthesize` plays the rig:

* the hydraulic parameters differ from the model file's: the dead volumes V01, V02,
  the leakage C_t, the Coulomb friction F_c and the viscous friction β of every
  cylinder are scaled by seeded random factors in [1 − perturbation, 1 + perturbation];
* the valves have second-order spool dynamics (default 8 Hz, damping 0.7), which the
  paper's model (eq. 32, x_v = k_v u) neglects — so no parameter set of the model
  reproduces the rig exactly;
* positions are sampled every 57 ms (the rig's sensor period), with Gaussian sensor
  noise and quantization; chamber pressures with Gaussian noise.

The result is a :class:`~redyn.io.measurement.Measurement` whose metadata marks it
synthetic and records the seed, the sensor model and the true parameter values
(``true.<parameter>``), plus the true values as a dict.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from redyn.errors import InputError
from redyn.hydraulics import SpoolDynamics
from redyn.identification.measurements import as_recorded
from redyn.identification.parameters import DEFAULT_KINDS
from redyn.identification.seeds import check_seed
from redyn.identification.sensors import (
    RIG_POSITION_NOISE,
    RIG_PRESSURE_NOISE,
    RIG_QUANTIZATION,
)
from redyn.io.load import as_model
from redyn.io.measurement import Measurement
from redyn.mechanics.model import Model
from redyn.plant.simulate import MAX_SAMPLES, simulate, valve_inputs
from redyn.plant.system import SystemOptions, nominal_parameters

#: Per cylinder, the parameters the paper identifies (V01, V02, C_t, F_c, β).
PERTURBED = DEFAULT_KINDS

#: The rig's valve spool: 8 Hz natural frequency, damping 0.7 (a PVG32-class valve).
DEFAULT_SPOOL = SpoolDynamics(natural_frequency=2 * math.pi * 8.0, damping=0.7)

#: The rig's truth is integrated this tightly (rtol = atol), a hundred times tighter than
#: the model's runs (DEFAULT_RTOL) that identification and validation compare with it: what
#: they miss is then the model's and the sensors' error, not the integrator's.
RIG_RTOL = 1e-8


def perturbed_parameters(model: Model, seed: int = 1, perturbation: float = 0.3,
                         names: Sequence[str] | None = None) -> dict[str, float]:
    """The rig's true values of ``names`` (default: V01, V02, C_t, F_c, β of every
    cylinder): each nominal value times a seeded factor uniform in
    [1 − perturbation, 1 + perturbation]; same seed, same values."""
    if not (isinstance(perturbation, (int, float)) and 0 <= perturbation < 1):
        raise InputError(f"the perturbation must lie in [0, 1), got {perturbation!r}")
    nominal = nominal_parameters(model)
    if names is None:
        names = [f"{a}.{k}" for a in model.actuator_names for k in PERTURBED
                 if f"{a}.{k}" in nominal]       # (viscous friction: no F_c)
    unknown = [n for n in names if n not in nominal]
    if unknown:
        raise InputError(f"unknown parameter '{unknown[0]}' (known: {', '.join(nominal)})")
    rng = np.random.default_rng(check_seed(seed))
    factors = rng.uniform(1 - perturbation, 1 + perturbation, len(names))
    return {n: float(nominal[n] * f) for n, f in zip(names, factors)}


def _payload(model: Model, mass, com) -> dict[str, float]:
    """{payload.mass, payload.com_x, payload.com_y (, payload.com_z: a slewing machine's
    lateral offset)} of the rig's payload (checked)."""
    if model.mechanism.payload is None:
        raise InputError(f"model '{model.name}' declares no [payload]: say which body "
                         "carries it (docs/model-format.md)")
    out = {}
    if mass is not None:
        if isinstance(mass, bool) or not (isinstance(mass, (int, float)) and math.isfinite(mass)
                                          and mass >= 0):
            raise InputError(f"the payload must be a mass ≥ 0 kg, got {mass!r}")
        out["payload.mass"] = float(mass)
    if com is not None:
        sizes = (2,) if model.mechanism.slew is None else (2, 3)     # [x, y(, z)]
        try:
            c = np.asarray(com, float)
        except (TypeError, ValueError):
            c = np.full(0, np.nan)                   # refused below, naming what was given
        if c.ndim != 1 or c.shape[0] not in sizes or not np.all(np.isfinite(c)):
            raise InputError(f"the payload's com must be {' or '.join(map(str, sizes))} finite "
                             f"numbers (m), got {com!r}")
        out.update({f"payload.com_{k}": float(v) for k, v in zip("xyz", c)})
    return out


def synthesize(model: Model | str = "forging_manipulator", seed: int = 1,
               perturbation: float = 0.3, spool: SpoolDynamics | None = DEFAULT_SPOOL,
               position_noise: float = RIG_POSITION_NOISE,
               quantization: float = RIG_QUANTIZATION,
               pressure_noise: float | None = RIG_PRESSURE_NOISE,
               sample_period: float | None = None, duration: float | None = None, *,
               inputs: Mapping[str, object] | None = None,
               parameters: Mapping[str, float] | None = None,
               include_velocity: bool = False, rtol: float = RIG_RTOL,
               payload: float | None = None, payload_com=None,
               initial_rod_pressure: float | None = None,
               ) -> tuple[Measurement, dict[str, float]]:
    """A synthetic measured run of ``model`` (a Model, built-in name or file) and the
    rig's true parameter values.

    seed: drives the parameter perturbation and the sensor noise. perturbation: relative
    half-width of the random factors (0.3: ±30 %). spool: the rig's spool dynamics
    (one for every valve, replacing the file's; None: the model file's valves, ideal
    unless its ``[valve]`` tables give spool dynamics). position_noise (m, standard deviation),
    quantization (m, step; 0 for none), pressure_noise (Pa; None: no pressure columns).
    sample_period (s) and duration (s) default to the model's experiment (0.057 s, 12 s
    for the forging manipulator); samples are at k·sample_period. inputs: valve inputs as
    for :func:`~redyn.plant.simulate.simulate` (default: the experiment's). parameters: the
    true values to use instead of the random ones (others stay nominal).
    include_velocity: also record the true (noise-free) cylinder velocities as v_
    columns, for testing velocity estimators. payload: the mass (kg) the machine carries
    (its ``[payload]``; recorded as true.payload.mass), payload_com: its place (x, y) m
    in the carrying body's frame (x, y, z on a slewing machine, z lateral) (default the file's). initial_rod_pressure (Pa): the
    rod pressures of the rest it starts from (default the experiment's; a payload may
    need more to be held). rtol: of the rig's integration (rtol =
    atol). The run starts at rest in the experiment's initial configuration. The rig
    applies each input as its record holds it (``measurements.as_recorded``: an input
    that jumps between samples, linear between them, as identify reads it). The sensor
    defaults are the rig's (``sensors.RIG_*``).

    Returns (measurement, true values {name: value} of every parameter that differs
    from the model file).
    """
    model = as_model(model)
    exp = model.mechanism.experiment
    if exp is None and (sample_period is None or duration is None or inputs is None):
        raise InputError(f"model '{model.name}' has no [experiment]: give inputs, "
                         "duration and sample_period")
    sample_period = exp.sample_period if sample_period is None else sample_period
    duration = exp.duration if duration is None else duration
    for label, v in (("sample period", sample_period), ("duration", duration)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"the {label} must be a positive number of seconds, got {v!r}")
    for label, v in (("position noise", position_noise), ("quantization", quantization),
                     ("pressure noise", 0.0 if pressure_noise is None else pressure_noise)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise InputError(f"the {label} must be a non-negative number, got {v!r}")
    check_seed(seed)
    if duration / sample_period > MAX_SAMPLES:
        raise InputError(f"a duration of {duration:g} s sampled every {sample_period:g} s "
                         f"is {duration / sample_period:.3g} samples (--duration, "
                         f"--sample-period), more than {MAX_SAMPLES:.0e}")
    n = int(math.floor(duration / sample_period + 1e-9))
    if n < 10:
        raise InputError(f"a duration of {duration:g} s holds only {n + 1} samples of "
                         f"{sample_period:g} s; at least 11 are needed")

    true = (perturbed_parameters(model, seed, perturbation) if parameters is None
            else dict(parameters))
    if payload is not None or payload_com is not None:
        true.update(_payload(model, payload, payload_com))
    t = np.linspace(0.0, n * sample_period, n + 1)
    # The rig applies what its record will say it applied (identify and validate read u
    # linear between the samples): a step between two samples becomes their ramp.
    given = valve_inputs(model, inputs)
    signals = [as_recorded(s, t, f"input '{a}'") for a, s in zip(model.actuator_names, given)]
    result = simulate(model, dict(zip(model.actuator_names, signals)), n * sample_period,
                      rtol=rtol, atol=rtol, output_period=sample_period, parameters=true,
                      options=SystemOptions(spool=spool),
                      initial_rod_pressure=initial_rod_pressure)
    if len(result.t) != len(t) or np.max(np.abs(result.t - t)) > 1e-9:
        raise InputError("internal error: the simulation grid differs from the samples")

    # The sensors: noise from one generator after the parameters' (independent streams).
    rng = np.random.default_rng([int(seed), 2])
    d = result.d + rng.normal(0.0, 1.0, result.d.shape) * position_noise
    if quantization > 0:
        d = np.round(d / quantization) * quantization
    p_cap = p_rod = None
    if pressure_noise is not None:
        p_cap = result.p_cap + rng.normal(0.0, 1.0, result.p_cap.shape) * pressure_noise
        p_rod = result.p_rod + rng.normal(0.0, 1.0, result.p_rod.shape) * pressure_noise
    u = np.column_stack([s.evaluate(t) for s in signals])

    # spool None: the file's valves, ideal unless a [valve] table gives spool dynamics
    own = ("the model file's" if any(
        a.hydraulics is not None and a.hydraulics.spool_order
        for a in model.mechanism.actuators.values()) else "none")
    metadata = {
        "source": "synthetic",
        "generator": "redyn.identification.synth",
        "model": model.name,
        "model_file": str(model.mechanism.source),
        "seed": str(seed),
        "perturbation": repr(float(perturbation)),
        "spool_natural_frequency": own if spool is None else repr(spool.natural_frequency),
        "spool_damping": own if spool is None else repr(spool.damping),
        "sample_period": repr(float(sample_period)),
        "position_noise": repr(float(position_noise)),
        "quantization": repr(float(quantization)),
    }
    if pressure_noise is not None:
        metadata["pressure_noise"] = repr(float(pressure_noise))
    for a, s, applied in zip(model.actuator_names, given, signals):
        metadata[f"input.{a}"] = (s.describe() + ("" if applied is s else
                                  " (applied as recorded: linear between the samples)")
                                  ).replace("\n", " ")
    for k, v in true.items():
        metadata[f"true.{k}"] = repr(float(v))
    m = Measurement(t=t, actuators=tuple(model.actuator_names), u=u, d=d, p_cap=p_cap,
                    p_rod=p_rod, v=result.ddot.copy() if include_velocity else None,
                    metadata=metadata)
    return m, true
