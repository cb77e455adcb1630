"""The state-space model of eq. 33 as a public CasADi function, for model-predictive
control (CasADi's Opti, acados, do-mpc) and anything else that wants the symbolic model.

    f = state_space_function(model)           # f(z, u, p) -> ż
    f(z, u, p)                                 # numbers, SX or MX: ż (n_z,)

z (n_z,): per cylinder [d (m), ḋ (m/s), P1 (Pa), P2 (Pa)] (actuator coordinates; the
paper's z = [d1, ḋ1, P11, P21, d2, ḋ2, P12, P22]); u (m,) V; p (n_p,) the hydraulic
parameters in the order of ``parameter_names(model)`` (``nominal_parameter_vector``).
With ``scaled=True`` the function works on x = z / scale (m, 0.1 m/s, MPa), which an
optimizer conditions far better. The expressions are the simulator's own.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.mechanics.model import Model
from redyn.plant.compile import state_scale
from redyn.plant.system import HydraulicSystem, SystemOptions


def state_space_function(model: Model, *, scaled: bool = False,
                         options: SystemOptions | None = None) -> ca.Function:
    """f(z, u, p) -> zdot (eq. 33) of ``model`` as a CasADi Function (SX inside; callable
    on numbers, SX and MX). scaled: x = z / scale in and ẋ out (``state_scale``)."""
    system = HydraulicSystem(model, "actuator", options)
    zdot = ca.substitute(system.zdot, system.t, 0)
    if not scaled:
        return ca.Function("redyn_zdot", [system.z, system.u, system.p], [zdot],
                           ["z", "u", "p"], ["zdot"])
    sc = ca.DM(state_scale(system))
    x = ca.SX.sym("x", system.n_z)
    xdot = ca.substitute(zdot, system.z, x * sc) / sc
    return ca.Function("redyn_xdot", [x, system.u, system.p], [xdot], ["x", "u", "p"], ["xdot"])


def parameter_names(model: Model) -> list[str]:
    """Names of p's entries ("bulk_modulus", "lift.leakage", ...)."""
    return HydraulicSystem(model, "actuator").parameter_names


def nominal_parameter_vector(model: Model) -> np.ndarray:
    """p (n_p,) of the model file."""
    return HydraulicSystem(model, "actuator").parameter_vector()
