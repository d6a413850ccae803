r"""The crane as solids with geometry and material, the way a CAD model gives them.

The paper took its masses and inertias from a SolidWorks model.  Here the lab
crane is three solids:

* the cart, a rectangular :class:`Block` (it only translates, so its inertia
  never enters the equations);
* the rod, a uniform cylinder :class:`Rod` from the pivot to the sphere's
  centre (length ``l``);
* the payload, a solid :class:`Sphere` of radius ``r`` whose centre is at the
  rod's end.

Each solid computes its mass, centre of mass and central inertia from its
dimensions and density.  :func:`params_from_parts` turns geometry and
material into a :class:`~gantrylab.params.CraneParams`; :func:`parts_from_params`
goes the other way, keeping the given masses *exactly* (the density is then
mass / volume), which is what the cross-check does by default with the
paper's Table 1.

Frames: every solid's centre of mass is given in the frame of the body that
carries it, z up, with the pivot at the origin and the pendulum hanging along
-z (the MJCF convention of :mod:`gantrylab.studies.crosscheck.mjcf`).

Notes
-----
The crane model treats the rod as *slender*: its central inertia about the
hinge axis is :math:`m_2 l^2/12`.  A cylinder of radius :math:`a` has
:math:`m_2 (3a^2 + l^2)/12`; the difference :math:`m_2 a^2/4` is reported by
:attr:`Rod.radius_inertia_term` (for the paper's rod it is below 1e-7 kg m^2,
well under 0.1 % of the pendulum's inertia) and is *not* part of the model,
nor of the generated MJCF.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from gantrylab import _checks
from gantrylab.errors import ParameterError
from gantrylab.params import CraneParams

__all__ = [
    "MATERIALS",
    "Block",
    "Rod",
    "Sphere",
    "CraneParts",
    "parts_from_params",
    "params_from_parts",
    "PAPER_CART_SIZE",
    "PAPER_ROD_RADIUS",
]

#: Densities [kg/m^3] of common materials (read-only).  The paper's sphere
#: (m1 = 0.0883 kg, r = 0.02 m) has a density of 2636 kg/m^3: aluminium.
MATERIALS: Mapping[str, float] = MappingProxyType(
    {
        "aluminium": 2700.0,
        "steel": 7850.0,
        "brass": 8500.0,
        "pla": 1240.0,
        "abs": 1050.0,
        "wood": 700.0,
    }
)

#: Visual size of the paper's cart block (length along the rail, width, height) [m].
#: The cart only translates, so its size affects nothing but the picture.
PAPER_CART_SIZE = (0.10, 0.05, 0.04)
#: Visual radius of the paper's rod [m] (the model treats the rod as slender).
PAPER_ROD_RADIUS = 0.0036


def _positive(name: str, value: float) -> float:
    return _checks.positive(name, value, error=ParameterError)


def _density(name: str, density: float | str) -> float:
    if isinstance(density, str):
        if density not in MATERIALS:
            raise ParameterError(f"{name} material {density!r} is unknown; known: {', '.join(MATERIALS)}")
        return MATERIALS[density]
    return _checks.nonnegative(f"{name} density [kg/m^3]", density, error=ParameterError)


@dataclass(frozen=True)
class Block:
    """A rectangular block (the cart).

    Parameters
    ----------
    size : (float, float, float)
        Edge lengths along x (the rail), y and z [m], each > 0.
    density : float or str
        Density [kg/m^3] (>= 0), or a name from :data:`MATERIALS`.

    Examples
    --------
    >>> round(Block((0.1, 0.05, 0.04), "aluminium").mass, 12)
    0.54
    """

    size: tuple[float, float, float]
    density: float | str

    def __post_init__(self) -> None:
        if len(tuple(self.size)) != 3:
            raise ParameterError(f"cart size = {self.size!r} is invalid; allowed: three lengths > 0 [m]")
        object.__setattr__(self, "size", tuple(_positive(f"cart size[{i}] [m]", s) for i, s in enumerate(self.size)))
        object.__setattr__(self, "density", _density("cart", self.density))

    @property
    def volume(self) -> float:
        """Volume [m^3]."""
        a, b, c = self.size
        return a * b * c

    @property
    def mass(self) -> float:
        """Mass [kg]."""
        return float(self.density) * self.volume

    @property
    def com(self) -> np.ndarray:
        """Centre of mass in the cart frame [m]: the block is centred on the pivot."""
        return np.zeros(3)

    @property
    def inertia(self) -> np.ndarray:
        r"""Principal central inertia :math:`m(b^2+c^2)/12, \dots` [kg m^2], shape (3,)."""
        a, b, c = self.size
        m = self.mass
        return m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


@dataclass(frozen=True)
class Rod:
    """A uniform cylindrical rod from the pivot to the sphere's centre.

    Parameters
    ----------
    length : float
        Length [m], pivot to sphere centre (the model's ``l``), > 0.
    radius : float
        Radius [m], > 0.
    density : float or str
        Density [kg/m^3] (>= 0), or a name from :data:`MATERIALS`.
    """

    length: float
    radius: float
    density: float | str

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _positive("rod length [m]", self.length))
        object.__setattr__(self, "radius", _positive("rod radius [m]", self.radius))
        object.__setattr__(self, "density", _density("rod", self.density))

    @property
    def volume(self) -> float:
        """Volume [m^3]."""
        return math.pi * self.radius**2 * self.length

    @property
    def mass(self) -> float:
        """Mass [kg]."""
        return float(self.density) * self.volume

    @property
    def com(self) -> np.ndarray:
        """Centre of mass in the pendulum frame [m]: half-way down, ``(0, 0, -l/2)``."""
        return np.array([0.0, 0.0, -self.length / 2.0])

    @property
    def inertia(self) -> np.ndarray:
        r"""Principal central inertia of the cylinder [kg m^2]: :math:`m(3a^2+l^2)/12` (x, y), :math:`m a^2/2` (z)."""
        m, a, L = self.mass, self.radius, self.length
        t = m * (3 * a * a + L * L) / 12.0
        return np.array([t, t, m * a * a / 2.0])

    @property
    def slender_inertia(self) -> float:
        r"""Central inertia about the hinge axis of the model's slender rod, :math:`m l^2/12` [kg m^2]."""
        return self.mass * self.length**2 / 12.0

    @property
    def radius_inertia_term(self) -> float:
        r"""The term :math:`m a^2/4` [kg m^2] the slender-rod model leaves out."""
        return self.mass * self.radius**2 / 4.0


@dataclass(frozen=True)
class Sphere:
    """A solid sphere (the payload), its centre at the rod's end.

    Parameters
    ----------
    radius : float
        Radius [m] (the model's ``r``), > 0.
    density : float or str
        Density [kg/m^3] (>= 0), or a name from :data:`MATERIALS`.
    """

    radius: float
    density: float | str

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive("sphere radius [m]", self.radius))
        object.__setattr__(self, "density", _density("sphere", self.density))

    @property
    def volume(self) -> float:
        """Volume [m^3]."""
        return 4.0 / 3.0 * math.pi * self.radius**3

    @property
    def mass(self) -> float:
        """Mass [kg]."""
        return float(self.density) * self.volume

    @property
    def com(self) -> np.ndarray:
        """Centre of mass in the sphere's own frame [m] (its centre)."""
        return np.zeros(3)

    @property
    def inertia(self) -> np.ndarray:
        r"""Principal central inertia :math:`\tfrac25 m r^2` about each axis [kg m^2], shape (3,)."""
        return np.full(3, 0.4 * self.mass * self.radius**2)


