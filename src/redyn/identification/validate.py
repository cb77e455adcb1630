"""Validating the model against a measured run (paper section V.C, Fig. 8).

The model is simulated with the measured valve inputs from rest at the (smoothed)
measured initial position; the measured positions are turned into velocities by the
causal Kalman filter (the paper's observer, which lags), the RTS smoother (no lag) and
central differences, with the white-jerk density tuned by maximum likelihood. Per
cylinder, over a window that leaves out the start-up transient and the record's end:

* maximum error as a percentage of the range of the measured signal (the paper
  reports 12 %), RMS error and normalized RMS (% of the range);
* the lag between model and measurement from their cross-correlation (s; positive:
  the measurement lags the model), evaluated at continuous lags on a fine model grid.

Signals: positions (the model's output y = d, eq. 33) against the measured ones; the
model's velocity against the RTS estimate, the Kalman estimate (as the paper did) and,
when the file has them, measured velocities; and, like against like, the model's
positions sampled and smoothed exactly as the measurement's ("velocity_smoothed"),
which separates the model's error from the estimator's: ringing of the hydraulics
above the sensor's Nyquist frequency (8.8 Hz at 57 ms) is in the model's velocity but
in no estimate from the samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from redyn.errors import InputError, refuse_existing
from redyn.identification.estimate import (
    VelocityEstimate,
    finite_difference_velocity,
    kalman_filter,
    likelihood_of_densities,
    rts_smoother,
)
from redyn.identification.lag import best_lag
from redyn.identification.measurements import (
    as_measurement,
    columns,
    measured_inputs,
    metadata_float,
    robust_noise,
)
from redyn.identification.sensors import FILTER_QUANTIZATION, MIN_POSITION_NOISE
from redyn.io.files import atomic_write
from redyn.io.load import as_model
from redyn.io.measurement import Measurement
from redyn.mechanics.model import Model
from redyn.plant.simulate import DEFAULT_RTOL, SimulationResult, Simulator, simulate
from redyn.plant.system import HydraulicSystem, SystemOptions

#: The paper's maximum model error (section V.C), % of the measured range.
PAPER_MAX_ERROR_PERCENT = 12.0
DRAWN_POINTS = 2000   # samples drawn per series: 2.6 a pixel of a 5.8-inch axis at 130 dpi
#: The model's output grid: ``oversample`` times finer than the samples, but at most this
#: many points (a record this dense is its own fine grid).
FINE_POINTS = 250_000


@dataclass(frozen=True)
class SignalMetrics:
    """Model minus reference for one signal of one cylinder.

    signal "position" (m; rad for a swing drive), "velocity" (m/s, the model's) or
    "velocity_smoothed" (the model's sampled positions through the same RTS smoother as
    the measurement's); reference "measured", "rts_smoother", "kalman_filter" or
    "measured_velocity". max_error, rms in the signal's unit;
    max_error_percent, nrms_percent: % of the reference's range (max - min), NaN when the
    reference does not move in the window (range 0); lag (s):
    the shift of the model that best matches the reference (positive: the reference
    lags); correlation: their normalized cross-correlation at that lag.
    """

    actuator: str
    signal: str
    reference: str
    unit: str
    max_error: float
    max_error_percent: float
    rms: float
    nrms_percent: float
    range: float
    lag: float
    correlation: float


@dataclass(frozen=True, eq=False)
class ValidationResult:
    """Model against measurement at the sample times t (N,), columns by ``actuators``.

    d_measured, d_model (N, m) m; v_model (N, m) m/s; kalman, rts: VelocityEstimate of
    the measured positions; rts_model: the RTS estimate from the model's positions at
    the sample times; finite_difference (N, m) m/s; v_measured (N, m) or None;
    simulation: the model run on its fine grid; metrics: one SignalMetrics per cylinder,
    signal and reference, over window = (start, end) s from the first sample;
    max_position_error_percent (the model output y = d of eq. 33 against the measured
    positions), max_velocity_error_percent (model and measurement through the same
    sampling and RTS smoother: like against like) and max_error_percent, the larger:
    the figures to hold against the paper's 12 % (signals whose reference does not move
    are left out of these maxima). max_raw_velocity_error_percent: the
    model's own velocity against the RTS estimate (includes ringing above the sensor's
    Nyquist frequency, which no estimate from 57 ms samples can show).
    noise: the sensor model used by the estimators (and their tuned jerk densities).
    """

    t: np.ndarray
    actuators: tuple[str, ...]
    d_measured: np.ndarray
    d_model: np.ndarray
    v_model: np.ndarray
    kalman: VelocityEstimate
    rts: VelocityEstimate
    rts_model: VelocityEstimate
    finite_difference: np.ndarray
    v_measured: np.ndarray | None
    p_cap_measured: np.ndarray | None
    p_rod_measured: np.ndarray | None
    p_cap_model: np.ndarray
    p_rod_model: np.ndarray
    simulation: SimulationResult
    metrics: tuple[SignalMetrics, ...]
    max_error_percent: float
    max_position_error_percent: float
    max_velocity_error_percent: float
    max_raw_velocity_error_percent: float
    window: tuple[float, float]
    noise: Mapping[str, float]
    parameters: Mapping[str, float] = field(default_factory=dict)
    model_name: str = ""
    measurement_source: str = ""

    def metric(self, actuator: str, signal: str, reference: str | None = None) -> SignalMetrics:
        """The metrics of one cylinder and signal (reference: "measured" for positions,
        "rts_smoother" for velocities by default)."""
        reference = reference or ("measured" if signal == "position" else "rts_smoother")
        for m in self.metrics:
            if (m.actuator, m.signal, m.reference) == (actuator, signal, reference):
                return m
        raise KeyError(f"no metric for {actuator} {signal} against {reference}")

    def to_csv(self, path, overwrite: bool = False) -> Path:
        """The metrics table, one row per cylinder, signal and reference."""
        path = Path(path)
        cols = list(SignalMetrics.__dataclass_fields__)
        lines = [",".join(cols)]
        for m in self.metrics:
            lines.append(",".join(v if isinstance(v, str) else repr(float(v))
                                  for v in (getattr(m, c) for c in cols)))
        with atomic_write(path, overwrite) as fh:
            fh.write(f"# redyn validation of {self.model_name} against "
                     f"{self.measurement_source or 'a measurement'}\n")
            fh.write("\n".join(lines) + "\n")
        return path

    def series_to_csv(self, path, overwrite: bool = False) -> Path:
        """The compared time series at the sample times, SI units in the header."""
        path = Path(path)
        names, cols = ["t [s]"], [self.t]
        units = {m.actuator: m.unit for m in self.metrics if m.signal == "position"}
        for j, a in enumerate(self.actuators):
            u = units.get(a, "m")                     # "rad" for a swing drive
            for key, unit, arr in (("d_measured", u, self.d_measured),
                                   ("d_model", u, self.d_model),
                                   ("v_model", f"{u}/s", self.v_model),
                                   ("v_kalman", f"{u}/s", self.kalman.velocity),
                                   ("v_rts", f"{u}/s", self.rts.velocity),
                                   ("v_difference", f"{u}/s", self.finite_difference)):
                names.append(f"{key}_{a} [{unit}]")
                cols.append(arr[:, j])
        table = np.column_stack(cols)
        row = ", ".join(["%.10g"] * table.shape[1]) + "\n"
        with atomic_write(path, overwrite) as fh:
            fh.write(", ".join(names) + "\n")
            for i in range(0, len(table), 10_000):   # numpy.savetxt's text, 1.6x faster
                chunk = table[i:i + 10_000]
                fh.write((row * len(chunk)) % tuple(chunk.ravel().tolist()))
        return path

    def summary(self) -> str:
        """A few lines for the terminal."""
        out = [f"validation of {self.model_name} against "
               f"{self.measurement_source or 'the measurement'} over t = "
               f"{self.window[0]:g}..{self.window[1]:g} s: maximum error "
               f"{self.max_position_error_percent:.1f} % (positions), "
               f"{self.max_velocity_error_percent:.1f} % (velocities through the smoother; "
               f"raw model velocity {self.max_raw_velocity_error_percent:.1f} %) of the "
               f"measured range (paper: {PAPER_MAX_ERROR_PERCENT:g} %)"]
        for m in self.metrics:
            scale, unit = 1e3, f"m{m.unit}"           # mm, mm/s; mrad, mrad/s
            out.append(f"  {m.actuator:12s} {m.signal:17s} vs {m.reference:17s} max "
                       f"{m.max_error * scale:7.3f} {unit:4s} ({m.max_error_percent:5.1f} %), "
                       f"RMS {m.rms * scale:7.3f} ({m.nrms_percent:5.2f} %), lag "
                       f"{m.lag * 1e3:+6.1f} ms")
        return "\n".join(out)


def _sensor(measurement: Measurement, d: np.ndarray,
            noise: Mapping[str, float] | None) -> dict[str, float | np.ndarray]:
    """Position noise (per channel, m) and quantization (m) for the estimators; a noise of
    0 in the metadata counts as unknown (the estimators need a positive one)."""
    meta = measurement.metadata
    if noise is not None and noise.get("position") is not None:
        return {"position_noise": float(noise["position"]),
                "quantization": float(noise.get("quantization", 0.0))}
    if metadata_float(meta, "position_noise"):
        return {"position_noise": metadata_float(meta, "position_noise"),
                "quantization": metadata_float(meta, "quantization") or 0.0}
    return {"position_noise": np.maximum(robust_noise(d), MIN_POSITION_NOISE),
            "quantization": 0.0}


def tune_jerk_psd(t, y, position_noise, quantization: float = FILTER_QUANTIZATION,
                  grid=np.logspace(-10, -1, 37)) -> np.ndarray:
    """Maximum-likelihood white-jerk density (m²/s⁵) of each column of y (N, k): the
    value on ``grid`` that maximizes the likelihood of the Kalman filter's innovations
    (``estimate.likelihood_of_densities``), found per column by a golden-section
    search along the grid (some 9 of its 37 values): the full grid's maximum whenever
    the likelihood has one maximum along the grid."""
    Y = np.asarray(y, float).reshape(len(t), -1)
    grid = np.asarray(grid, float)
    f = likelihood_of_densities(t, Y, position_noise, quantization)
    best = []
    for j in range(Y.shape[1]):
        seen: dict[int, float] = {}

        def ll(i, j=j, seen=seen):
            if i not in seen:
                seen[i] = float(f(grid[i], j)[0, 0])
            return seen[i]

        lo, hi = 0, len(grid) - 1
        while hi - lo > 3:            # the maximum stays in [lo, hi]
            a = lo + round(0.382 * (hi - lo))
            b = max(a + 1, hi - round(0.382 * (hi - lo)))
            if ll(a) < ll(b):
                lo = a + 1
            else:
                hi = b - 1
        best.append(grid[max(range(lo, hi + 1), key=ll)])
    return np.array(best)


def _metrics(actuator, signal, reference, unit, t, ref, model_at_t, t_fine, model_fine,
             max_lag) -> SignalMetrics:
    e = model_at_t - ref
    rng = float(np.max(ref) - np.min(ref))
    rng_safe = rng if rng > 0 else math.nan
    max_err = float(np.max(np.abs(e)))
    rms = float(np.sqrt(np.mean(e**2)))
    lag, corr = best_lag(t, ref, t_fine, model_fine, max_lag)
    return SignalMetrics(actuator, signal, reference, unit, max_err,
                         100 * max_err / rng_safe, rms, 100 * rms / rng_safe, rng, lag, corr)


def _worst(metrics) -> float:
    """The largest max_error_percent; NaN ones (a reference that does not move) are left
    out, and the result is NaN only when every one is."""
    defined = [m.max_error_percent for m in metrics if not math.isnan(m.max_error_percent)]
    return max(defined) if defined else math.nan


def validate(model: Model | str, measurement: Measurement | str | Path,
             parameters: Mapping[str, float] | None = None, *,
             noise: Mapping[str, float] | None = None, rtol: float = DEFAULT_RTOL,
             options: SystemOptions | None = None, oversample: int = 5,
             max_lag: float = 0.5, jerk_psd: float | None = None, settle: float = 1.0,
             tail: float = 0.5, initial_rod_pressure: float | None = None) -> ValidationResult:
    """Compare ``model`` (a Model, built-in name or file; ``parameters`` overrides by name)
    with a measured run (a Measurement or a measurement file).

    The model runs with the measured inputs (linear in the samples) from rest at the
    RTS-smoothed first positions, with the measured first rod pressures (else
    ``initial_rod_pressure``, else the model's experiment), on a grid ``oversample``
    times finer than the samples (at most FINE_POINTS points: a dense record is its own
    fine grid). noise: {"position": m, "quantization": m} for the
    velocity estimators (default: the file's metadata, else estimated); jerk_psd: their
    white-jerk density (m²/s⁵; default: tuned per cylinder by maximum likelihood, see
    :func:`tune_jerk_psd`). settle (s): the start-up transient left out of the metrics
    (the model starts from rest with a valve step that the estimators, sampling every
    57 ms, cannot follow); tail (s): the end of the record left out (there the smoother
    has no later samples and lags like the filter). max_lag (s): the largest lag searched.
    rtol: of the model run (rtol = atol, as ``simulate``'s).
    """
    model = as_model(model)
    measurement = as_measurement(measurement, model)
    t_abs = np.asarray(measurement.t, float)
    t = t_abs - t_abs[0]
    d, p_cap, p_rod, v_meas = (columns(measurement, model, k)
                               for k in ("d", "p_cap", "p_rod", "v"))
    if not (0 <= settle and 0 <= tail and settle + tail < t[-1] / 2):
        raise InputError(f"settle and tail must be non-negative with settle + tail below "
                         f"{t[-1] / 2:g} s (half the record), got {settle!r} and {tail!r}")

    sensor = _sensor(measurement, d, noise)
    if jerk_psd is None:
        jerk_psd = tune_jerk_psd(t, d, sensor["position_noise"], sensor["quantization"])
    jerk_psd = np.broadcast_to(np.asarray(jerk_psd, float), (model.n_act,)).copy()
    kw = dict(position_noise=sensor["position_noise"], quantization=sensor["quantization"],
              jerk_psd=jerk_psd)
    kf, rts = kalman_filter(t, d, **kw), rts_smoother(t, d, **kw)
    fd = finite_difference_velocity(t, d)

    # The model run.
    system = HydraulicSystem(model, options=options)
    sim = Simulator(system, measured_inputs(measurement, model, t), rtol, rtol)
    pvec = system.parameter_vector(parameters)
    exp = model.mechanism.experiment
    if p_rod is not None:
        pr0 = p_rod[0]
    elif initial_rod_pressure is not None:
        pr0 = np.full(model.n_act, float(initial_rod_pressure))
    elif exp is not None:
        pr0 = np.full(model.n_act, exp.initial_rod_pressure)
    else:
        raise InputError("give initial_rod_pressure: the measurement has no pressures and "
                         "the model no experiment")
    if model.fully_actuated:
        q0, _ = model.from_actuator(rts.position[0], np.zeros(model.n_act))
    elif exp is not None:
        q0 = exp.initial_q
    else:
        raise InputError(f"model '{model.name}' cannot start from measured positions "
                         "(not fully actuated) and has no experiment")
    z0 = system.equilibrium(q0, pr0, pvec)
    duration = float(t[-1])
    fine_factor = max(1, min(oversample, FINE_POINTS // (len(t) - 1)))
    step = duration / (fine_factor * (len(t) - 1))
    run = simulate(model, duration=duration, rtol=rtol, atol=rtol, output_period=step,
                   z0=z0, parameters=parameters, simulator=sim)
    at = lambda arr: np.column_stack([np.interp(t, run.t, arr[:, j])
                                      for j in range(arr.shape[1])])
    d_model, v_model = at(run.d), at(run.ddot)

    t_end = t[-1] - tail
    w = (t >= settle - 1e-12) & (t <= t_end + 1e-12)
    fine = (run.t >= settle - 1e-12) & (run.t <= t_end + 1e-12)
    # The model seen through the same sensor sampling and smoother as the measurement:
    # separates the model's error from the estimator's (aliasing of fast ringing).
    rts_model = rts_smoother(t, d_model, **kw)
    metrics = []
    cylinders = model.mechanism.cylinders
    for j, a in enumerate(model.actuator_names):
        u = "m" if a in cylinders else "rad"          # a swing drive's d: the slew angle
        metrics.append(_metrics(a, "position", "measured", u, t[w], d[w, j], d_model[w, j],
                                run.t[fine], run.d[fine, j], max_lag))
        for ref_name, ref in (("rts_smoother", rts.velocity), ("kalman_filter", kf.velocity),
                              ("measured_velocity", v_meas)):
            if ref is None:
                continue
            metrics.append(_metrics(a, "velocity", ref_name, f"{u}/s", t[w], ref[w, j],
                                    v_model[w, j], run.t[fine], run.ddot[fine, j], max_lag))
        metrics.append(_metrics(a, "velocity_smoothed", "rts_smoother", f"{u}/s", t[w],
                                rts.velocity[w, j], rts_model.velocity[w, j], t[w],
                                rts_model.velocity[w, j], max_lag))
        # With measured (or the rig's true) velocities: how good are the estimators?
        if v_meas is not None:
            for name, est in (("rts_smoother", rts.velocity), ("kalman_filter", kf.velocity),
                              ("central_differences", fd)):
                metrics.append(_metrics(a, f"estimate_{name}", "measured_velocity", f"{u}/s",
                                        t[w], v_meas[w, j], est[w, j], t[w], est[w, j],
                                        max_lag))
    worst_d = _worst(m for m in metrics if m.signal == "position")
    worst_v = _worst(m for m in metrics if m.signal == "velocity_smoothed")
    worst_raw = _worst(m for m in metrics
                       if m.signal == "velocity" and m.reference == "rts_smoother")
    pn = sensor["position_noise"]
    noise_out = {f"d_{a}": float(np.broadcast_to(pn, (model.n_act,))[j])
                 for j, a in enumerate(model.actuator_names)}
    noise_out["quantization"] = float(sensor["quantization"])
    noise_out.update({f"jerk_psd_{a}": float(jerk_psd[j])
                      for j, a in enumerate(model.actuator_names)})
    return ValidationResult(
        t=t_abs, actuators=tuple(model.actuator_names), d_measured=d, d_model=d_model,
        v_model=v_model, kalman=kf, rts=rts, rts_model=rts_model, finite_difference=fd, v_measured=v_meas,
        p_cap_measured=p_cap, p_rod_measured=p_rod, p_cap_model=at(run.p_cap),
        p_rod_model=at(run.p_rod), simulation=run, metrics=tuple(metrics),
        max_error_percent=float(max(worst_d, worst_v)),
        max_position_error_percent=float(worst_d), max_velocity_error_percent=float(worst_v),
        max_raw_velocity_error_percent=float(worst_raw),
        window=(float(settle), float(t_end)), noise=noise_out, parameters=dict(parameters or {}),
        model_name=model.name, measurement_source=str(measurement.source or ""))


def validation_figure(result: ValidationResult, title: str = ""):
    """Positions and velocities of every cylinder, model against measurement, with the
    Kalman and RTS velocity estimates (as the paper's Fig. 8), and the position error."""
    import matplotlib.pyplot as plt

    names = result.actuators
    rows = 3 + (result.p_cap_measured is not None)
    fig, axes = plt.subplots(rows, len(names), figsize=(5.8 * len(names), 2.8 * rows),
                             sharex=True, squeeze=False)
    t = result.t - result.t[0]
    sim = result.simulation
    # Drawn at most ~DRAWN_POINTS samples a series (a 1 kHz record has 200 000); the
    # metrics are computed on every sample.
    k, ks = max(1, len(t) // DRAWN_POINTS), max(1, len(sim.t) // DRAWN_POINTS)
    for j, a in enumerate(names):
        ax = axes[:, j]
        pos = result.metric(a, "position")
        vel = result.metric(a, "velocity")
        vel_s = result.metric(a, "velocity_smoothed")
        # Markers rasterized: in the SVG, one image instead of an element per marker.
        ax[0].plot(t[::k], result.d_measured[::k, j], ".", ms=2.5, color="0.45", label="measured",
                   rasterized=True)
        ax[0].plot(sim.t[::ks], sim.d[::ks, j], color="C0", lw=1.2, label="model")
        ax[0].set_ylabel(f"d_{a} [m]")
        ax[0].set_title(f"cylinder '{a}': position (max error {pos.max_error_percent:.1f} %)",
                        fontsize=10)
        ax[1].plot(t[::k], result.finite_difference[::k, j] * 1e3, color="0.8", lw=0.6,
                   label="central differences")
        ax[1].plot(t[::k], result.kalman.velocity[::k, j] * 1e3, color="C2", lw=1.0,
                   label="Kalman filter")
        ax[1].plot(t[::k], result.rts.velocity[::k, j] * 1e3, color="C3", lw=1.0, label="RTS smoother")
        if result.v_measured is not None:
            ax[1].plot(t[::k], result.v_measured[::k, j] * 1e3, color="k", lw=0.6, ls=":",
                       label="measured")
        ax[1].plot(sim.t[::ks], sim.ddot[::ks, j] * 1e3, color="C0", lw=0.8, label="model")
        ax[1].plot(t[::k], result.rts_model.velocity[::k, j] * 1e3, color="C0", lw=1.4, ls="--",
                   label="model, through the smoother")
        lo, hi = np.percentile(result.rts.velocity[:, j] * 1e3, [0, 100])
        pad = 0.5 * (hi - lo) + 1.0
        ax[1].set_ylim(lo - pad, hi + pad)
        ax[1].set_ylabel("velocity [mm/s]")
        ax[1].set_title(f"velocity (max error {vel_s.max_error_percent:.1f} % smoothed, "
                        f"{vel.max_error_percent:.1f} % raw; lag {vel.lag * 1e3:+.0f} ms)",
                        fontsize=10)
        ax[2].plot(t[::k], (result.d_model[::k, j] - result.d_measured[::k, j]) * 1e3, color="C0", lw=0.8)
        ax[2].axhline(0, color="0.5", lw=0.5)
        ax[2].set_ylabel("model - measured [mm]")
        if rows == 4:
            ax[3].plot(t[::k], result.p_cap_measured[::k, j] / 1e6, ".", ms=2, color="C1",
                       alpha=0.5, rasterized=True)
            ax[3].plot(t[::k], result.p_rod_measured[::k, j] / 1e6, ".", ms=2, color="C4",
                       alpha=0.5, rasterized=True)
            ax[3].plot(sim.t[::ks], sim.p_cap[::ks, j] / 1e6, color="C1", lw=1, label="cap P1")
            ax[3].plot(sim.t[::ks], sim.p_rod[::ks, j] / 1e6, color="C4", lw=1, label="rod P2")
            ax[3].set_ylabel("pressure [MPa]")
            ax[3].legend(loc="best", fontsize=7)
        for x in ax:
            x.axvspan(0, result.window[0], color="0.9", zorder=0)
            x.axvspan(result.window[1], t[-1], color="0.9", zorder=0)
        ax[-1].set_xlabel("t [s]  (shaded: outside the metrics window)")
        ax[0].legend(loc="best", fontsize=7)
        # The velocity axis is padded by half its range: room for the legend at the top
        # (and no search for the "best" place among thousands of points, at every draw).
        ax[1].legend(loc="upper right", fontsize=7, ncol=2)
        for x in ax:
            x.grid(True, alpha=0.3)
    fig.suptitle(title or f"{result.model_name}: model against measurement (max error "
                 f"{result.max_position_error_percent:.1f} % positions, "
                 f"{result.max_velocity_error_percent:.1f} % velocities; paper "
                 f"{PAPER_MAX_ERROR_PERCENT:g} %)", fontsize=11)
    fig.tight_layout()
    return fig


def output_paths(directory, stem: str = "validation") -> list[Path]:
    """The files :func:`write_outputs` writes: <stem>.csv, <stem>_series.csv, <stem>.png
    and <stem>.svg in ``directory``."""
    directory = Path(directory)
    return [directory / f"{stem}{end}" for end in (".csv", "_series.csv", ".png", ".svg")]


def write_outputs(result: ValidationResult, directory, overwrite: bool = False,
                  stem: str = "validation") -> list[Path]:
    """<stem>.csv (metrics), <stem>_series.csv, <stem>.png and .svg in ``directory``;
    nothing is replaced unless ``overwrite``."""
    from redyn.plots import save

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = output_paths(directory, stem)
    refuse_existing(paths, overwrite)
    result.to_csv(paths[0], overwrite)
    result.series_to_csv(paths[1], overwrite)
    save(validation_figure(result), directory / stem, overwrite=overwrite)
    return paths
