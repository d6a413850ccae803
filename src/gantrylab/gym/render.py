"""The environments' scene as an RGB array: rail, trolley, rope, load and target, from the model's geometry.

The positions come from the model's own kinematics: the paper crane's bodies
(:func:`gantrylab.model.crane.crane_bodies`) and a member's
(:func:`gantrylab.plotting.family_animation.member_points`).  A side view
(travel ``x`` across, up the page) is drawn for every crane; an overhead crane
also gets its top view (``x``, ``y``) beside it.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from gantrylab.gym.plant import Plant

__all__ = ["scene", "load_points", "SIZE"]

#: The height and width of one view [pixels].
SIZE = (240, 320)

_BG = np.array([250, 250, 250], dtype=np.uint8)
_RAIL = np.array([120, 120, 120], dtype=np.uint8)
_CART = np.array([76, 114, 176], dtype=np.uint8)
_ROPE = np.array([60, 60, 60], dtype=np.uint8)
_LOAD = np.array([196, 78, 82], dtype=np.uint8)
_GOAL = np.array([44, 160, 44], dtype=np.uint8)


@cache
def _paper_points():
    import sympy as sp

    from gantrylab.model.crane import SYMBOLS, crane_bodies, theta, x

    cart, _, sphere = crane_bodies(SYMBOLS["l"])
    th, xx = sp.symbols("th xx", real=True)
    exprs = [e.xreplace({theta: th, x: xx}) for e in (cart.com[0], cart.com[1], sphere.com[0], sphere.com[1])]
    return sp.lambdify((th, xx, SYMBOLS["l"]), exprs, "math")


def load_points(plant: Plant, z) -> tuple[np.ndarray, np.ndarray]:
    """The rope's top and the load's centre in the inertial frame ``(x, y, up)`` [m] at state ``z`` (observed order)."""
    z = np.asarray(z, dtype=float)
    if plant.params is not None:
        th, xx = z[plant.observed.index("theta")], z[plant.observed.index("x")]
        tx, ty, lx, ly = _paper_points()(th, xx, plant.params.l)
        return np.array([tx, 0.0, ty]), np.array([lx, 0.0, ly])
    from gantrylab.plotting.family_animation import member_points

    desc = plant.description
    q = np.array([z[plant.observed.index(c)] for c in desc.coordinates])
    pts = member_points(desc, q)
    up = 1 if desc.type == "planar" else 2
    horiz = [0, 2] if desc.type == "planar" else [0, 1]
    top, load = pts["top"], pts["payload"]
    return (np.array([top[horiz[0]], top[horiz[1]] if up == 2 else 0.0, top[up]]),
            np.array([load[horiz[0]], load[horiz[1]] if up == 2 else 0.0, load[up]]))  # fmt: skip


def _disc(img, cx, cy, r, color):
    h, w = img.shape[:2]
    y0, y1 = max(0, int(cy - r)), min(h, int(cy + r) + 1)
    x0, x1 = max(0, int(cx - r)), min(w, int(cx + r) + 1)
    if y0 >= y1 or x0 >= x1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    mask = (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
    img[y0:y1, x0:x1][mask] = color


def _line(img, a, b, color, width=1):
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 1
    xs = np.linspace(a[0], b[0], n).round().astype(int)
    ys = np.linspace(a[1], b[1], n).round().astype(int)
    h, w = img.shape[:2]
    for dx in range(-(width // 2), width // 2 + 1):
        for dy in range(-(width // 2), width // 2 + 1):
            ok = (xs + dx >= 0) & (xs + dx < w) & (ys + dy >= 0) & (ys + dy < h)
            img[ys[ok] + dy, xs[ok] + dx] = color


def _view(top, load, goal, span, horizontal: int, vertical: int | None, rope: float):
    """One view: ``horizontal`` and ``vertical`` index the (x, y, up) axes (vertical None: the side view's up)."""
    h, w = SIZE
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = _BG
    lo, hi = -0.5 * span, 2.0 * span
    px = (w - 20) / (hi - lo)
    if vertical is None:  # side view: rail at the top, down the page
        depth = max(rope, 1e-9) * 1.3
        px = min(px, (h - 30) / depth)

        def to(p):
            return 10 + (p[horizontal] - lo) * px, 20 - p[2] * px

        _line(img, (0, 20), (w - 1, 20), _RAIL, 3)
        gx = to(goal)[0]
        _line(img, (gx, 14), (gx, h - 1), _GOAL, 1)
    else:  # top view

        def to(p):
            return 10 + (p[horizontal] - lo) * px, h - 10 - (p[vertical] - lo) * px

        g = to(goal)
        _disc(img, g[0], g[1], 5, _GOAL)
    a, b = to(top), to(load)
    if vertical is None:
        img[max(0, int(a[1]) - 6) : int(a[1]) + 6, max(0, int(a[0]) - 14) : max(0, int(a[0]) + 14)] = _CART
    _line(img, a, b, _ROPE, 1)
    _disc(img, b[0], b[1], 6, _LOAD)
    return img


def scene(plant: Plant, z, target, span: float) -> np.ndarray:
    """The scene at state ``z`` with the target state ``target`` (observed order), ``span`` the largest distance [m].

    Returns
    -------
    numpy.ndarray
        ``(240, 320, 3)`` uint8 (a planar crane), ``(240, 640, 3)`` (an overhead one: side and top views).
    """
    top, load = load_points(plant, z)
    goal = np.zeros(3)
    for k, c in enumerate(("x", "y")):
        if c in plant.observed:
            goal[k] = target[plant.observed.index(c)]
    rope = float(np.linalg.norm(top - load))
    side = _view(top, load, goal, span, 0, None, rope)
    if "y" not in plant.observed:
        return side
    return np.concatenate([side, _view(top, load, goal, span, 0, 1, rope)], axis=1)
