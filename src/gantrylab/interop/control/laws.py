r"""gantrylab's linear controllers and their references as python-control systems.

:func:`controller_to_control` exports a law as a ``control.StateSpace`` whose
inputs are the references and the measured states and whose output is the
crane's input, named so that ``control.interconnect`` connects it to
:func:`~gantrylab.interop.control.plant.to_control`'s crane by name:

- the paper's two PID loops (:class:`~gantrylab.control.law.TwoLoopPID` or
  its :class:`~gantrylab.control.law.TwoLoopGains`),
  :math:`F = \mathrm{PID}_x(x^* - x) + \mathrm{PID}_\theta(\theta^* - \theta)`:
  inputs ``x_ref, x_ref_dot, theta_ref, theta_ref_dot, theta, theta_dot, x,
  x_dot``, output ``F``, states ``x_int[, x_filt], theta_int[, theta_filt]``
  (a filtered derivative :math:`k_d s/(T_f s + 1)` has a state of its own; an
  unfiltered one takes the velocities' error, :math:`\dot x^* - \dot x`).  The
  matrices are read off the :class:`~gantrylab.control.pid.PID`'s own law,
  evaluated at unit errors and states (it is linear inside its limits);
- the paper crane's LQR (:class:`~gantrylab.control.lqr.LQRDesign` or
  :class:`~gantrylab.control.lqr.LQRTracker`), :math:`F = -K(z - z^*)`: a
  static gain from ``theta_ref, theta_ref_dot, x_ref, x_ref_dot`` and the state;
- a family member's LQR or LQI (:class:`~gantrylab.control.member_lqr.MemberLQRDesign`
  or :class:`~gantrylab.control.member_lqr.MemberRegulator`),
  :math:`u = u^* - K(z - z^*) - K_i\xi`, :math:`\dot\xi = q_c - q_c^*`: inputs
  ``<state>_ref`` for every state, ``<input>_ref`` for every input (the
  feed-forward, the pull that holds a hoisted load), then the state; states
  ``int_<coordinate>``; as python-control's ``create_statefbk_iosystem`` orders them.

A law with a force limit saturates, which is not linear: it is exported only
with ``ignore_limit=True``, and then equals gantrylab's law while the force
stays inside the limit (the anti-windup does nothing there).  A sampled law
(``Ts``) is not exported (gantrylab's is continuous-time here).

:func:`reference_to_control` exports the references those laws track, as a
system without inputs: the path :math:`x^*(t)` and the sway reference
:math:`\theta^*` that the paper's law integrates (the pendulum driven by the
path's acceleration: nonlinear and time-varying, a ``control.NonlinearIOSystem``
whose update function is the controller's own); a member's set point as
constant outputs.  :func:`closed_loop` interconnects crane, reference and law
into the closed loop :func:`gantrylab.simulate` integrates, with its states in
gantrylab's order: the crane's :math:`z`, then the controller's ``state_names``.
"""

from __future__ import annotations

import control as ct
import numpy as np

from gantrylab import _checks
from gantrylab.control.law import TwoLoopGains, TwoLoopPID
from gantrylab.control.lqr import LQRDesign, LQRTracker
from gantrylab.control.member_lqr import MemberLQRDesign, MemberRegulator
from gantrylab.control.pid import PID
from gantrylab.errors import OptionError
from gantrylab.interop.control.plant import to_control
from gantrylab.model.linearize import STATE_NAMES

__all__ = ["controller_to_control", "reference_to_control", "closed_loop", "TWO_LOOP_INPUTS"]

#: Inputs of the exported two PID loops, in order: the references, then the measured state.
TWO_LOOP_INPUTS = ("x_ref", "x_ref_dot", "theta_ref", "theta_ref_dot", *STATE_NAMES)

_KINDS = "TwoLoopPID, TwoLoopGains, LQRTracker, LQRDesign, MemberRegulator or MemberLQRDesign"


def _shown(controller) -> str:
    """The rejected object as a message names it: its value if short, else its type."""
    text = _checks.show(controller)
    return text if len(text) <= 40 else f"a {type(controller).__name__}"


