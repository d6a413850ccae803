"""Speed of one free-response run (0-10 s, rtol 1e-10, atol 1e-12), against a baseline in the same process.

Baseline: what a user writes first: ``sympy.lambdify`` of the explicit accelerations
(the mass matrix inverted symbolically) and ``scipy.integrate.solve_ivp`` (DOP853) at the
same tolerances.  Ours: :func:`gantrylab.simulate` (generated M(q), f and a numeric solve).
Printed: best-of-5 wall time of each, the ratio, and the agreement of the final states.
"""

from __future__ import annotations

import time

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from gantrylab import CraneParams, crane_model, simulate
from gantrylab.app.jobs.paper import PAPER_X0
from gantrylab.model.crane import SYMBOLS


def best_of(fn, n=5):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    params = CraneParams.preset("paper")
    model = crane_model(params, "free")
    s = model.system
    ps = s.plain_symbols
    qdd = s.to_plain(s.mass_matrix).LUsolve(s.to_plain(s.forcing))
    values = {SYMBOLS[k]: v for k, v in params.as_dict().items()}
    f = sp.lambdify([ps["q"][0], ps["qd"][0], ps["q"][1], ps["qd"][1]], list(qdd.xreplace(values)), "numpy")

    def base_rhs(t, z):
        a = f(z[0], z[1], z[2], z[3])
        return [z[1], a[0], z[3], a[1]]

    z0 = model.state(x=PAPER_X0)
    t_eval = np.linspace(0, 10, 1001)
    tb, rb = best_of(lambda: solve_ivp(base_rhs, (0, 10), z0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t_eval))
    to, ro = best_of(lambda: simulate(model, (0.0, 10.0), z0, dt=0.01))
    diff = np.max(np.abs(rb.y[:, -1] - ro.states[-1]))
    print(f"{'run':44s} {'best of 5 [s]':>14s} {'ratio':>8s}")
    print(f"{'baseline: lambdify(M^-1 f) + solve_ivp':44s} {tb:14.4f} {1.0:8.2f}")
    print(f"{'gantrylab.simulate (generated M, f)':44s} {to:14.4f} {to / tb:8.2f}")
    print(f"final states agree to {diff:.1e}")


if __name__ == "__main__":
    main()
