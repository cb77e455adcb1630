"""The swing brake in a closed loop: its switches at the control samples.

A machine with a swing brake (``plant/brake.py``) runs its sampled loop in pieces of
``PIECE`` control periods with the brake's state b fixed; after each piece the brake's
rule (``plant/brake_events.py``: engage at rest within the release threshold, release
when the command leaves it, slip above the rated torque) is checked at every period's
end with the input held over that period, as the machine's brake logic would see it once
a period. Where the brake switches, the piece is run again up to that period (the same
arithmetic, so the same states), the switch applied there (the lock's impulse when it
engages) and the loop goes on: switches are located to the control period (not by
bisection, as in an open-loop run).
"""

from __future__ import annotations

import numpy as np

from redyn.plant.brake_events import BrakeRun

#: Control periods per call of the compiled loop between two checks of the brake's rule.
PIECE = 50


def run_braked(sampled, brake: BrakeRun, x0, p, R, cp, xc0, T: float, rtol, atol,
               max_steps: int, u0=None):
    """``SampledLoop.run`` over the periods of R with the brake switched (module
    docstring): (status, X (k, n_z) scaled states, U held inputs, xc, stats). The brake's
    state at the start is decided with the input u0 (V; default zeros)."""
    m = R.shape[1] // 7
    u0 = np.zeros(m) if u0 is None else np.asarray(u0, float)
    brake.locks.append(brake.locked)
    sig = brake.signals(0.0, x0, brake.locked, u0[None, :])
    if sig is not None:
        why = brake.switch(sig, 0, brake.locked, sig["speed"][0], 0.0, x0, u0[None, :])
        if why:
            x0 = brake.apply(0.0, x0, sig, 0, why)
            brake.locks[0] = brake.locked
    Xs, Us, totals, k, x, xc, status = [], [], {}, 0, np.asarray(x0, float), xc0, "ok"
    N = len(R)
    while k < N and status == "ok":
        piece = R[k:k + PIECE]
        status, X, U, xc_end, stats = sampled.run(x, brake.p[brake.locked], piece, cp, xc,
                                                  k * T, T, rtol, atol, max_steps)
        j = _first_switch(brake, x, X, U, k, T)
        if j is not None:                          # again up to the switch, then switch
            status, X, U, xc_end, stats = sampled.run(x, brake.p[brake.locked],
                                                      piece[:j + 1], cp, xc, k * T, T,
                                                      rtol, atol, max_steps)
        for key, v in stats.items():
            totals[key] = totals.get(key, 0) + v
        Xs.append(X)
        Us.append(U[:len(X)] if status == "ok" else U)
        brake.locks += [brake.locked] * len(X)
        if status != "ok" or not len(X):
            break
        x, xc, k = X[-1], xc_end, k + len(X)
        if j is not None:
            t = k * T
            sig = brake.signals(t, x, brake.locked, U[len(X) - 1][None, :])
            why = brake.switch(sig, 0, brake.locked, sig["speed"][0], t, x,
                               U[len(X) - 1][None, :]) if sig is not None else None
            if why:
                x = brake.apply(t, x, sig, 0, why)
                brake.locks[-1] = brake.locked
                Xs[-1] = np.vstack([X[:-1], x])
    n = x0.size
    return (status, np.vstack(Xs) if Xs else np.zeros((0, n)),
            np.vstack(Us) if Us else np.zeros((0, m)), xc, totals)


def _first_switch(brake: BrakeRun, x, X, U, k: int, T: float) -> int | None:
    """The first period j of a piece at whose end the brake switches, or None."""
    if not len(X):
        return None
    t = (k + 1 + np.arange(len(X))) * T
    sig = brake.signals(np.r_[k * T, t], np.vstack([x, X]), brake.locked,
                        np.vstack([U[:1], U[:len(X)]]))
    if sig is None:
        return None
    for j in range(len(X)):
        if brake.switch(sig, j + 1, brake.locked, sig["speed"][j], t[j], X[j],
                        U[j][None, :]):
            return j
    return None


def held_switch(brake: BrakeRun, stepper, t: float, u) -> None:
    """A Python controller's loop (``closed_loop._python_loop``), at the end t (s) of a
    period with the input u (m,) V held over it (at the start: zeros): the brake's rule
    on the stepper's state; a switch sets the brake's state in the stepper's p, applies
    the lock's impulse to its state and restarts it there."""
    u = np.asarray(u, float)[None, :]
    xs = stepper.x.copy()
    sig = brake.signals(t, xs, brake.locked, u)
    ref = getattr(brake, "last_speed", None)
    brake.locks.append(brake.locked)
    if sig is None:
        return
    brake.last_speed = sig["speed"][0]
    why = brake.switch(sig, 0, brake.locked, sig["speed"][0] if ref is None else ref, t,
                       xs, u)
    if why:
        x = brake.apply(t, xs, sig, 0, why)
        brake.locks[-1] = brake.locked
        stepper.p[brake.k_lock] = float(brake.locked)
        stepper.x[:] = x
        stepper.begin(t, x)
