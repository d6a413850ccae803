r"""The standard scenario set of the comparison.

Moves of 0.2, 0.5 and 1.0 m from rest to rest with :math:`|F| \le 2` N, each on
the nominal crane and on four perturbed plants: the rope length ``l`` ×0.8 and
×1.2, the sphere mass ``m1`` ×0.5 and ×1.5.  Every controller is designed on the
nominal crane and run, unchanged, on the perturbed plant.

Two cranes:

- ``paper``: the paper's Table 1 with its b1 = 0.1 N m s/rad, b2 = 0.5 N s/m.  The
  pivot friction makes the pendulum overdamped (the forced crane's poles are
  real), so sway dies out by itself and there is nothing to shape.
- ``light``: the ``light`` preset (:data:`gantrylab.params.PRESETS`), the same crane
  with a frictionless pivot, b1 = 0 (rail friction kept).
  The sway mode then rings at about 7.75 rad/s with a damping ratio of about
  0.009 (through the cart's rail friction only): the case anti-sway control is
  for, and where orderings such as "ZVD is more robust than ZV" are meaningful.
  b1 = 0 is chosen (rather than a small value) because it is the limit a real
  rope pivot approaches and needs no tuning; any other value can be passed as
  ``light_b1``.
"""

from __future__ import annotations

from dataclasses import dataclass

from gantrylab import _checks
from gantrylab.errors import OptionError, ParameterError
from gantrylab.params import PRESETS, CraneParams

__all__ = [
    "Scenario",
    "PERTURBATIONS",
    "CRANES",
    "DISTANCES",
    "FORCE_LIMIT",
    "LIGHT_B1",
    "crane_params",
    "standard_scenarios",
    "check_distances",
    "check_force_limit",
]

#: The standard distances [m].
DISTANCES = (0.2, 0.5, 1.0)
#: The standard force limit [N].
FORCE_LIMIT = 2.0
#: Pivot friction of the lightly damped crane [N m s/rad]: that of the ``light`` preset.
LIGHT_B1 = PRESETS["light"]["b1"]
#: Perturbations of the plant: (parameter, factor) on its nominal value.
PERTURBATIONS: tuple[tuple[str, float], ...] = (("l", 0.8), ("l", 1.2), ("m1", 0.5), ("m1", 1.5))
#: The cranes: name -> description.
CRANES = {
    "paper": "the paper's crane (b1 = 0.1 N m s/rad: overdamped sway)",
    "light": "lightly damped variant (frictionless pivot, b1 = 0: sway rings)",
}


@dataclass(frozen=True)
class Scenario:
    """One run of the comparison: a crane, a distance, a plant (nominal or perturbed).

    Attributes
    ----------
    crane : str
        ``"paper"`` or ``"light"``.
    distance : float
        Move distance [m].
    nominal : CraneParams
        The crane the controllers are designed on.
    plant : CraneParams
        The crane they run on (``nominal`` with one parameter scaled).
    parameter : str or None
        The perturbed parameter (``"l"``, ``"m1"``), None for the nominal plant.
    factor : float
        Its factor (1 for the nominal plant).
    force_limit : float
        ``|F|`` limit [N].
    """

    crane: str
    distance: float
    nominal: CraneParams
    plant: CraneParams
    parameter: str | None
    factor: float
    force_limit: float

    @property
    def variant(self) -> str:
        """``"nominal"`` or e.g. ``"l x0.8"``."""
        return "nominal" if self.parameter is None else f"{self.parameter} x{self.factor:g}"

    @property
    def is_nominal(self) -> bool:
        """Whether the plant is the design crane."""
        return self.parameter is None

    @property
    def key(self) -> str:
        """A unique name, e.g. ``light/d=0.5/l x0.8``."""
        return f"{self.crane}/d={self.distance:g}/{self.variant}"


def crane_params(params: CraneParams, crane: str, light_b1: float = LIGHT_B1) -> CraneParams:
    """The design crane: ``params`` itself (``"paper"``) or with the pivot friction ``light_b1`` (``"light"``).

    With the ``paper`` preset and the default ``light_b1`` the light crane is the ``light`` preset.

    Raises
    ------
    OptionError
        On an unknown crane name.
    """
    _checks.choice("crane", crane, CRANES, allowed=f"{', '.join(CRANES)} (or both)")
    return params if crane == "paper" else params.replace(b1=light_b1)


def check_distances(distances) -> tuple[float, ...]:
    """Validate move distances: a non-empty sequence of finite numbers > 0 [m].

    Raises
    ------
    OptionError
        Naming the option and its allowed range.
    """
    try:
        ds = tuple(float(v) if isinstance(v, str) else v for v in distances)
    except (TypeError, ValueError):
        raise OptionError(f"distances = {distances!r} is invalid; allowed: finite numbers > 0 [m]") from None
    if not ds:
        raise OptionError("distances is empty; allowed: one or more finite numbers > 0 [m]")
    return tuple(_checks.positive("distance", v, unit="m") for v in ds)


def check_force_limit(force_limit) -> float:
    """Validate the force limit: a finite number > 0 [N].

    Raises
    ------
    OptionError
        Naming the option and its allowed range.
    """
    return _checks.positive("force_limit", force_limit, unit="N")


def standard_scenarios(
    params: CraneParams,
    distances=DISTANCES,
    *,
    cranes=("paper", "light"),
    force_limit: float = FORCE_LIMIT,
    perturbations=PERTURBATIONS,
    light_b1: float = LIGHT_B1,
) -> list[Scenario]:
    """The scenario set: for each crane and distance, the nominal plant and each perturbation.

    Parameters
    ----------
    params : CraneParams
        The paper's crane (``CraneParams.preset("paper")``) or another one.
    distances : sequence of float
        Move distances [m], > 0 (default 0.2, 0.5, 1.0).
    cranes : sequence of str
        ``"paper"`` and/or ``"light"``.
    force_limit : float
        ``|F|`` limit [N], > 0 (default 2).
    perturbations : sequence of (str, float)
        Parameter and factor (default :data:`PERTURBATIONS`).
    light_b1 : float
        Pivot friction of the light crane [N m s/rad] (default 0).

    Returns
    -------
    list of Scenario
        Ordered crane, distance, then nominal followed by the perturbations.

    Raises
    ------
    OptionError
        On a bad distance, force limit, crane, or a perturbation that makes the
        crane invalid (e.g. a rope shorter than the sphere radius, r < l).

    Examples
    --------
    >>> from gantrylab import CraneParams
    >>> s = standard_scenarios(CraneParams.preset("paper"))
    >>> len(s), s[1].variant
    (30, 'l x0.8')
    """
    ds = check_distances(distances)
    fl = check_force_limit(force_limit)
    cranes = tuple(cranes)
    if not cranes:
        raise OptionError("cranes is empty; allowed: paper, light")
    out = []
    for crane in cranes:
        nominal = crane_params(params, crane, light_b1)
        for d in ds:
            out.append(Scenario(crane, d, nominal, nominal, None, 1.0, fl))
            for name, factor in perturbations:
                try:
                    plant = nominal.replace(**{name: getattr(nominal, name) * factor})
                except ParameterError as exc:
                    raise OptionError(f"perturbation {name} x{factor:g} gives an invalid crane: {exc}") from None
                out.append(Scenario(crane, d, nominal, plant, name, float(factor), fl))
    return out
