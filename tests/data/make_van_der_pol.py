"""Golden reference of tests/test_bdf.py::test_van_der_pol_against_a_tight_reference.

Van der Pol, x1' = x2, x2' = mu (1 - x1²) x2 - x1, mu = 10, from (2, 0), sampled at
t = 0, 0.1, ..., 30 s, by SciPy's Radau at rtol = atol = 1e-12 with the exact Jacobian
(NumPy only: independent of CasADi and of redyn). Regenerate with

    .venv/bin/python tests/data/make_van_der_pol.py

which rewrites tests/data/van_der_pol_mu10.csv (t, x1, x2; 17 significant digits).
"""

from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

MU = 10.0
T_EVAL = np.linspace(0, 30, 301)
OUT = Path(__file__).with_name("van_der_pol_mu10.csv")


def fun(t, x):
    return [x[1], MU * (1 - x[0] ** 2) * x[1] - x[0]]


def jac(t, x):
    return [[0.0, 1.0], [-2 * MU * x[0] * x[1] - 1, MU * (1 - x[0] ** 2)]]


def main() -> None:
    sol = solve_ivp(fun, (0, 30), [2.0, 0.0], method="Radau", rtol=1e-12, atol=1e-12,
                    jac=jac, t_eval=T_EVAL)
    assert sol.success, sol.message
    header = (f"van der Pol mu = {MU:g} from (2, 0), SciPy Radau rtol = atol = 1e-12 "
              f"(tests/data/make_van_der_pol.py)\nt [s], x1, x2")
    np.savetxt(OUT, np.column_stack([sol.t, sol.y.T]), delimiter=", ", fmt="%.17g",
               header=header)


if __name__ == "__main__":
    main()
