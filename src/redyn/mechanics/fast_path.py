"""Model's numeric functions from compiled code, with their checks: about a µs a call.

``Model.kinematics``, ``to_actuator``, ``joint_space``, ``forward_dynamics``,
``from_actuator`` and ``actuator_space`` first run in CasADi's virtual machine (what a
model that is called a few times needs: nothing to compile). After ``WARM_CALLS`` calls of
one of them, ``FastPath`` compiles it (once per model content, cached on disk) and later
calls go through one C function called directly from Python
(``native.function.direct``): it reads float64 arrays of the right shape in place, checks
them for NaN/inf, evaluates, checks every output finite — and, for ``from_actuator`` and
``actuator_space``, the lever ratio of J (``singularity.py``, one or two cylinders in
closed form) against SINGULAR and the dyads' transmission angles against TOGGLE_ANGLE,
computed in the same call (and for ``forward_dynamics`` the lever ratio) — and returns
new arrays (the caller's to keep). Every other
case (lists, other dtypes or layouts, a wrong shape, a NaN, a singular or unreachable
configuration) goes to the checked path behind it: the NativeFunction lean entry (ctypes)
with the shape checks here and NaN/inf checks in C, which gives the same results and
raises the errors with the messages of the virtual machine's path, which the tests use as
the independent one. Without Python's C headers the checked path serves every call;
without a working C compiler the virtual machine stays.
"""

from __future__ import annotations

import threading

import casadi as ca
import numpy as np

from redyn.errors import InputError, SingularConfigurationError, UnreachableError
from redyn.mechanics.singularity import SINGULAR, TOGGLE_ANGLE, lever_ratio, lever_ratio_sx

#: Calls of one function (per model) in CasADi's virtual machine before it is compiled.
WARM_CALLS = 100
#: Whether the compiled calls go through one C entry called directly from Python
#: (``native.function.direct``; the lean ctypes path below stays its fallback for every
#: case it does not handle itself: other input types, NaN, errors).
DIRECT = True
NAMES = ("kinematics", "to_actuator", "joint_space", "forward_dynamics", "from_actuator",
         "actuator_space")


class FastPath:
    """The compiled calls of one Model, built on demand (see the module docstring)."""

    def __init__(self, model):
        self._model = model
        self._counts = dict.fromkeys(NAMES, 0)
        self._calls: dict = {}
        self._lock = threading.Lock()

    def get(self, name: str):
        """The compiled call of ``name`` once it has been called WARM_CALLS times (None
        before, and without a compiler)."""
        call = self._calls.get(name)
        if call is not None or name in self._calls:
            return call
        self._counts[name] += 1
        return self.build(name) if self._counts[name] > WARM_CALLS else None

    def build(self, name: str):
        """Compile ``name`` now (thread-safe); None without a working compiler."""
        with self._lock:
            if name not in self._calls:
                try:
                    self._calls[name] = _BUILDERS[name](self._model)
                except RuntimeError:          # no compiler, or it failed (it warned)
                    self._calls[name] = None
            return self._calls[name]


def _native(f: ca.Function, direct: dict | None = None):
    """f's NativeFunction, with its direct entry (``native.function.direct``: the parts
    returned and the bounds checked) in the same library where DIRECT."""
    from redyn.native.cache import compiler
    from redyn.native.function import NativeFunction

    if compiler() is None:
        raise RuntimeError("no C compiler")
    return NativeFunction(f, direct=direct if DIRECT else None)


def _direct(fn, fallback):
    """The one-C-call entry of fn in front of ``fallback``, the checked Python path it
    hands every case but the plain one to; ``fallback`` alone where there is no entry
    (no Python headers, or DIRECT off)."""
    g = fn.make_direct(fallback)
    return fallback if g is None else g


def _row_major(X) -> ca.SX:
    return ca.vec(ca.densify(X).T)


