"""Derive the crane's equations of motion and compare them with the paper's numbers."""

from gantrylab import CraneParams, crane_coefficients, crane_system, derive

params = CraneParams.preset("paper")

# The symbolic model of Section 5 (no spring, friction, force F on the cart)
system = crane_system(spring=False, friction=True, force=True)
print("Mass matrix M(q):", system.mass_matrix)
print("Forcing f(q, q', F):", list(system.forcing))
print("A, B, C:", crane_coefficients(system))

# The numeric equations of Section 3 at Table 1, each coefficient checked against the paper
d = derive(params, "free")
for term in d.terms:
    print(f"{term.equation:6s} {term.term:26s} ours {term.value:.8g}   paper {term.paper}  ({term.match})")
