"""Free response of the conservative crane (the paper's Section 3), with energy check."""

import sys
from pathlib import Path

from gantrylab import CraneParams, crane_model, initial_condition_on_level, simulate
from gantrylab.plotting import response_plot, save_figure

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/examples")

params = CraneParams.preset("paper")
model = crane_model(params, "free")  # spring on, no friction, no force

# the paper's initial condition: at rest, theta = 0, on the potential level U = 0
z0 = initial_condition_on_level(model, level=0.0, theta=0.0)
res = simulate(model, (0.0, 10.0), z0, dt=0.01)

print(f"x0 = {z0[2]:.10f} m (the paper truncates this to 0.0624)")
print(f"final state: {res.final_state}")
print(f"relative energy drift: {res.energy_drift(params.energy_scale):.2e}")

res.to_csv(out / "free_example.csv")
save_figure(response_plot(res, "theta", "x", title="Free response"), out / "free_example")
print(f"wrote {out}/free_example.csv and .png/.svg")
