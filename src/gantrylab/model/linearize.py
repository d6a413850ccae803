r"""Linearisation of a crane model about an operating point.

The Jacobians come from the generated code (:meth:`NumericModel.jacobian`),
derived symbolically from the same equations of motion; the result is a
python-control ``StateSpace`` with named states, inputs and outputs.
"""

from __future__ import annotations

import numpy as np

from gantrylab.errors import OptionError
from gantrylab.model.numeric import NumericModel

__all__ = ["linearize", "STATE_NAMES"]

#: State order of the planar crane's linearisation.
STATE_NAMES = ("theta", "theta_dot", "x", "x_dot")


def linearize(model: NumericModel, z0=None, u0: float = 0.0):
    r"""The linearised plant :math:`\dot z = A z + B F` as a python-control ``StateSpace``.

    Parameters
    ----------
    model : NumericModel
        The crane with the force input (config ``"forced"`` or ``"full"``).
    z0 : array_like, optional
        Operating point (default: hanging at rest, all zero).
    u0 : float
        Operating force [N].

    Returns
    -------
    control.StateSpace
        Inputs ``F``; outputs the four states ``theta, theta_dot, x, x_dot``
        (C = I, D = 0); named ``plant``.
    """
    import control as ct

    if model.n_inputs != 1:
        raise OptionError("linearize needs a crane with the force input (config 'forced' or 'full')")
    z0 = np.zeros(4) if z0 is None else np.asarray(z0, dtype=float)
    A, B = model.jacobian(z0, u0)
    return ct.ss(
        A,
        B,
        np.eye(4),
        np.zeros((4, 1)),
        inputs=["F"],
        outputs=list(STATE_NAMES),
        states=list(STATE_NAMES),
        name="plant",
    )
