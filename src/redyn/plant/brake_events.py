"""The swing brake's switches during a run: the events between the integrator's calls.

The brake's discrete state is b = ``<drive>.brake_locked`` of p (``brake.py``); a run with
a brake integrates with b fixed and checks at each output sample whether the brake
switches (``SwingBrake`` in ``hydraulics/swing_motor.py``, x_v the swing's spool, x_r its
release threshold, ψ̇ the slew speed, λ* the torque needed to hold, T_b the rated one):

* not engaged → engaged when |x_v| ≤ x_r and |ψ̇| ≤ ω_e or ψ̇ changed sign since the
  previous sample, if after the lock's impulse (``brake_impulse``: ψ̇ to zero) the torque
  needed to hold is at most ``ENGAGE_MARGIN`` T_b (a margin against slipping at once);
* engaged → released when |x_v| > x_r (the command left the threshold);
* engaged → slipping when |λ*| > T_b (then the sliding torque T_b tanh(ψ̇/ω_b) acts).

A switch found at a sample is located between it and the previous one by bisection to
``EVENT_TOLERANCE`` (each half integrated again from the bracket's start); the run goes
on from the switch with the new b. The brake's state per sample is coded by
``BRAKE_STATES``: engaged while b = 1, else released with |x_v| > x_r, else slipping.
Switches between two samples that undo each other before the next sample are not seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.errors import ExpressionError, InputError, SimulationError
from redyn.plant.simulator import StepFailure

BRAKE_STATES = ("released", "engaged", "slipping")
#: The width [s] to which a switch of the brake is located.
EVENT_TOLERANCE = 1e-7
#: The most output samples integrated in one call with a brake (a switch integrates the
#: rest of the call again).
PIECE = 100
#: The share of the rated torque T_b under which the brake engages (it slips above T_b).
ENGAGE_MARGIN = 0.995


def switched(system, parameters) -> bool:
    """Whether a run of ``system`` switches its brake: it has one and its state
    ``<drive>.brake_locked`` is not among the ``parameters`` given (given, the brake stays
    in that state for the whole run, as in the FMU, which does not switch it)."""
    if system.brake_drive is None:
        return False
    return f"{system.actuator_names[system.brake_drive]}.brake_locked" not in (parameters or {})


def speed_row(system) -> int:
    """The index in z of the slew speed ψ̇ of ``system``'s braked drive (the impulse sets it
    to zero)."""
    name = system.actuator_names[system.brake_drive]
    model = system.model
    return system.state_names().index(
        f"ddot_{name}" if system.coordinates == "actuator"
        else f"{model.coordinate_names[model.mechanism.slew.coordinate]}_dot")


@dataclass(frozen=True)
class BrakeEvent:
    """A switch of the swing brake at time t [s] to state ``state`` (BRAKE_STATES), and why."""

    t: float
    state: str
    why: str


class BrakeRun:
    """The brake's discrete state through one run of ``sim`` (a Simulator, or a Plant with
    the run's inputs given to ``signals``) with the parameter vector p: ``step``
    integrates like ``Simulator.step`` and switches the brake; ``locks`` (one bool per
    sample returned, and the initial one) and ``events`` record it."""

    def __init__(self, sim, p: np.ndarray):
        system = sim.system
        self.sim, self.i = sim, system.brake_drive
        self.scale = sim.scale
        self.outputs = sim.series if hasattr(sim, "series") else sim.outputs   # Plant, Simulator
        self._native = _signal_function(getattr(sim, "plant", sim))
        self.name = system.actuator_names[self.i]
        names = system.parameter_names
        at = lambda k: names.index(f"{self.name}.{k}")
        self.k_lock = at("brake_locked")
        self.holding, self.release = float(p[at("brake_torque")]), float(p[at("brake_release")])
        self.engage_speed = float(p[at("brake_engage_speed")])
        self.p = [p.copy(), p.copy()]
        self.p[0][self.k_lock], self.p[1][self.k_lock] = 0.0, 1.0
        self.locked = bool(p[self.k_lock])
        self.locks: list[bool] = []
        self.events: list[BrakeEvent] = []
        self.v_row = speed_row(system)

    # -- the brake's signals and its switching rule ------------------------------------
    def signals(self, t: np.ndarray, Xs: np.ndarray, locked: bool,
                U: np.ndarray | None = None) -> dict | None:
        """x_v, ψ̇, λ*, g (N,) and the impulse (N, n_z) at the scaled states Xs (N, n_z)
        with the inputs U (N, m) V (default: the Simulator's swing input at t, the others
        0: the accelerations, hence these, do not depend on the other valves' inputs), or
        None where they cannot be evaluated (the run's outcome then decides)."""
        t = np.atleast_1d(np.asarray(t, float))
        try:
            if U is None:        # (the signals depend on the swing's input alone)
                U = np.zeros((len(t), self.sim.system.n_act))
                U[:, self.i] = self.sim.inputs[self.i].evaluate(t)
            Z, U = np.atleast_2d(Xs) * self.scale, np.atleast_2d(U)
            if self._native is not None:
                P = np.broadcast_to(self.p[locked], (len(t), len(self.p[locked])))
                y = self._native.batch(t[:, None], Z, U, P)
                return {"x_v": y[:, 0], "speed": y[:, 1], "needed": y[:, 2],
                        "gain": y[:, 3], "impulse": y[:, 4:]}
            s = self.outputs(t, Z, U, self.p[locked])
        except (ExpressionError, InputError, SimulationError, ValueError, RuntimeError):
            return None
        i = self.i
        return {"x_v": s["x_v"][:, i], "speed": s["ddot"][:, i],
                "needed": np.ravel(s["brake_needed"]), "gain": np.ravel(s["brake_gain"]),
                "impulse": np.atleast_2d(s["brake_impulse"])}

    def switch(self, sig: dict, k: int, locked: bool, reference: float, t: float,
               xs: np.ndarray, u: np.ndarray | None = None) -> str | None:
        """Why the brake switches at sample k (time t, scaled state xs) of ``sig`` from
        ``locked`` (None: it does not); reference: ψ̇ at the previous sample (a sign
        change engages)."""
        x_v, w, need = sig["x_v"][k], sig["speed"][k], sig["needed"][k]
        inside = abs(x_v) <= self.release
        if locked:
            if not inside:
                return "released: the swing command left the release threshold"
            if abs(need) > self.holding:
                return (f"slipping: holding needs {abs(need) / 1e3:.5g} kN m, more than the "
                        f"rated {self.holding / 1e3:.5g} kN m")
            return None
        if inside and (abs(w) <= self.engage_speed or w * reference < 0):
            held = self.signals(t, self._impulse(xs, sig, k), True, u)
            if held is not None and abs(held["needed"][0]) <= ENGAGE_MARGIN * self.holding:
                return "engaged: the swing came to rest with the command inside the threshold"
        return None

    # -- integrating with switches -------------------------------------------------------
    def step(self, xs: np.ndarray, seg: np.ndarray, integrate) -> np.ndarray:
        """Scaled states at seg[1:] from xs at seg[0], switching the brake;
        integrate(x0s, p, t0, grid) is ``Simulator.step`` (grid from t0, 0 excluded)."""
        out: list = []
        t0, x0 = float(seg[0]), xs
        if not self.locks:                    # the run's start: engaged at rest
            self.locks.append(self.locked)
            sig = self.signals(t0, x0, self.locked)
            if sig is not None:
                why = self.switch(sig, 0, self.locked, sig["speed"][0], t0, x0)
                if why:
                    x0 = self.apply(t0, x0, sig, 0, why)
                    self.locks[0] = self.locked
        ts = np.asarray(seg[1:], float)
        try:
            while len(ts):
                piece = ts[:PIECE]
                X = np.atleast_2d(integrate(x0, self.p[self.locked], t0, piece - t0))
                hit, sig = self._first(t0, x0, piece, X)
                if hit is None:
                    out += list(X)
                    self.locks += [self.locked] * len(X)
                    t0, x0, ts = float(piece[-1]), X[-1], ts[len(piece):]
                    continue
                out += list(X[:hit])
                self.locks += [self.locked] * hit
                a, xa = (float(piece[hit - 1]), X[hit - 1]) if hit else (t0, x0)
                tau, xb, sig, why = self._locate(a, xa, float(piece[hit]), X[hit], integrate)
                xb = self.apply(tau, xb, sig, 0, why)
                if piece[hit] - tau <= EVENT_TOLERANCE * 1e-3:
                    out.append(xb)
                    self.locks.append(self.locked)
                    hit += 1
                t0, x0, ts = tau, xb, ts[hit:]
        except StepFailure as fail:
            done = np.reshape(out, (-1, len(xs)))
            self.locks += [self.locked] * len(fail.x)
            raise StepFailure(np.vstack([done, np.reshape(fail.x, (-1, len(xs)))]), fail.t,
                              fail.why) from None
        return np.reshape(out, (-1, len(xs)))

    def _first(self, t0, x0, piece, X):
        """(index of the first sample of X at which the brake switches, its signals) or
        (None, None)."""
        sig = self.signals(np.r_[t0, piece], np.vstack([x0, X]), self.locked)
        if sig is None:
            return None, None
        for k in range(1, len(piece) + 1):
            if self.switch(sig, k, self.locked, sig["speed"][k - 1], piece[k - 1], X[k - 1]):
                return k - 1, sig
        return None, None

    def _locate(self, a, xa, b, xb, integrate):
        """(τ, scaled state at τ, its signals, why): the switch between a (none) and b,
        by the Illinois variant of regula falsi on ``_margin`` with the switching rule
        deciding each side (a bisection where a step did not halve the bracket)."""
        sa = self.signals(a, xa, self.locked)
        ref = sa["speed"][0]
        direction = 1.0 if ref >= 0 else -1.0
        sig = self.signals(b, xb, self.locked)
        why = self.switch(sig, 0, self.locked, ref, b, xb)
        fa, fb = min(self._margin(sa, direction), -1e-12), max(self._margin(sig, direction), 1e-12)
        side, halve = 0, False
        while b - a > EVENT_TOLERANCE:
            width, mid = b - a, 0.5 * (a + b)
            trial = mid if halve or not np.isfinite(fa / (fa - fb)) else a + width * fa / (fa - fb)
            trial = min(max(trial, a + 0.1 * EVENT_TOLERANCE), b - 0.1 * EVENT_TOLERANCE)
            xm = np.atleast_2d(integrate(xa, self.p[self.locked], a, np.array([trial - a])))[-1]
            sm = self.signals(trial, xm, self.locked)
            wm = self.switch(sm, 0, self.locked, ref, trial, xm) if sm is not None else None
            fm = self._margin(sm, direction) if sm is not None else 0.0
            if wm:
                b, xb, sig, why, fb = trial, xm, sm, wm, max(fm, 1e-12)
                fa, side = (fa / 2 if side == 1 else fa), 1
            else:
                a, xa, fa = trial, xm, min(fm, -1e-12)
                fb, side = (fb / 2 if side == -1 else fb), -1
                ref = sm["speed"][0] if sm is not None else ref
            halve = b - a > 0.5 * width
        return b, xb, sig, why

    def _margin(self, sig: dict, direction: float) -> float:
        """The brake's distance to its switch at a point of a bracket (``_locate``): < 0
        before, ≥ 0 after, continuous where the signals are; direction: the sign of ψ̇ at
        the bracket's start (engaging, ψ̇ comes down to ω_e or through zero)."""
        x_v, w, need = abs(sig["x_v"][0]), sig["speed"][0], abs(sig["needed"][0])
        if self.locked:
            return max((x_v - self.release) / self.release,
                       (need - self.holding) / max(self.holding, 1.0))
        return min((self.release - x_v) / self.release,
                   (self.engage_speed - w * direction) / self.engage_speed)

    def apply(self, t: float, xs: np.ndarray, sig: dict, k: int, why: str) -> np.ndarray:
        """Switch the brake at t (the scaled state xs): engaging, the lock's impulse."""
        xs = self._impulse(xs, sig, k) if not self.locked else np.array(xs, float)
        self.locked = not self.locked
        state = why.split(":")[0]
        self.events.append(BrakeEvent(float(t), state, why))
        return xs

    def _impulse(self, xs: np.ndarray, sig: dict, k: int) -> np.ndarray:
        """The scaled state after the lock's impulse: ψ̇ to zero, as momentum requires."""
        z = np.array(xs, float) * self.scale
        z = z - sig["speed"][k] / sig["gain"][k] * sig["impulse"][k]
        z[self.v_row] = 0.0
        return z / self.scale

    def states(self, x_v: np.ndarray, locks=None) -> np.ndarray:
        """The brake's state code (N,) per sample (BRAKE_STATES), from the locks (default
        the run's, per sample) and the swing's spool x_v (N,)."""
        locks = np.asarray(self.locks[:len(x_v)] if locks is None else locks, bool)
        return np.where(locks, 1, np.where(np.abs(x_v) > self.release, 0, 2))

    def series(self, outputs, t, Z, U, locks=None) -> dict[str, np.ndarray]:
        """outputs(t, Z, U, p) (``Simulator.outputs``, ``Plant.series``) evaluated on each
        stretch of samples with the brake's state there (locks: per sample, default the
        run's)."""
        locks = np.asarray(self.locks[:len(t)] if locks is None else locks, bool)
        edges = np.flatnonzero(np.diff(locks)) + 1
        parts = [outputs(t[a:b], Z[a:b], U[a:b], self.p[bool(locks[a])])
                 for a, b in zip(np.r_[0, edges], np.r_[edges, len(t)])]
        return {k: np.vstack([x[k] for x in parts]) for k in parts[0]}

    def result(self, series: dict, t: np.ndarray, locks=None) -> dict:
        """The ``SimulationResult.brake`` of the run up to t[-1] from its ``series``."""
        return {"state": self.states(series["x_v"][:, self.i], locks),
                "torque": np.ravel(series["brake_torque"]),
                "needed": np.ravel(series["brake_needed"]),
                "events": tuple((e.t, e.state, e.why) for e in self.events
                                if e.t <= t[-1] + 1e-12),
                "drive": self.name, "states": BRAKE_STATES}


def _signal_function(plant):
    """x_v, ψ̇, λ*, g and the impulse of the brake's drive, (t, z, u, p) -> (4 + n_z,),
    compiled (``Plant.native_function``), or None without a compiler (then the plant's
    outputs serve)."""
    s = plant.system
    if not plant.native:
        return None
    i, out = s.brake_drive, s.outputs
    f = ca.Function("redyn_brake_signals", [s.t, s.z, s.u, s.p], [ca.vertcat(
        out["x_v"][i], out["ddot"][i], out["brake_needed"], out["brake_gain"],
        out["brake_impulse"])])
    try:
        return plant.native_function(f)
    except RuntimeError:          # the compiler failed (it warned)
        return None
