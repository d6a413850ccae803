r"""Commands held over a sample period, each through a linear drive: a law the engine steps sample by sample.

A reinforcement-learning agent, or any outer program, chooses a command per
sample period; between its calls the command is held (a zero-order hold).
:func:`held_command_form` writes that as a :class:`~gantrylab.control.form.LawForm`
whose states are the held commands themselves (rate 0: the outer program sets
them between steps) and the states of each input's drive, in the drive's
small-signal linear model (:class:`~gantrylab.sim.drives.LinearDrive`, given as
gains):

.. math::

    \dot r_k = 0,\qquad
    \dot x_k = A_k x_k + B_k r_k + E_k v_k,\qquad
    u_k = C_k x_k + D_k r_k + G_k v_k,

with :math:`r_k` the held command of input :math:`k`, :math:`x_k` its drive's
states and :math:`v_k = B(q)_{:,k}^T \dot q` the velocity conjugate to the
input (the generalised force of a unit input, from the plant's own generalised
forces).  The ideal drive (the command is the force) is :math:`D_k = 1`,
:math:`G_k = 0` and no states; a speed drive's P or PI loop is exact in this
form as long as it has no force limit and no acceleration ramp.

Gains: ``<input>.D``, ``<input>.G`` and, for a drive with states,
``<input>.A.<i>.<j>``, ``<input>.B.<i>``, ``<input>.E.<i>``, ``<input>.C.<i>``.
States: ``cmd.<input>``, then ``<input>.x<i>``.  The law does not depend on time.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from gantrylab import _checks
from gantrylab.control.form import LawForm, applied
from gantrylab.errors import OptionError

__all__ = ["held_command_form", "conjugate_velocities"]


def conjugate_velocities(system) -> list:
    r"""The velocity conjugate to each input, in plain symbols.

    .. math:: v_k = \sum_i \frac{\partial Q_i}{\partial u_k}\,\dot q_i

    with :math:`Q` the plant's generalised forces.
    """
    Q = system.to_plain(system.generalized_forces)
    qd = sp.Matrix(system.plain_symbols["qd"])
    return [sp.expand((Q.diff(u).T * qd)[0, 0]) for u in system.inputs]


def held_command_form(system, drive_states: Sequence[int] | None = None) -> LawForm:
    """The held commands of ``system``'s inputs, each through a linear drive with ``drive_states[k]`` states.

    Parameters
    ----------
    system : LagrangianSystem
        The plant (at least one input).
    drive_states : sequence of int, optional
        The number of states of each input's drive (default 0 each: ideal drives or P loops).

    Raises
    ------
    OptionError
        A plant without inputs, or a count that is not one integer >= 0 per input.
    """
    inputs = [str(u) for u in system.inputs]
    if not inputs:
        raise OptionError(f"the plant {system.name} has no input; allowed: a plant with inputs")
    counts = tuple(drive_states) if drive_states is not None else (0,) * len(inputs)
    if len(counts) != len(inputs):
        raise OptionError(f"drive_states has {len(counts)} entries; allowed: one per input ({', '.join(inputs)})")
    counts = tuple(_checks.integer(f"drive_states[{k}]", c, 0, 4) for k, c in enumerate(counts))
    v = conjugate_velocities(system)
    gains, gnames, states, snames, rates, commands = [], [], [], [], [], []
    cmds = [sp.Symbol(f"_r_{k}", real=True) for k in range(len(inputs))]
    for k, name in enumerate(inputs):
        states.append(cmds[k])
        snames.append(f"cmd.{name}")
        rates.append(sp.Integer(0))
    for k, (name, n) in enumerate(zip(inputs, counts)):
        sym = lambda tag, k=k: sp.Symbol(f"_d{k}_{tag}", real=True)  # noqa: E731
        D, G = sym("D"), sym("G")
        gains += [D, G]
        gnames += [f"{name}.D", f"{name}.G"]
        xs = [sp.Symbol(f"_x{k}_{i}", real=True) for i in range(n)]
        A = [[sym(f"A{i}{j}") for j in range(n)] for i in range(n)]
        B, E, C = [sym(f"B{i}") for i in range(n)], [sym(f"E{i}") for i in range(n)], [sym(f"C{i}") for i in range(n)]
        for i in range(n):
            gains += A[i]
            gnames += [f"{name}.A.{i}.{j}" for j in range(n)]
        gains += B + E + C
        gnames += [f"{name}.B.{i}" for i in range(n)] + [f"{name}.E.{i}" for i in range(n)]
        gnames += [f"{name}.C.{i}" for i in range(n)]
        for i in range(n):
            states.append(xs[i])
            snames.append(f"{name}.x{i}")
            rates.append(sum(A[i][j] * xs[j] for j in range(n)) + B[i] * cmds[k] + E[i] * v[k])
        commands.append(sum(C[i] * xs[i] for i in range(n)) + D * cmds[k] + G * v[k])
    return LawForm(
        key=f"held-command|drive-states={','.join(str(c) for c in counts)}",
        t=sp.Symbol("t", real=True),
        gains=tuple(gains),
        gain_names=tuple(gnames),
        states=tuple(states),
        state_names=tuple(snames),
        initial=tuple(sp.Integer(0) for _ in states),
        rates=tuple(rates),
        commands=tuple(commands),
        limits=(None,) * len(inputs),
        signals=tuple((n, applied(k)) for k, n in enumerate(inputs)),
    )
