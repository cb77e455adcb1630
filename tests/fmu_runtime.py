"""Running an FMU through FMPy's low-level API, FMI 2.0 or 3.0 alike; imports nothing of
redyn (``test_fmu`` also runs it in a fresh process where redyn is not importable).

``Instance(unzipdir, "cs" | "me")`` instantiates one FMU instance with a logger that keeps
every message (``messages``: (status, text)); its methods take variable names.
"""

from __future__ import annotations

import ctypes

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Model, FMU3Slave

STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal"}


def signals(t: np.ndarray, values: dict) -> np.ndarray:
    """FMPy's input: a structured array of 'time' and one column per input name."""
    out = np.zeros(len(t), dtype=[("time", float)] + [(k, float) for k in values])
    out["time"] = t
    for k, v in values.items():
        out[k] = v
    return out


class Instance:
    """One instance of the FMU extracted at ``unzipdir``: co-simulation ("cs") or model
    exchange ("me")."""

    def __init__(self, unzipdir, kind: str = "cs", name: str = "instance",
                 token: str | None = None, messages: list | None = None):
        """``token``: instantiate with this guid (FMI 3.0 token) instead of the FMU's;
        ``messages``: the list the log goes to (kept when instantiation fails)."""
        from fmpy import calloc, free

        md = read_model_description(unzipdir)
        self.md, self.kind = md, kind
        self.messages = [] if messages is None else messages
        self.three = md.fmiVersion.startswith("3")
        self.vrs = {v.name: v.valueReference for v in md.modelVariables}
        # (a kind the FMU lacks: its binary is asked for that kind, and refuses it)
        interface = (md.coSimulation if kind == "cs" else md.modelExchange) \
            or md.coSimulation or md.modelExchange
        cls = {(False, "cs"): FMU2Slave, (False, "me"): FMU2Model,
               (True, "cs"): FMU3Slave, (True, "me"): FMU3Model}[(self.three, kind)]
        self.fmu = cls(guid=token or md.guid, unzipDirectory=str(unzipdir),
                       modelIdentifier=interface.modelIdentifier, instanceName=name)
        if self.three:
            def log3(env, status, category, message):
                self.messages.append((STATUS.get(status, status), message.decode()))
            self.fmu.instantiate(logMessage=log3)
        else:
            from fmpy.logging import addLoggerProxy

            def log2(component, instance, status, category, message):
                self.messages.append((STATUS.get(status, status), message.decode()))
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(log2)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(ctypes.byref(cb))
            self._callbacks = cb
            self.fmu.instantiate(callbacks=cb)
        self.n_states = len(md.derivatives)

    # -- values ----------------------------------------------------------------------------
    def set(self, values: dict) -> None:
        vr = [self.vrs[k] for k in values]
        x = [float(v) for v in values.values()]
        (self.fmu.setFloat64 if self.three else self.fmu.setReal)(vr, x)

    def get(self, names) -> np.ndarray:
        vr = [self.vrs[k] for k in names]
        return np.array((self.fmu.getFloat64 if self.three else self.fmu.getReal)(vr))

    # -- life cycle ------------------------------------------------------------------------
    def initialize(self, start: dict | None = None, tolerance: float | None = None) -> None:
        if not self.three:
            self.fmu.setupExperiment(tolerance=tolerance, startTime=0.0)
        if start:
            self.set(start)
        if self.three:
            self.fmu.enterInitializationMode(tolerance=tolerance, startTime=0.0)
        else:
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        if self.kind == "me":
            if self.three:
                self.fmu.updateDiscreteStates()
            else:
                self.fmu.newDiscreteStates()
            self.fmu.enterContinuousTimeMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()

    # -- model exchange --------------------------------------------------------------------
    def _array(self, x=None):
        a = np.zeros(self.n_states) if x is None else np.ascontiguousarray(x, float)
        return a, a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def states(self) -> np.ndarray:
        x, ptr = self._array()
        self.fmu.getContinuousStates(ptr, self.n_states)
        return x

    def set_states(self, x) -> None:
        x, ptr = self._array(x)
        self.fmu.setContinuousStates(ptr, self.n_states)

    def derivatives(self) -> np.ndarray:
        dx, ptr = self._array()
        (self.fmu.getContinuousStateDerivatives if self.three else self.fmu.getDerivatives)(
            ptr, self.n_states)
        return dx

    def directional(self, unknowns, knowns, seed) -> np.ndarray:
        u, k = [self.vrs[n] for n in unknowns], [self.vrs[n] for n in knowns]
        return np.array(self.fmu.getDirectionalDerivative(u, k, list(seed)))

    def adjoint(self, unknowns, knowns, seed) -> np.ndarray:
        u, k = [self.vrs[n] for n in unknowns], [self.vrs[n] for n in knowns]
        # One sensitivity per known (FMPy's default length, one per unknown, is not it).
        return np.array(self.fmu.getAdjointDerivative(u, k, list(seed), nSensitivity=len(k)))


def run_cs(unzipdir, inputs, h: float, steps: int, outputs, start=None, rtol=None,
           name: str = "instance") -> np.ndarray:
    """A co-simulation over ``steps`` steps of h s, inputs(t) -> {name: V} set at each
    communication point; the outputs (steps + 1, len(outputs)) at the points."""
    inst = Instance(unzipdir, "cs", name)
    inst.initialize({**(start or {}), **({"rtol": rtol} if rtol else {})})
    rows = [inst.get(outputs)]
    for k in range(steps):
        inst.set(inputs(k * h))
        inst.step(k * h, h)
        rows.append(inst.get(outputs))
    inst.free()
    return np.array(rows)


def declared_range_violations(unzipdir) -> list[str]:
    """Every parameter of the FMU set at its declared min and max (must be accepted) and
    at the nearest double outside each (must be refused with fmi*Error, naming it); an
    unbounded side is tried at ±1e300 (accepted) and ±inf (refused). Returns what
    disagreed (empty: the declared ranges are exactly what the FMU accepts)."""
    from fmpy.fmi1 import FMICallException

    inst = Instance(unzipdir, "cs")
    bad = []
    for v in inst.md.modelVariables:
        if v.causality != "parameter":
            continue
        lo = float(v.min) if v.min is not None else None
        hi = float(v.max) if v.max is not None else None
        trials = [(lo if lo is not None else -1e300, True), (hi if hi is not None else 1e300, True),
                  (np.nextafter(lo, -np.inf) if lo is not None else -np.inf, False),
                  (np.nextafter(hi, np.inf) if hi is not None else np.inf, False)]
        if v.name.startswith("initial.q") or lo is None and hi is None:
            trials = trials[:2] + [(np.nan, False)]       # any finite angle or velocity
        for value, accepted in trials:
            try:
                inst.set({v.name: value})
                ok = True
            except FMICallException as exc:
                ok = False
                if exc.status != 3 or f"'{v.name}'" not in inst.messages[-1][1]:
                    bad.append(f"{v.name} = {value!r}: status {exc.status}, "
                               f"{inst.messages[-1][1]!r}")
            if ok != accepted:
                bad.append(f"{v.name} = {value!r} (declared [{lo}, {hi}]): "
                           f"{'accepted' if ok else 'refused'}")
    inst.fmu.freeInstance()
    return bad
