"""Residuals of a measured run and their exact Jacobian from forward sensitivities.
"""

from __future__ import annotations

import time
from typing import Mapping, Sequence

import numpy as np

from redyn.errors import InputError
from redyn.identification.blocks import MAX_FIT_SAMPLES, Blocks
from redyn.identification.joint_space import JointRest, length_channels
from redyn.identification.measurements import (
    as_measurement,
    columns,
    measured_inputs,
    noise_levels,
)
from redyn.identification.unknowns import Unknowns
from redyn.io.measurement import Measurement
from redyn.mechanics.inertial import is_inertial
from redyn.mechanics.model import Model
from redyn.plant.compile import Plant
from redyn.plant.simulate import DEFAULT_RTOL
from redyn.plant.simulator import MAX_STEPS
from redyn.plant.system import (
    HydraulicSystem,
    SystemOptions,
)

# Nuisance scales: initial position offset [m], initial rod pressure [Pa].
_POSITION_SCALE, _PRESSURE_SCALE = 1e-3, 1e5


class Problem:
    """Residuals and their exact Jacobian for one model and one measurement.

    The unknowns are normalized: x = [parameter / scale, nuisance / nuisance scale].
    One ``Simulator`` with the measured inputs supplies the scaled right-hand side
    g(t, x, p); the forward sensitivities S = ∂x/∂w obey S' = g_x S + g_p ∂p/∂w with
    S(0) = ∂x(0)/∂w. The state and S are integrated together by CVODES (every entry
    under its error control; the Newton matrix is the block-diagonal I - γ g_x, as in
    CVODES's own simultaneous corrector) from one compiled library, so a residual
    evaluation and its Jacobian cost one integration (~30 ms for 12 s).

    A record with more than ``max_fit_samples`` samples per channel is fitted on block
    means (:mod:`~redyn.identification.blocks`): the residuals are then the means of
    ``blocks.size`` consecutive samples against the model's means over them, each
    weighted by √(samples in it) / noise; ``blocks`` is None when every sample is a
    residual.
    """

    def __init__(self, model: Model, measurement: Measurement, names: Sequence[str],
                 noise: Mapping[str, float] | None = None, rtol: float = DEFAULT_RTOL,
                 options: SystemOptions | None = None, use_pressures: bool = True,
                 parameters: Mapping[str, float] | None = None,
                 max_fit_samples: int | None = MAX_FIT_SAMPLES):
        measurement = as_measurement(measurement, model)
        self.model, self.measurement = model, measurement
        # Underactuated machines run in joint space, their lengths an output d(q).
        self.joint = not model.fully_actuated
        self.system = system = HydraulicSystem(model, "joint" if self.joint else "actuator",
                                               options)
        self.p_base = system.parameter_vector(parameters)
        #: The fitted unknowns (unknowns.py): names ("base" expanded), index into p,
        #: start values (SI), scales; base: the BaseMap of "base" or None.
        self.unknowns = u = Unknowns(model, system, names, self.p_base)
        self.names, self.index, self.start, self.scales = u.names, u.index, u.start, u.scales
        self.base, self.base_prior, self._base_cols = u.base, u.prior, u.base_cols
        if self.joint and (self.base is not None or any(map(is_inertial, self.names))):
            raise InputError(f"model '{model.name}' is not fully actuated: fitting inertial "
                             f"parameters ({', '.join(filter(is_inertial, self.names)) or 'base'}"
                             ") needs the actuator-space rest state; fit the hydraulic ones")
        self.nominal = u.nominal(system.nominal)

        m, nz = model.n_act, system.n_z
        t = np.asarray(measurement.t, float)
        self.t = t - t[0]
        D = columns(measurement, model, "d")
        Pc, Pr = columns(measurement, model, "p_cap"), columns(measurement, model, "p_rod")
        self.use_pressures = use_pressures and Pc is not None
        self.noise, self.noise_source = noise_levels(measurement, model, noise)

        # Unknowns w: the parameters, then per cylinder the initial position offset and,
        # with pressures, the initial rod pressure.
        exp = model.mechanism.experiment
        pr0 = (Pr[0] if Pr is not None else
               np.asarray(exp.initial_pressures[1], float)
               if exp is not None and exp.initial_pressures is not None else
               np.full(m, exp.initial_rod_pressure if exp else 2e6))
        self.d0_measured, self.pr0_measured = D[0].copy(), np.asarray(pr0, float).copy()
        # A file whose experiment starts from given chamber pressures (not the static
        # balance) is fitted from the record's first cap pressures too.
        self.free_cap = bool(self.use_pressures and exp is not None
                             and exp.initial_pressures is not None)
        self.pc0_measured = Pc[0].copy() if self.free_cap else np.zeros(m)
        self.n_nuisance = m * (1 + self.use_pressures + self.free_cap)
        self.nuisance_names = [f"{a}.initial_position_offset" for a in model.actuator_names]
        if self.use_pressures:
            self.nuisance_names += [f"{a}.initial_rod_pressure" for a in model.actuator_names]
        if self.free_cap:
            self.nuisance_names += [f"{a}.initial_cap_pressure" for a in model.actuator_names]
        self.nuisance_scales = np.array([_POSITION_SCALE] * m
                                        + [_PRESSURE_SCALE] * m * (self.use_pressures
                                                                   + self.free_cap))
        nw = self.n

        start = time.perf_counter()
        plant = Plant(system)
        self.scale = plant.scale
        self._rest_state = JointRest(system) if self.joint else plant.rest_state
        ode = plant.ode(measured_inputs(measurement, model, self.t))
        B = u.sensitivity_matrix(ode.function.numel_in(2), nw)
        self._ode = ode
        if max_fit_samples is not None and not (isinstance(max_fit_samples, int)
                                                and max_fit_samples >= 10):
            raise InputError(f"max_fit_samples must be an integer of at least 10 or None, "
                             f"got {max_fit_samples!r}")
        self.blocks = Blocks.of(self.t, max_fit_samples)
        grid = self.t[1:] if self.blocks is None else self.blocks.t
        self._F = plant.sensitivities(ode, B, grid, rtol, MAX_STEPS)
        self.compile_seconds = time.perf_counter() - start
        self.nz = nz

        # Channels: positions, then pressures, each weighted by 1 / its noise.
        names_z = system.state_names()
        channels, measured = [], []
        self._cap_rows = [names_z.index(f"p_cap_{a}") for a in model.actuator_names]
        self._q_rows = ([names_z.index(c) for c in model.coordinate_names] if self.joint
                        else [])
        for j, a in enumerate(model.actuator_names):
            channels.append((f"d_{a}", -1 if self.joint else names_z.index(f"d_{a}")))
            measured.append(D[:, j])
        if self.use_pressures:
            for j, a in enumerate(model.actuator_names):
                channels.append((f"p_cap_{a}", names_z.index(f"p_cap_{a}")))
                measured.append(Pc[:, j])
                channels.append((f"p_rod_{a}", names_z.index(f"p_rod_{a}")))
                measured.append(Pr[:, j])
        self.channels = [c for c, _ in channels]
        self._rows = np.array([k for _, k in channels])
        self.weights = np.array([1.0 / self.noise[c] for c, _ in channels])
        self._measured = np.array(measured)                  # (channels, N), SI
        if self.blocks is not None:                          # (channels, B) and their weights
            self._measured = self.blocks.means(self._measured)
            self._block_weights = self.weights[:, None] * np.sqrt(self.blocks.counts)
        self.n_residuals = self._measured.size
        self.n_evaluations = 0
        self.failure = ""        # why the last failed integration failed
        self._last: tuple[bytes, np.ndarray, np.ndarray] | None = None
        self._buffer = None          # the integrator's FunctionBuffer, made on first use
        self._last_reduced: tuple[bytes, np.ndarray, np.ndarray] | None = None

    def _initial_state(self, nu: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scaled z0 (n_z,) at rest and ∂z0/∂[w, nu] (n_z, n): d0 = measured + offset,
        rod pressure measured (+ its nuisance), cap pressure from the static balance, which
        depends on the fitted parameters p (n_p,) through the masses."""
        m = self.model.n_act
        d0 = self.d0_measured + nu[:m] * _POSITION_SCALE
        pr = self.pr0_measured + (nu[m:2 * m] * _PRESSURE_SCALE if self.use_pressures else 0.0)
        z, dz_dd, dz_dpr, dz_dpar = (np.array(v) for v in self._rest_state(d0, pr, p))
        z = z.ravel()
        blocks = [dz_dpar @ self.unknowns.dp_dx(p), dz_dd * _POSITION_SCALE] + (
            [dz_dpr * _PRESSURE_SCALE] if self.use_pressures else [])
        if self.free_cap:              # the cap pressures as measured, not from the balance
            rows = self._cap_rows
            z[rows] = self.pc0_measured + nu[2 * m:] * _PRESSURE_SCALE
            for b in blocks:
                b[rows] = 0.0
            dz_dc = np.zeros((len(z), m))
            dz_dc[rows, np.arange(m)] = _PRESSURE_SCALE
            blocks.append(dz_dc)
        return z / self.scale, np.hstack(blocks) / self.scale[:, None]

    @property
    def n(self) -> int:
        return len(self.names) + self.n_nuisance

    def split(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(parameter values in SI, nuisance in SI) of a normalized x."""
        x = np.asarray(x, float)
        k = len(self.names)
        return x[:k] * self.scales, x[k:] * self.nuisance_scales

    def parameter_vector(self, x) -> np.ndarray:
        """The full parameter vector p of the system at normalized x."""
        return self.unknowns.parameter_vector(self.p_base, self.split(x)[0])

    def evaluate(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Normalized residuals (n_residuals,) and their Jacobian (n_residuals, n) at x;
        NaN where the integration fails (``failure`` says why). Residuals are ordered
        channel by channel."""
        x = np.asarray(x, float)
        key = x.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1], self._last[2]
        self.n_evaluations += 1
        k, nz, nw = len(self.names), self.nz, self.n
        try:
            p = self.parameter_vector(x)   # base parameters: a mass may turn negative
            z0, S0 = self._initial_state(x[k:], p)
            xa0 = np.concatenate([z0.ravel(), S0.ravel(order="F")])
            xf = self._integrate(xa0, self._ode.parameters(p, 0.0))
            if not np.all(np.isfinite(xf)):
                raise RuntimeError("non-finite state")
        except (RuntimeError, InputError) as exc:
            lines = str(exc).strip().splitlines()
            self.failure = lines[-1][:200] if lines else type(exc).__name__
            r = np.full(self.n_residuals, np.nan)
            J = np.full((self.n_residuals, self.n), np.nan)
            self._last = (key, r, J)
            return r, J
        if self.blocks is None:
            Y, JY = self._outputs(np.hstack([xa0[:, None], xf]))
            R = (Y - self._measured) * self.weights[:, None]
            Jc = JY * self.weights[None, :, None]              # (nw, channels, N)
        else:                                                  # at the block times
            b, W = self.blocks, self._block_weights
            Y, JY = self._outputs(xf)
            R = (b.model_means(Y) - self._measured) * W
            Jc = b.model_means(JY) * W[None]
        r = R.ravel()
        J = Jc.reshape(nw, -1).T
        self._last = (key, r, J)
        return r, J

    def _outputs(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Y (channels, N) SI, ∂Y/∂w (nw, channels, N)) from the augmented scaled state X
        (na, N): the channels' state rows, or in joint space the lengths d(q)."""
        nz, nw = self.nz, self.n
        rows, sc = self._rows, self.scale[self._rows]
        Sx = X[nz:].reshape(nw, nz, -1)                        # Sx[w, state, sample]
        if not self.joint:
            return X[rows] * sc[:, None], Sx[:, rows, :] * sc[None, :, None]
        Y = np.empty((len(rows), X.shape[1]))
        JY = np.empty((nw, len(rows), X.shape[1]))
        st = rows >= 0
        Y[st] = X[rows[st]] * sc[st, None]
        JY[:, st] = Sx[:, rows[st], :] * sc[None, st, None]
        q = self._q_rows
        Z = np.zeros((nz, X.shape[1]))
        Z[q] = X[q] * self.scale[q][:, None]
        D, JD = length_channels(self.model, Z, Sx * self.scale[None, :, None], q)
        m = len(self.model.actuator_names)
        Y[:m], JY[:, :m] = D, JD                               # the d channels come first
        return Y, JY

    def _integrate(self, xa0: np.ndarray, P) -> np.ndarray:
        """The augmented state (na, grid) from xa0 (na,) with the ode's parameters P,
        written by the integrator straight into a NumPy array (a CasADi DM of 200 000
        numbers takes some 30 ms to convert). The array is reused by the next call."""
        if self._buffer is None:
            F = self._F
            na, n_grid = F.size_out(F.index_out("xf"))
            self._io = (np.empty(na), np.empty(F.numel_in(F.index_in("p"))),
                        np.empty((n_grid, na)))        # C order: F's column-major (na, grid)
            buf, trigger = F.buffer()
            buf.set_arg(F.index_in("x0"), memoryview(self._io[0]))
            buf.set_arg(F.index_in("p"), memoryview(self._io[1]))
            buf.set_res(F.index_out("xf"), memoryview(self._io[2]))
            self._buffer = (buf, trigger)
        x0, p, out = self._io
        x0[:], p[:] = xa0, np.asarray(P, float).ravel()
        self._buffer[1]()
        return out.T

    def reduced(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(r̃ (n + 1,), J̃ (n + 1, n)) at x with J = Q R (thin QR): r̃ = [Qᵀr, ρ], J̃ = [R; 0],
        ρ² = |r|² − |Qᵀr|². Then |r̃| = |r|, J̃ᵀJ̃ = JᵀJ, J̃ᵀr̃ = Jᵀr and
        |r̃ + J̃ p| = |r + J p| for every step p: a least-squares solver takes the same steps
        on (r̃, J̃) as on (r, J) from n + 1 rows instead of n_residuals. NaN where
        :meth:`evaluate` is."""
        key = np.asarray(x, float).tobytes()
        if self._last_reduced is not None and self._last_reduced[0] == key:
            return self._last_reduced[1], self._last_reduced[2]
        r, J = self.evaluate(x)
        n = J.shape[1]
        if np.all(np.isfinite(r)) and np.all(np.isfinite(J)):
            R, qr_ = _thin_qr(J, r)
            # (np.sum, not the dot product: OpenBLAS would wake its threads for 10 000 terms)
            rho = np.sqrt(max(float(np.sum(r * r)) - float(np.sum(qr_ * qr_)), 0.0))
            R = np.vstack([R, np.zeros((n + 1 - len(R), n))])
            rr = np.concatenate([qr_, np.zeros(n - len(qr_)), [rho]])
        else:
            rr, R = np.full(n + 1, np.nan), np.full((n + 1, n), np.nan)
        self._last_reduced = (key, rr, R)
        return rr, R

    def residuals(self, x) -> np.ndarray:
        return self.evaluate(x)[0]

    def channel_rms(self, r: np.ndarray) -> dict[str, float]:
        """RMS of simulated minus measured per channel (SI) from normalized residuals (of
        the block means, with blocks: their noise is the samples' over √size)."""
        R = r.reshape(len(self.channels), -1)
        W = self.weights[:, None] if self.blocks is None else self._block_weights
        return {c: float(np.sqrt(np.mean((R[i] / W[i])**2)))
                for i, c in enumerate(self.channels)}


def _thin_qr(J: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (≤ n, n), Qᵀr) of the thin QR J = Q R of J (m, n), r (m,): QR of blocks of rows,
    then of their stacked R (a tall-skinny QR), each block small enough that BLAS stays on
    one thread (on a busy machine, threads waiting for each other make one QR of the whole
    12 000 x 14 Jacobian 10-30 times slower)."""
    rows = max(J.shape[1] + 1, 4096 // max(J.shape[1], 1))
    while len(r) > rows:
        parts = [np.linalg.qr(J[i:i + rows]) for i in range(0, len(r), rows)]
        r = np.concatenate([q.T @ r[i * rows:(i + 1) * rows] for i, (q, _) in enumerate(parts)])
        J = np.vstack([R for _, R in parts])
    q, R = np.linalg.qr(J)
    return R, q.T @ r

