r"""Many loops advanced by one sample period at a time, with their commands held: the compiled step of an environment.

A compiled loop (:class:`~gantrylab.fast.engine.CompiledLoop`) whose law holds
its commands as states (:func:`gantrylab.control.held_form.held_command_form`)
is stepped here from outside, one sample period per call, for ``n`` runs at
once on the loop's lanes (:data:`~gantrylab.fast.dop853.LANES` runs to a
block: state ``i`` of lane ``j`` of block ``b`` is ``Y[b, i * LANES + j]``).
:func:`step` does, for every run ``e`` (block ``e // LANES``, lane ``e % LANES``):

1. the commands: input ``k``'s held command state becomes
   :math:`r_k = u_{0,k} + s_k\,\mathrm{clip}(a_{e,k}, -1, 1)` from the action ``a``;
2. the integration over the period: ``nsub`` fixed steps of
   :math:`h` = period / ``nsub`` of the DOP853 tableau's eighth-order solution
   (scipy's coefficients, :mod:`gantrylab.fast.dop853`), the generated
   right-hand side evaluated on whole blocks;
3. the measures of the new state: the observation
   :math:`o_s = z_{i_s} - z^*_{e,s}` (the plant states ``ZI``, each from its
   target), the cost rate :math:`\sum_s w_{e,s} o_s^2 + \sum_k c_k \mathrm{clip}(a_{e,k})^2`,
   whether every :math:`|o_s| \le \beta_{e,s}` (the bands: arrived), and
   whether a state left its bounds :math:`[\ell_s, h_s]` or is not finite (failed).

Each loop gets its own compiled step, a copy of this module with the loop's
right-hand sides bound (:func:`stepper_for`: a call passes one buffer and its
layout, nothing else to check), cached by numba in the checked kernel cache.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from scipy.integrate._ivp import dop853_coefficients as _dop

from gantrylab.fast.dop853 import LANES

__all__ = ["step", "STEP_SIGNATURE", "RHS1_TYPE", "LANE_BY_LANE", "WORK_ROWS", "StepBuffers", "stepper_for"]

W = LANES
_NST = _dop.N_STAGES
#: The tableau's stage coefficients and its eighth-order weights (scipy's), as constant arrays.
_A = np.ascontiguousarray(np.asarray(_dop.A[:_NST, :_NST], dtype=np.float64))
_B = np.ascontiguousarray(np.asarray(_dop.B, dtype=np.float64))
#: Rows of the work array: the stages, the stage state, the stage times, the held signs, tables, violation.
WORK_ROWS = _NST + 5

_v1 = types.float64[::1]
#: The type of a loop's one-lane right-hand side ``rhs1(j, tv, y, C, s, TV, V, dy)`` (:mod:`gantrylab.fast.generate`).
RHS1_TYPE = types.void(types.int64, _v1, _v1, _v1, _v1, _v1, _v1, _v1)
#: A block with at most this many runs is stepped lane by lane (``rhs1``), a fuller one as a whole (``rhs``).
LANE_BY_LANE = 4

#: The layout's header: sizes, then the offsets of the arrays in the buffer (see :class:`StepBuffers`).
_HEAD = ("ny", "nc", "ns", "m", "nenv", "nsub", "icmd", "period", "Y", "C", "WK", "A", "CMD", "ZT", "WQ", "CU",
         "BAND", "BOUND", "OBS", "OUT")  # fmt: skip
(_NY, _NC, _NS, _M, _NENV, _NSUB, _ICMD, _PERIOD, _Y, _CC, _WK, _AA, _CMD, _ZT, _WQ, _CU, _BAND, _BOUND, _OBS,
 _OUT) = range(len(_HEAD))  # fmt: skip


class StepBuffers:
    """Every array of :func:`step` as views of one buffer, with the layout the kernel reads them by.

    One buffer and one layout make the kernel's call cheap (three arguments).

    Parameters
    ----------
    nenv, ny, nc, ns, m : int
        Runs, loop states, loop constants per lane, observed states and inputs.
    rows : sequence of int
        The loop-state row of each observed state.
    icmd : int
        The loop-state row of the first held command.

    Attributes
    ----------
    Y, C : (blocks, ny * LANES), (blocks, nc * LANES)
        The loops' states and constants.
    A : (nenv, m)
        The actions.
    CMD : (2, m)
        The commands' offsets and scales.
    ZT, WQ, BAND : (nenv, ns)
        Targets, cost weights and bands.
    CU : (m,)
        Action cost weights.
    BOUND : (2, ns)
        Lower and upper bounds.
    OBS : (nenv, ns)
        The observations.
    OUT : (nenv, 3)
        Cost rate, arrived, failed.
    """

    def __init__(self, nenv: int, ny: int, nc: int, ns: int, m: int, rows, icmd: int):
        nb = (nenv + W - 1) // W
        shapes = {
            "period": (1,), "Y": (nb, ny * W), "C": (nb, nc * W), "WK": (WORK_ROWS, ny * W), "A": (nenv, m),
            "CMD": (2, m), "ZT": (nenv, ns), "WQ": (nenv, ns), "CU": (m,), "BAND": (nenv, ns), "BOUND": (2, ns),
            "OBS": (nenv, ns), "OUT": (nenv, 3),
        }  # fmt: skip
        sizes = {k: int(np.prod(v)) for k, v in shapes.items()}
        self.buffer = np.zeros(sum(sizes.values()))
        head = [ny, nc, ns, m, nenv, 1, icmd]
        offset = 0
        for k in _HEAD[len(head) :]:
            head.append(offset)
            view = self.buffer[offset : offset + sizes[k]].reshape(shapes[k])
            setattr(self, k, view)
            offset += sizes[k]
        self.layout = np.array(head + [int(r) for r in rows], dtype=np.int64)

    @property
    def substeps(self) -> int:
        return int(self.layout[_NSUB])

    @substeps.setter
    def substeps(self, value: int) -> None:
        self.layout[_NSUB] = value

    @property
    def period_s(self) -> float:
        return float(self.period[0])

    @period_s.setter
    def period_s(self, value: float) -> None:
        self.period[0] = value


@njit(nogil=True, error_model="numpy", fastmath={"contract"}, cache=True)
def step(B, L):
    """Advance the runs of the buffer ``B`` (laid out as ``L`` says) by one period, their actions held.

    See the module notes and :class:`StepBuffers`.  It calls the loop's generated right-hand sides
    of a block and of one lane, ``rhs`` and ``rhs1``, which a loop's copy of this module binds
    (:func:`stepper_for`); a block of at most :data:`LANE_BY_LANE` runs is stepped lane by lane
    (both give the same bits).
    """
    ny, ns, m, nenv, nsub, icmd = L[_NY], L[_NS], L[_M], L[_NENV], L[_NSUB], L[_ICMD]
    period = B[L[_PERIOD]]
    oy, oc, ow = L[_Y], L[_CC], L[_WK]
    oa, ocmd, ozt, owq, ocu, oband, obound, oobs, oout = (
        L[_AA], L[_CMD], L[_ZT], L[_WQ], L[_CU], L[_BAND], L[_BOUND], L[_OBS], L[_OUT]
    )  # fmt: skip
    nyw = ny * W
    nc = L[_NC]
    nblocks = (nenv + W - 1) // W
    for e in range(nenv):
        b, j = e // W, e % W
        for k in range(m):
            a = min(max(B[oa + e * m + k], -1.0), 1.0)
            B[oy + b * nyw + (icmd + k) * W + j] = B[ocmd + k] + B[ocmd + m + k] * a
    h = period / nsub
    ys = B[ow + _NST * nyw : ow + (_NST + 1) * nyw]
    tt = B[ow + (_NST + 1) * nyw : ow + (_NST + 2) * nyw]
    sg = B[ow + (_NST + 2) * nyw : ow + (_NST + 3) * nyw]
    tv = B[ow + (_NST + 3) * nyw : ow + (_NST + 4) * nyw]
    vv = B[ow + (_NST + 4) * nyw : ow + (_NST + 5) * nyw]
    for b in range(nblocks):
        y = B[oy + b * nyw : oy + (b + 1) * nyw]
        c = B[oc + b * nc * W : oc + (b + 1) * nc * W]
        active = min(W, nenv - b * W)
        if active <= LANE_BY_LANE:
            for j in range(active):
                for _ in range(nsub):
                    for st in range(_NST):
                        for r in range(ny):
                            ys[r * W + j] = y[r * W + j]
                        for i in range(st):
                            a = h * _A[st, i]
                            if a != 0.0:
                                for r in range(ny):
                                    ys[r * W + j] += a * B[ow + i * nyw + r * W + j]
                        rhs1(j, tt, ys, c, sg, tv, vv, B[ow + st * nyw : ow + (st + 1) * nyw])
                    for i in range(_NST):
                        a = h * _B[i]
                        if a != 0.0:
                            for r in range(ny):
                                y[r * W + j] += a * B[ow + i * nyw + r * W + j]
            continue
        for _ in range(nsub):
            for st in range(_NST):
                for q in range(nyw):
                    ys[q] = y[q]
                for i in range(st):
                    a = h * _A[st, i]
                    if a != 0.0:
                        k = B[ow + i * nyw : ow + (i + 1) * nyw]
                        for q in range(nyw):
                            ys[q] += a * k[q]
                rhs(tt, ys, c, sg, tv, vv, B[ow + st * nyw : ow + (st + 1) * nyw])
            for i in range(_NST):
                a = h * _B[i]
                if a != 0.0:
                    k = B[ow + i * nyw : ow + (i + 1) * nyw]
                    for q in range(nyw):
                        y[q] += a * k[q]
    for e in range(nenv):
        b, j = e // W, e % W
        cost = 0.0
        inside = 1.0
        failed = 0.0
        for s in range(ns):
            z = B[oy + b * nyw + L[len(_HEAD) + s] * W + j]
            o = z - B[ozt + e * ns + s]
            B[oobs + e * ns + s] = o
            cost += B[owq + e * ns + s] * o * o
            if not abs(o) <= B[oband + e * ns + s]:
                inside = 0.0
            if not (B[obound + s] <= z <= B[obound + ns + s]):  # a NaN fails too
                failed = 1.0
        for k in range(m):
            a = min(max(B[oa + e * m + k], -1.0), 1.0)
            cost += B[ocu + k] * a * a
        B[oout + e * 3] = cost if math.isfinite(cost) else math.inf
        B[oout + e * 3 + 1] = inside
        B[oout + e * 3 + 2] = failed


#: The loop's right-hand sides: None here, bound by each loop's copy of this module (:func:`stepper_for`).
rhs = rhs1 = None
#: The signature of :func:`step`.
STEP_SIGNATURE = types.void(types.float64[::1], types.int64[::1])
_STEPPERS: dict = {}


def stepper_for(loop):
    """``step(B, L)`` of ``loop``: a copy of this module with the loop's ``rhs`` and ``rhs1`` bound, compiled once.

    The copy is this file's source with one import appended (the loop's generated module's ``rhs``
    and ``rhs1``), loaded from the checked kernel cache (keyed by the loop and this file), so that
    numba caches its machine code there; a call passes the buffer and its layout only.
    """
    rhs = loop.function("rhs")
    module = getattr(rhs, "fn", rhs).__module__
    if module not in _STEPPERS:
        from pathlib import Path

        import numba

        from gantrylab.fast.cache import load_module, source_key

        own = [f"fast/{n}.py" for n in ("stepper", "dop853", "vmath", "cache")]
        source = Path(__file__).read_bytes() + f"\nfrom {module} import rhs, rhs1  # noqa: E402, F811\n".encode()
        copy = load_module(f"stepper_{source_key('stepper', module, files=own)}", lambda: source)
        fn = copy.step
        if not numba.config.DISABLE_JIT and not fn.signatures:
            fn.compile(STEP_SIGNATURE)
        _STEPPERS[module] = fn
    return _STEPPERS[module]