@dataclass(frozen=True)
class CraneParts:
    """The three solids of the crane.

    Parameters
    ----------
    cart : Block
        The cart.
    rod : Rod
        The rod, pivot to sphere centre.
    sphere : Sphere
        The payload.
    """

    cart: Block
    rod: Rod
    sphere: Sphere

    def __post_init__(self) -> None:
        if not self.sphere.radius < self.rod.length:
            raise ParameterError(
                f"sphere radius = {self.sphere.radius!r} m is out of range; allowed: "
                f"< rod length = {self.rod.length!r} m (the sphere must fit on the rod)"
            )

    def table(self) -> list[dict[str, object]]:
        """Masses, centres of mass and inertias of the solids, JSON-ready (SI units)."""
        rows = []
        for name, solid in (("cart", self.cart), ("rod", self.rod), ("sphere", self.sphere)):
            rows.append(
                {
                    "solid": name,
                    "density_kg_m3": float(solid.density),
                    "volume_m3": solid.volume,
                    "mass_kg": solid.mass,
                    "com_m": solid.com.tolist(),
                    "inertia_kg_m2": solid.inertia.tolist(),
                }
            )
        return rows


def parts_from_params(
    params: CraneParams, cart_size: tuple[float, float, float] = PAPER_CART_SIZE, rod_radius: float = PAPER_ROD_RADIUS
) -> CraneParts:
    """Solids that carry exactly the masses of ``params`` (density = mass / volume).

    Parameters
    ----------
    params : CraneParams
        Masses ``M, m1, m2`` and lengths ``l, r`` (e.g. the paper's Table 1).
    cart_size : (float, float, float), default :data:`PAPER_CART_SIZE`
        Cart block size [m]; only drawn, it has no effect on the dynamics.
    rod_radius : float, default :data:`PAPER_ROD_RADIUS`
        Rod radius [m]; only drawn (the model's rod is slender).

    Returns
    -------
    CraneParts
        With ``cart.mass == M``, ``rod.mass == m2``, ``sphere.mass == m1``
        (to rounding) and ``rod.length == l``, ``sphere.radius == r``.

    Raises
    ------
    ParameterError
        If ``r == 0`` (a sphere needs a radius) or a size is not positive.

    Examples
    --------
    >>> from gantrylab import CraneParams
    >>> parts = parts_from_params(CraneParams.preset("paper"))
    >>> round(parts.sphere.density)
    2636
    """
    if params.r <= 0:
        raise ParameterError(f"r (sphere radius [m]) = {params.r!r} is out of range; allowed: > 0 for solids")
    box = Block(cart_size, 0.0)
    rod = Rod(params.l, rod_radius, 0.0)
    sph = Sphere(params.r, 0.0)
    return CraneParts(
        cart=Block(box.size, params.M / box.volume),
        rod=Rod(params.l, rod_radius, params.m2 / rod.volume),
        sphere=Sphere(params.r, params.m1 / sph.volume),
    )


