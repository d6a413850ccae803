"""Many closed-loop runs with the compiled core, then three anti-sway controllers on one move.

Run: python examples/batch_and_controllers.py [OUT_DIR]
"""

import numpy as np

from gantrylab import CraneParams, crane_model, simulate
from gantrylab.control import TanhPath
from gantrylab.control.flatness import make_controller as flatness_controller
from gantrylab.control.optimal import time_optimal_move
from gantrylab.fast import simulate_batch


def main() -> None:
    params = CraneParams.preset("paper")

    # 1. 256 rope lengths, the tuned two-PID law along the tanh path, metrics per run
    lengths = np.linspace(0.15, 0.30, 256)
    res = simulate_batch(params, "tuned", TanhPath(d=0.5), (0.0, 20.0), vary={"l": lengths})
    sway = res.metrics["residual_sway_deg"]
    print(
        f"{res.n} runs in {res.stats['wall_time_s']:.2f} s: residual sway {sway.min():.2e} to "
        f"{sway.max():.2e} deg, worst at l = {lengths[np.argmax(sway)]:.3f} m"
    )

    # 2. a 0.5 m rest-to-rest move with |F| <= 2 N: the time-optimal limit and the flatness move
    model = crane_model(params, "forced")
    best = time_optimal_move(model, 0.5, force_limit=2.0)
    flat = flatness_controller(model, 0.5, force_limit=2.0)
    run = simulate(model, (0.0, 6.0), model.state(), controller=flat, dt=0.001)
    after = run.t >= flat.move_time
    print(
        f"time-optimal move: {best.T:.3f} s; flatness move planned over {flat.move_time:.3f} s "
        f"({flat.move_time / best.T:.2f} x), residual sway {np.degrees(np.abs(run['theta'][after])).max():.1e} deg, "
        f"final x {run['x'][-1]:.6f} m"
    )


if __name__ == "__main__":
    main()