def _vector(a, n: int, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape != (n,):
        raise InputError(f"{what} must have shape ({n},), got {a.shape}")
    return a


def _inputs(sizes, whats):
    """load(x, *args): the arguments (each (n_i,)) into the buffers x; InputError for
    another shape (NaN and inf are the C entry's to find)."""
    nd, shapes = np.ndarray, [(n,) for n in sizes]

    def load(x, *args):
        if len(args) != len(sizes):
            raise TypeError(f"expected {len(sizes)} arguments ({', '.join(whats)}), got "
                            f"{len(args)}")
        for buf, a, sh, n, w in zip(x, args, shapes, sizes, whats):
            buf[:] = a if type(a) is nd and a.shape == sh else _vector(a, n, w)
    return load


def _bad_input(code: int, args, whats):
    i = -1 - code
    if 0 <= i < len(args):
        raise InputError(f"{whats[i]} contains NaN or inf: {np.asarray(args[i], float)}")
    raise RuntimeError("a compiled model function failed")


def _not_finite(what: str, q):
    q = None if q is None else np.array(q)
    raise SingularConfigurationError(f"{what} is not finite at this state "
                                     f"(q = {None if q is None else np.round(q, 6)})", q)


def _simple(model, name, inputs, outputs, what, shapes, q_input=0, single=False):
    """A call of f(inputs) -> outputs with the checks of ``Model``: inputs as
    ``_as_vector``, outputs finite (else ``what`` is not finite at this state, naming the
    input ``q_input`` as q). The outputs are computed into one flat vector and returned as
    copies of its views shaped ``shapes`` (None: a vector of its own size)."""
    flat = ca.vertcat(*[ca.vec(o) for o in outputs])
    whats = [w for _, _, w in inputs]
    load = _inputs([n for _, n, _ in inputs], whats)
    bounds = np.cumsum([0] + [o.numel() for o in outputs]).tolist()
    parts = [(bounds[k], bounds[k + 1], sh) for k, sh in enumerate(shapes)]
    fn = _native(ca.Function(f"fast_{name}", [x for x, _, _ in inputs], [flat]),
                 {"parts": [(0, i, j, sh) for i, j, sh in parts], "single": single})

    def call(*args):
        c = fn.lean()
        load(c.x, *args)
        code = c.call()
        if code:
            if code < 0:
                _bad_input(code, args, whats)
            _not_finite(what, c.x[q_input])
        views = c.views or _views(c, 0, parts)
        return tuple([v.copy() for v in views])
    if single:
        checked = call

        def call(*args):
            return checked(*args)[0]
    return _direct(fn, call)


def _views(c, k: int, parts):
    """Shaped views of the lean call's output k (made once per thread), kept in c.views."""
    y = c.y[k]
    c.views = [y[i:j] if sh is None else y[i:j].reshape(sh) for i, j, sh in parts]
    return c.views


def _kinematics(model):
    s, n, m = model.symbolic, model.n, model.n_act
    H = ca.vertcat(*[ca.vec(h) for h in s.H]) if s.H else ca.SX(0, 1)
    return _simple(model, "kinematics", [(s.q, n, "q")], [s.d, _row_major(s.J), H],
                   "kinematics", [None, (m, n), (m, n, n)])


def _to_actuator(model):
    s, n = model.symbolic, model.n
    return _simple(model, "to_actuator", [(s.q, n, "q"), (s.qdot, n, "qdot")],
                   [s.d, ca.mtimes(s.J, s.qdot)], "kinematics", [None, None])


def _joint_space(model):
    s, n = model.symbolic, model.n
    return _simple(model, "joint_space", [(s.q, n, "q"), (s.qdot, n, "qdot")],
                   [_row_major(s.M), s.Cqd, s.G], "joint-space dynamics", [(n, n), None, None])


def _forward_dynamics(model):
    """q̈ with the lever ratio of J in the same call: SingularConfigurationError at a toggle
    (as ``Model.forward_dynamics``); the direct entry requires the ratio >= SINGULAR."""
    s, n, m = model.symbolic, model.n, model.n_act
    ratio = lever_ratio_sx(s.J, model._J_reference)
    numeric_ratio = ratio is None
    if numeric_ratio:
        ratio = _row_major(s.J)
    whats = ["q", "qdot", "f"]
    fn = _native(ca.Function("fast_forward_dynamics", [s.q, s.qdot, s.f], [s.qddot, ratio]),
                 None if numeric_ratio else
                 {"parts": [(0, 0, n, None)], "single": True, "lower": {1: SINGULAR}})
    load = _inputs([n, n, m], whats)

    def call(q, qdot, f):
        c = fn.lean()
        load(c.x, q, qdot, f)
        code = c.call()
        if code < 0:
            _bad_input(code, (q, qdot, f), whats)
        r = c.y[1]
        if numeric_ratio:
            r = [lever_ratio(r.reshape(m, n), model._J_reference)]
        if not r[0] >= SINGULAR:
            model._check_regular(model.kinematics(c.x[0].copy())[1], c.x[0].copy())
        if code:
            _not_finite("forward dynamics", c.x[0])
        return c.y[0].copy()
    return _direct(fn, call)


def _regular(model, name, extra, what_extra, shapes, with_q=True):
    """from_actuator's checks in one compiled call: q = q(d) (else unreachable), the lever
    ratio of J(q) and the transmission angles (deg), then ``extra`` outputs."""
    s, n, m = model.symbolic, model.n, model.n_act
    J_d = ca.substitute(s.J, s.q, s.q_of_d)
    ratio = lever_ratio_sx(J_d, model._J_reference)
    numeric_ratio = ratio is None
    if numeric_ratio:
        ratio = _row_major(J_d)
    mu = ca.vertcat(*s.transmission.values()) if s.transmission else ca.SX(0, 1)
    mu = ca.substitute(mu, s.q, s.q_of_d) * (180 / np.pi)
    bounds = np.cumsum([0] + [e.numel() for e in extra]).tolist()
    parts = [(bounds[k], bounds[k + 1], sh) for k, sh in enumerate(shapes)]
    fn = _native(ca.Function(f"fast_{name}", [s.d_sym, s.ddot_sym],
                             [s.q_of_d, ratio, mu, ca.vertcat(*[ca.vec(e) for e in extra])]),
                 None if numeric_ratio else   # (the lever ratio of > 2 cylinders: NumPy's)
                 {"parts": [(0, 0, n, None)] * with_q + [(3, i, j, sh) for i, j, sh in parts],
                  "lower": {1: SINGULAR, 2: TOGGLE_ANGLE}})
    load = _inputs([m, m], ["d", "ddot"])
    dyads = list(s.transmission)

    def call(d, ddot):
        c = fn.lean()
        load(c.x, d, ddot)
        code = c.call()
        if code < 0:
            _bad_input(code, (d, ddot), ("d", "ddot"))
        q = c.y[0].copy()
        if code & 1:
            raise UnreachableError(f"cylinder lengths d = {c.x[0].copy()} m cannot be reached "
                                   "by the mechanism", None)
        if code & 2:
            _not_finite("kinematics", q)
        r = c.y[1]
        if numeric_ratio:
            r = [lever_ratio(r.reshape(m, n), model._J_reference)]
        if r[0] < SINGULAR:
            raise SingularConfigurationError(
                f"singular configuration at q = {np.round(q, 6)} rad: a cylinder is aligned "
                "with the radius it drives (J = dd/dq is not invertible)", q)
        if dyads:
            for k, angle in enumerate(c.y[2].tolist()):
                if not angle >= TOGGLE_ANGLE:
                    raise SingularConfigurationError(
                        f"dyad {dyads[k]} at a toggle: transmission angle {angle:.3g} deg "
                        f"(< {TOGGLE_ANGLE:g} deg) at q = {np.round(q, 6)} rad", q)
        if code:
            _not_finite(what_extra, q)
        views = c.views or _views(c, 3, parts)
        return (q, *[v.copy() for v in views])
    if not with_q:
        checked = call

        def call(d, ddot):
            return checked(d, ddot)[1:]
    return _direct(fn, call)


def _from_actuator(model):
    s = model.symbolic
    J_d = ca.substitute(s.J, s.q, s.q_of_d)
    return _regular(model, "from_actuator", [ca.solve(J_d, s.ddot_sym)], "from_actuator",
                    [None])


def _actuator_space(model):
    s, m = model.symbolic, model.n_act
    return _regular(model, "actuator_space", [_row_major(s.D_d), s.Cd_dd, s.G_d],
                    "actuator-space dynamics", [(m, m), None, None], with_q=False)


_BUILDERS = {"kinematics": _kinematics, "to_actuator": _to_actuator,
             "joint_space": _joint_space, "forward_dynamics": _forward_dynamics,
             "from_actuator": _from_actuator, "actuator_space": _actuator_space}
