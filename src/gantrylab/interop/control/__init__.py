"""gantrylab's cranes and linear controllers as python-control systems.

:mod:`~gantrylab.interop.control.plant` exports a crane (any preset, the paper's
crane in each configuration, or a member of the family) as a
``control.NonlinearIOSystem`` and its linearisation as a ``control.StateSpace``;
:mod:`~gantrylab.interop.control.laws` exports the linear controllers (the two
PID loops, the LQR and LQI state feedbacks) as ``control.StateSpace`` systems
and their references as a system of their own, so that ``control.interconnect``
builds the closed loop gantrylab simulates.
"""

from gantrylab.interop.control.laws import closed_loop, controller_to_control, reference_to_control
from gantrylab.interop.control.plant import crane_of, linear_to_control, operating_point, signal_units, to_control

__all__ = [
    "to_control",
    "linear_to_control",
    "operating_point",
    "signal_units",
    "crane_of",
    "controller_to_control",
    "reference_to_control",
    "closed_loop",
]
