"""SI units as FMI base units: a unit's name (``"N*s/m"``, ``"m/s^2"``) to its exponents of kg, m, s and rad.

FMI 2.0 defines a unit by its exponents of the SI base units (and ``rad``,
which it keeps apart) in a ``<BaseUnit>`` element; gantrylab's unit names are
products and quotients of the symbols in :data:`SYMBOLS`, each with an
optional integer power (``kg*m^2``).
"""

from __future__ import annotations

import re

__all__ = ["SYMBOLS", "base_exponents"]

#: Each unit symbol gantrylab uses, as exponents of the FMI base units.
SYMBOLS: dict[str, dict[str, int]] = {
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
}
#: The order of the base units in a ``<BaseUnit>`` element.
BASE_ORDER = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

_FACTOR = re.compile(r"^([A-Za-z]+)(?:\^(-?[0-9]+))?$")


def base_exponents(unit: str) -> dict[str, int]:
    """The nonzero exponents of the base units of ``unit``, in :data:`BASE_ORDER`.

    Examples
    --------
    >>> base_exponents("N*m*s/rad")
    {'kg': 1, 'm': 2, 's': -1, 'rad': -1}

    Raises
    ------
    ValueError
        On a symbol that is not in :data:`SYMBOLS`, or a malformed factor.
    """
    total: dict[str, int] = {}
    numerator, *denominators = unit.split("/")
    for sign, part in [(1, numerator)] + [(-1, d) for d in denominators]:
        for factor in part.split("*"):
            if factor == "1" and sign == 1:
                continue
            m = _FACTOR.match(factor.strip())
            if not m or m.group(1) not in SYMBOLS:
                raise ValueError(f"unit {unit!r}: {factor!r} is not a product of {', '.join(SYMBOLS)} with powers")
            power = sign * int(m.group(2) or 1)
            for base, e in SYMBOLS[m.group(1)].items():
                total[base] = total.get(base, 0) + power * e
    return {b: total[b] for b in BASE_ORDER if total.get(b)}
