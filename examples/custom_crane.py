"""A different crane: longer rope, heavier load, from overrides; its potential-energy levels."""

from gantrylab import CraneParams, crane_model, level_x, potential_surface
from gantrylab.params import apply_overrides

params = apply_overrides(CraneParams.preset("paper"), ["l=0.5", "m1=0.5", "K=40"])
model = crane_model(params, "free")
surface = potential_surface(model, levels=(0.0, 0.5, 1.0))
print(f"U ranges over [{surface.U.min():.4f}, {surface.U.max():.4f}] J on the grid")
for level in surface.levels:
    print(f"level {level:4.1f} J: at theta = 0 the cart sits at x = +-{level_x(model, level):.5f} m")
