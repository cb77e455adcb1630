"""redyn against an independent oracle (tests/oracle_planar.py, tests/oracle_slider.py) at a
set of states: the worst relative error of every quantity of the reduced model."""

from __future__ import annotations

import numpy as np


def rel(a, b) -> float:
    """Norm-wise relative difference ||a - b|| / ||b||."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def worst_errors(model, o, states) -> dict[str, float]:
    """{quantity: worst relative error} of d, J, q̇ᵀHq̇, M, C q̇, G, q̈, ḋ and D_d, C_d ḋ,
    G_d of ``model`` against the oracle ``o`` over ``states`` [(q, q̇, f), ...]."""
    worst: dict[str, float] = {}
    for q, qd, f in states:
        d, J, H = model.kinematics(q)
        M, Cqd, G = model.joint_space(q, qd)
        ds, dd = model.to_actuator(q, qd)
        D_d, Cd, G_d = model.actuator_space(ds, dd)
        oD, oC, oG, odd = o.actuator_space(q, qd)
        pairs = {"d": (d, o.d(q)), "J": (J, o.J(q)),
                 "qdHqd": (np.einsum("i,kij,j->k", qd, H, qd), o.dd_bias(q, qd)),
                 "M": (M, o.M(q)), "Cqd": (Cqd, o.Cqdot(q, qd)), "G": (G, o.G(q)),
                 "qddot": (model.forward_dynamics(q, qd, f), o.qddot(q, qd, f)),
                 "ddot": (dd, odd), "D_d": (D_d, oD), "Cd_dd": (Cd, oC), "G_d": (G_d, oG)}
        for k, (a, b) in pairs.items():
            worst[k] = max(worst.get(k, 0.0), rel(a, b))
    return worst
