"""The cranes of the registered environments, and how an environment's ``crane`` argument is read.

==============================  ==============================================  ============================
id                              crane                                           task
==============================  ==============================================  ============================
``gantrylab/PaperCrane-v0``     the paper's crane (preset ``paper``), forced    x to 0.25-0.5 m
``gantrylab/HoistingCrane-v0``  :func:`hoisting_crane`: the INTECO 3DCrane's    x to 0.2-0.5 m,
                                x axis as a planar crane with its hoist         rope to 0.3-0.7 m
``gantrylab/Crane3D-v0``        the INTECO 3DCrane (preset ``inteco-3dcrane``)  x, y to 0.2-0.5 m,
                                with bridge, trolley and hoist                  rope to 0.3-0.7 m
==============================  ==============================================  ============================

Every registered environment samples at 50 Hz (``period`` 0.02 s) and truncates
its episodes at 10 s.
"""

from __future__ import annotations

from gantrylab.errors import OptionError
from gantrylab.model.family.description import CraneDescription, parse_description
from gantrylab.model.family.presets import member_preset, preset_names
from gantrylab.params import PRESETS, CraneParams

__all__ = ["hoisting_crane", "resolve_crane", "REGISTERED"]

#: The registered ids and their keyword arguments.
REGISTERED = {
    "gantrylab/PaperCrane-v0": {"crane": "paper", "distance": (0.25, 0.5)},
    "gantrylab/HoistingCrane-v0": {"crane": "hoisting", "distance": (0.2, 0.5), "rope": (0.3, 0.7)},
    "gantrylab/Crane3D-v0": {"crane": "inteco-3dcrane", "distance": (0.2, 0.5), "rope": (0.3, 0.7)},
}


def hoisting_crane() -> CraneDescription:
    """The INTECO 3DCrane's x axis as a planar hoisting crane: its rail and cart moving together, its hoist.

    The trolley's mass is the rail's and the cart's (``M_b + M_t``), its friction
    the rail's (``b_x``); rope, hoist and payload are the preset's.
    """
    v = member_preset("inteco-3dcrane").values
    lo, hi = member_preset("inteco-3dcrane").rope_range
    return parse_description(
        {
            "crane": {
                "type": "planar",
                "moving": ["trolley", "hoist"],
                "g": v["g"],
                "name": "inteco-3dcrane-x",
                "description": "the INTECO 3DCrane's x axis (rail and cart together) with its hoist, planar",
                "source": "preset inteco-3dcrane",
            },
            "trolley": {"mass": v["M_b"] + v["M_t"], "friction": v["b_x"]},
            "rope": {"length": v["l"], "min": lo, "max": hi, "friction": v["b_1"]},
            "hoist": {"input": "force", "friction": v["b_l"]},
            "payload": {"type": "point", "mass": v["m_p"]},
        }
    )


def resolve_crane(crane) -> CraneParams | CraneDescription:
    """The crane of an environment: a preset name, ``"hoisting"``, CraneParams or a planar or overhead description."""
    if isinstance(crane, CraneParams):
        return crane
    if isinstance(crane, CraneDescription):
        if crane.type == "paper":
            raise OptionError("crane: the paper's crane is given by its name ('paper') or as CraneParams")
        return crane
    if crane == "hoisting":
        return hoisting_crane()
    if isinstance(crane, str) and crane in PRESETS:
        return CraneParams.preset(crane)
    if isinstance(crane, str) and crane in preset_names():
        return member_preset(crane)
    names = ", ".join(("hoisting", *preset_names()))
    raise OptionError(f"crane = {crane!r} is unknown; allowed: {names}, CraneParams or a CraneDescription")