def _pid_matrices(pid: PID) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` of one PID from its own law: states ``s``, inputs ``(e, e_dot)``, output ``u``.

    The law is linear in ``(e, e_dot, s)`` inside its limits (the anti-windup told that the
    output is not limited), so each column is its value at a unit error, error rate or state.
    """
    n = pid.n_states
    zero = np.zeros(n)
    unit = np.eye(n)
    A = np.column_stack([pid.derivative(0.0, 0.0, unit[j], 0.0, 0.0) for j in range(n)])
    B = np.column_stack([pid.derivative(1.0, 0.0, zero, 0.0, 0.0), pid.derivative(0.0, 1.0, zero, 0.0, 0.0)])
    C = np.array([[pid.unsaturated(0.0, 0.0, unit[j]) for j in range(n)]])
    D = np.array([[pid.unsaturated(1.0, 0.0, zero), pid.unsaturated(0.0, 1.0, zero)]])
    return A, B, C, D


def _check_linear(what: str, limit, Ts, ignore_limit: bool) -> None:
    _checks.choice("ignore_limit", ignore_limit, (True, False), allowed="True or False")
    if Ts is not None:
        raise OptionError(
            f"{what} is sampled (Ts = {Ts:g} s); allowed: a continuous law (Ts = None) to export to python-control"
        )
    if limit is not None and not ignore_limit:
        raise OptionError(
            f"{what} limits the force to |F| <= {limit:g} N, which is not linear; allowed: ignore_limit=True "
            f"(the exported law equals it while |F| < {limit:g} N) or a law without a limit"
        )


def _two_loop(gains: TwoLoopGains, name: str):
    # e = r - y and e_dot = r_dot - y_dot for each loop; F is the sum of the two loops' outputs
    blocks = []
    for loop, pid in (("x", gains.x), ("theta", gains.theta)):
        A, B, C, D = _pid_matrices(pid)
        r, rd, y, yd = (TWO_LOOP_INPUTS.index(k) for k in (f"{loop}_ref", f"{loop}_ref_dot", loop, f"{loop}_dot"))
        E = np.zeros((2, len(TWO_LOOP_INPUTS)))  # (e, e_dot) from the inputs
        E[0, r], E[0, y], E[1, rd], E[1, yd] = 1.0, -1.0, 1.0, -1.0
        blocks.append((A, B @ E, C, D @ E, [f"{loop}_{s}" for s in pid.state_suffixes]))
    (A1, B1, C1, D1, s1), (A2, B2, C2, D2, s2) = blocks
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [np.zeros((n2, n1)), A2]])
    return ct.ss(
        A,
        np.vstack([B1, B2]),
        np.hstack([C1, C2]),
        D1 + D2,
        states=s1 + s2,
        inputs=list(TWO_LOOP_INPUTS),
        outputs=["F"],
        name=name,
    )


def _gain(D: np.ndarray, inputs: list[str], outputs: list[str], name: str):
    """A static gain ``y = D u`` as a StateSpace without states."""
    p, m = D.shape
    return ct.ss(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), D, inputs=inputs, outputs=outputs, name=name)


def _lqr(K: np.ndarray, name: str):
    K = np.asarray(K, dtype=float).reshape(1, len(STATE_NAMES))
    refs = [f"{s}_ref" for s in STATE_NAMES]
    return _gain(np.hstack([K, -K]), refs + list(STATE_NAMES), ["F"], name)


def _member_lqr(design: MemberLQRDesign, name: str):
    names, inputs = list(design.state_names), list(design.input_names)
    ns, m, k = len(names), len(inputs), len(design.integral)
    refs = [f"{s}_ref" for s in names]
    u_refs = [f"{u}_ref" for u in inputs]
    idx = [names.index(c) for c in design.integral]
    # inputs (z_ref, u_ref, z): u = u_ref - K (z - z_ref) - Ki xi, xi' = z[idx] - z_ref[idx]
    D = np.hstack([design.K, np.eye(m), -design.K])
    if not k:
        return _gain(D, refs + u_refs + names, inputs, name)
    S = np.zeros((k, ns))
    S[np.arange(k), idx] = 1.0
    B = np.hstack([-S, np.zeros((k, m)), S])
    return ct.ss(
        np.zeros((k, k)),
        B,
        -design.Ki,
        D,
        states=[f"int_{c}" for c in design.integral],
        inputs=refs + u_refs + names,
        outputs=inputs,
        name=name,
    )


def controller_to_control(controller, *, ignore_limit: bool = False, name: str = "controller"):
    r"""A gantrylab linear controller as a ``control.StateSpace`` (module notes give its signals).

    Parameters
    ----------
    controller : TwoLoopPID, TwoLoopGains, LQRTracker, LQRDesign, MemberRegulator or MemberLQRDesign
        The law.  Of a controller, only the law is exported; its references come
        from :func:`reference_to_control`.
    ignore_limit : bool, default False
        Export a law with a force limit without it (it equals gantrylab's while
        the force stays inside the limit); without it such a law is refused.
    name : str, default ``"controller"``
        The system's name.

    Returns
    -------
    control.StateSpace
        Inputs the references and the measured state, outputs the crane's inputs.

    Raises
    ------
    OptionError
        On an object that is not one of those laws, a sampled law, or a force
        limit without ``ignore_limit=True``.

    Examples
    --------
    >>> from gantrylab.control.law import gains_preset
    >>> pid = controller_to_control(gains_preset("robust"), ignore_limit=True)
    >>> pid.state_labels, pid.output_labels
    (['x_int', 'x_filt', 'theta_int', 'theta_filt'], ['F'])
    """
    if isinstance(controller, TwoLoopPID):
        controller = controller.gains
    if isinstance(controller, TwoLoopGains):
        _check_linear(f"gains {controller.name!r}", controller.limit, controller.Ts, ignore_limit)
        return _two_loop(controller, name)
    if isinstance(controller, LQRTracker):
        _check_linear("the LQR tracker", controller.limit, controller.Ts, ignore_limit)
        return _lqr(controller.K, name)
    if isinstance(controller, LQRDesign):
        _check_linear("the LQR", None, None, ignore_limit)
        return _lqr(controller.K, name)
    if isinstance(controller, MemberRegulator):
        _check_linear(f"the regulator of {controller.design.member!r}", None, controller.Ts, ignore_limit)
        controller = controller.design
    if isinstance(controller, MemberLQRDesign):
        _check_linear(f"the LQR of {controller.member!r}", None, None, ignore_limit)
        return _member_lqr(controller, name)
    raise OptionError(f"controller = {_shown(controller)} is invalid; allowed: a {_KINDS}")


def reference_to_control(controller, *, name: str = "reference"):
    r"""The references a controller tracks, as a python-control system without inputs.

    Parameters
    ----------
    controller : TwoLoopPID, LQRTracker or MemberRegulator
        The controller.
    name : str, default ``"reference"``
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        For :class:`~gantrylab.control.law.TwoLoopPID` and
        :class:`~gantrylab.control.lqr.LQRTracker`: states ``theta_ref,
        theta_ref_dot`` (the sway reference, integrated by the controller's own
        derivative), outputs the path and the sway reference (``x_ref, x_ref_dot,
        theta_ref, theta_ref_dot``); a two-loop law without a path holds them
        at 0.  For a :class:`~gantrylab.control.member_lqr.MemberRegulator`: no
        states, the set point ``<state>_ref`` and the inputs that hold it
        ``<input>_ref`` as constant outputs.

    Raises
    ------
    OptionError
        On an object that is none of those controllers.
    """
    if isinstance(controller, TwoLoopPID):
        extra = np.zeros(controller.n_states - 2)  # the loops' states: the reference does not depend on them
        still = np.zeros(len(STATE_NAMES))

        def update(t, s, u, params):
            return controller.derivative(t, still, np.concatenate([s, extra]))[:2]

        def output(t, s, u, params):
            x, v, _a, th, thd = controller.reference(t, np.concatenate([s, extra]))
            return np.array([x, v, th, thd])

        outputs = ["x_ref", "x_ref_dot", "theta_ref", "theta_ref_dot"]
        return ct.nlsys(update, output, states=["theta_ref", "theta_ref_dot"], inputs=[], outputs=outputs, name=name)
    if isinstance(controller, LQRTracker):
        still = np.zeros(len(STATE_NAMES))

        def update(t, s, u, params):
            return controller.derivative(t, still, s)

        def output(t, s, u, params):
            x, v, _a, _j = controller.path.at(t)
            return np.array([s[0], s[1], x, v])

        outputs = [f"{k}_ref" for k in STATE_NAMES]
        return ct.nlsys(update, output, states=["theta_ref", "theta_ref_dot"], inputs=[], outputs=outputs, name=name)
    if isinstance(controller, MemberRegulator):
        design = controller.design
        values = np.concatenate([controller.z_ref, design.u_eq])
        outputs = [f"{k}_ref" for k in (*design.state_names, *design.input_names)]
        return ct.nlsys(None, lambda t, s, u, params: values, inputs=[], outputs=outputs, name=name)
    raise OptionError(
        f"controller = {_shown(controller)} is invalid; allowed: a TwoLoopPID, LQRTracker or MemberRegulator "
        "(a law's gains alone track no reference)"
    )


def closed_loop(controller, *, ignore_limit: bool = False, name: str = "closed_loop"):
    r"""The crane, the reference and the law of ``controller`` connected by ``control.interconnect``.

    Parameters
    ----------
    controller : TwoLoopPID, LQRTracker or MemberRegulator
        The controller, with the crane it was built for (``controller.model``).
    ignore_limit : bool, default False
        As :func:`controller_to_control` takes it.
    name : str, default ``"closed_loop"``
        The system's name.

    Returns
    -------
    control.InterconnectedSystem
        No inputs; outputs the crane's state and inputs.  Its state is gantrylab's
        augmented state: the crane's :math:`z`, then the controller's internal
        states in the order of ``controller.state_names``, so that
        ``numpy.concatenate([z0, controller.initial_state(t0, z0)])`` starts it as
        :func:`gantrylab.simulate` starts the controller.

    Raises
    ------
    OptionError
        As :func:`controller_to_control` and :func:`reference_to_control`.
    """
    reference = reference_to_control(controller)
    law = controller_to_control(controller, ignore_limit=ignore_limit)
    crane = to_control(controller.model)
    outputs = [*crane.output_labels, *crane.input_labels]
    return ct.interconnect([crane, reference, law], inplist=[], outlist=outputs, outputs=outputs, name=name)