def params_from_parts(parts: CraneParts, *, g: float, K: float, b1: float, b2: float) -> CraneParams:
    """The crane parameters of solids given by geometry and material.

    Parameters
    ----------
    parts : CraneParts
        The solids.
    g : float
        Gravitational acceleration [m/s^2].
    K : float
        Spring stiffness [N/m].
    b1 : float
        Viscous friction at the pivot [N m s/rad].
    b2 : float
        Viscous friction on the rail [N s/m].

    Returns
    -------
    CraneParams
        ``M = cart.mass, m1 = sphere.mass, m2 = rod.mass, l = rod.length,
        r = sphere.radius`` and the given ``g, K, b1, b2``.

    Raises
    ------
    ParameterError
        If the result is not a valid parameter set (e.g. zero cart mass).

    Examples
    --------
    >>> parts = CraneParts(Block((0.1, 0.05, 0.04), "aluminium"),
    ...                    Rod(0.2, 0.0036, "aluminium"), Sphere(0.02, "steel"))
    >>> p = params_from_parts(parts, g=9.81, K=100.0, b1=0.1, b2=0.5)
    >>> round(p.m1, 4)
    0.2631
    """
    return CraneParams(
        M=parts.cart.mass,
        m1=parts.sphere.mass,
        m2=parts.rod.mass,
        l=parts.rod.length,
        r=parts.sphere.radius,
        g=g,
        K=K,
        b1=b1,
        b2=b2,
    )
