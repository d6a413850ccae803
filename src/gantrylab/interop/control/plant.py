r"""A crane as a python-control system: nonlinear, and linearised about an operating point.

:func:`to_control` wraps a crane's numeric model in a
``control.NonlinearIOSystem`` whose update function is the model's own
right-hand side (:meth:`NumericModel.rhs <gantrylab.model.numeric.NumericModel.rhs>`
or :meth:`MemberModel.rhs <gantrylab.model.family.numeric.MemberModel.rhs>`:
the generated code of the symbolic equations, :math:`M(q)\ddot q = f(q, \dot q, u)`
solved numerically).  Its states and outputs are the crane's state
:math:`z`, its inputs the crane's inputs, named as gantrylab names them:

- the paper's crane (presets ``paper``, ``light``, ``industrial``):
  states ``theta, theta_dot, x, x_dot``, input ``F`` (none in the
  configuration ``"free"``);
- a member of the family: states ``q`` then ``q_dot`` in the description's
  order (``x, theta, x_dot, theta_dot`` for ``ip02-pendulum``;
  ``x, y, l, alpha, beta`` and their rates for ``inteco-3dcrane``), inputs
  ``F_x`` [, ``F_y``] [, ``F_h`` or ``tau_h``].

python-control signals carry no units; :func:`signal_units` gives them (SI:
rad, m, their rates, N, N m).

:func:`linear_to_control` is the linearisation
:math:`\delta\dot z = A\,\delta z + B\,\delta u` about an operating point,
from the Jacobians generated with the model (never finite differences), as a
``control.StateSpace`` with the same names (outputs the whole state,
:math:`C = I`, :math:`D = 0`).  Its states and inputs are deviations from the
operating point (:func:`operating_point`: the hanging rest, a hoist holding the
load), as python-control's own :func:`control.linearize` gives them.
"""

from __future__ import annotations

import control as ct
import numpy as np

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.model.crane import CONFIGS, CraneConfig
from gantrylab.model.family import linear as family_linear
from gantrylab.model.family.description import CraneDescription
from gantrylab.model.family.numeric import MemberModel
from gantrylab.model.family.presets import member_preset, preset_names
from gantrylab.model.numeric import NumericModel, crane_model
from gantrylab.params import CraneParams

__all__ = ["crane_of", "to_control", "linear_to_control", "operating_point", "signal_units", "DEFAULT_CONFIG"]

#: The configuration of the paper's crane when none is given: the force on the cart, friction, no spring.
DEFAULT_CONFIG = "forced"

_ALLOWED = (
    "a preset name ({names}), a CraneParams, a CraneDescription, a NumericModel (crane_model) "
    "or a MemberModel (member_model)"
)


def _paper(params: CraneParams, config, friction) -> NumericModel:
    if friction is not None:
        raise OptionError(
            f"friction = {friction!r} does not apply to the paper's crane; allowed: config = "
            f"{', '.join(CONFIGS)} (friction comes with 'forced' and 'full')"
        )
    if config is not None and not isinstance(config, str | CraneConfig):
        raise OptionError(f"config = {_checks.show(config)} is invalid; allowed: {', '.join(CONFIGS)}")
    return crane_model(params, DEFAULT_CONFIG if config is None else config)


def _member(desc: CraneDescription, config, friction) -> MemberModel:
    if config is not None:
        raise OptionError(
            f"config = {config!r} applies to the paper's crane only; allowed for the member "
            f"{desc.name or desc.type!r}: friction = True or False"
        )
    friction = True if friction is None else friction
    _checks.choice("friction", friction, (True, False), allowed="True or False")
    return MemberModel(desc, friction=bool(friction))


def crane_of(crane, config: str | None = None, *, friction: bool | None = None) -> NumericModel | MemberModel:
    """The numeric model a crane specification names.

    Parameters
    ----------
    crane : str, CraneParams, CraneDescription, NumericModel or MemberModel
        A preset name (:func:`gantrylab.model.family.presets.preset_names`: the
        paper's ``paper``, ``light``, ``industrial`` and the family's members),
        the paper crane's parameters, a description, or a model already built.
    config : {"free", "forced", "full"}, optional
        The paper crane's configuration (default :data:`DEFAULT_CONFIG`); not for a member.
    friction : bool, optional
        A member's viscous terms (default True); not for the paper's crane.

    Returns
    -------
    NumericModel or MemberModel
        A model given is returned as it is (``config`` and ``friction`` must then be ``None``).

    Raises
    ------
    ParameterError
        On an unknown preset name (the message lists them).
    OptionError
        On an unknown configuration, an option that does not apply to the crane, or
        an object that names no crane.
    """
    if isinstance(crane, NumericModel | MemberModel):
        given = [f"{k} = {_checks.show(v)}" for k, v in (("config", config), ("friction", friction)) if v is not None]
        if given:
            raise OptionError(
                f"{', '.join(given)} is invalid with a built model; allowed: None (the model has its configuration)"
            )
        return crane
    if isinstance(crane, str):
        crane = member_preset(crane)
    if isinstance(crane, CraneParams):
        return _paper(crane, config, friction)
    if isinstance(crane, CraneDescription):
        if crane.type == "paper":
            return _paper(CraneParams.from_mapping(crane.paper), config, friction)
        return _member(crane, config, friction)
    raise OptionError(
        f"crane = {_checks.show(crane)} is invalid; allowed: " + _ALLOWED.format(names=", ".join(preset_names()))
    )


def signal_units(crane, config: str | None = None, *, friction: bool | None = None) -> dict[str, str]:
    """The SI unit of every state and input of the exported crane, by name.

    Parameters
    ----------
    crane, config, friction
        As :func:`crane_of` takes them.

    Examples
    --------
    >>> signal_units("paper")
    {'theta': 'rad', 'theta_dot': 'rad/s', 'x': 'm', 'x_dot': 'm/s', 'F': 'N'}
    """
    model = crane_of(crane, config, friction=friction)
    if isinstance(model, NumericModel):
        units = dict(zip(model.state_names, model.state_units))
        units.update(dict.fromkeys(model.input_names, "N"))
        return units
    given = model.desc.units()
    return {name: given[name] for name in (*model.state_names, *model.input_names)}


def to_control(crane, config: str | None = None, *, friction: bool | None = None, name: str = "crane"):
    r"""The crane as a ``control.NonlinearIOSystem``: :math:`\dot z = f(z, u)`, output :math:`z`.

    Parameters
    ----------
    crane, config, friction
        As :func:`crane_of` takes them: ``to_control("paper")`` is the forced crane
        of the paper, ``to_control("paper", "free")`` the one without input,
        ``to_control("inteco-3dcrane")`` the 3-D crane with hoisting.
    name : str, default ``"crane"``
        The system's name (``control.interconnect`` prefixes its states with it).

    Returns
    -------
    control.NonlinearIOSystem
        Continuous-time; states and outputs named as the model's state
        (:func:`signal_units` gives their units), inputs as the model's inputs.
        Its update function calls the model's generated right-hand side.  It is
        the equations alone: a slack rope or a hoisted rope out of its range,
        which stop :func:`~gantrylab.sim.member.simulate_member`, are not watched.

    Raises
    ------
    ParameterError, OptionError
        As :func:`crane_of`.

    Examples
    --------
    >>> sys = to_control("paper")
    >>> sys.state_labels, sys.input_labels
    (['theta', 'theta_dot', 'x', 'x_dot'], ['F'])
    """
    model = crane_of(crane, config, friction=friction)
    states = list(model.state_names)
    inputs = list(model.input_names)
    if isinstance(model, NumericModel) and not inputs:

        def update(t, z, u, params):
            return model.rhs(t, z)
    else:

        def update(t, z, u, params):
            return model.rhs(t, z, u)

    return ct.nlsys(update, None, states=states, inputs=inputs, outputs=states, name=name)


def operating_point(crane, config: str | None = None, *, friction: bool | None = None):
    """The crane's hanging rest and the inputs that hold it: ``(z_eq, u_eq)``.

    Parameters
    ----------
    crane, config, friction
        As :func:`crane_of` takes them.

    Returns
    -------
    z_eq : ndarray, shape (2n,)
        All zero for the paper's crane; a member's from
        :func:`gantrylab.model.family.linear.equilibrium` (a hoisted rope at its length).
    u_eq : ndarray, shape (m,)
        Zero, but for a hoist: the pull (or drum torque) that carries the load.
    """
    model = crane_of(crane, config, friction=friction)
    if isinstance(model, MemberModel):
        return family_linear.equilibrium(model)
    return np.zeros(2 * model.n), np.zeros(model.n_inputs)


def _point(name: str, value, size: int, labels) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (size,) or not np.all(np.isfinite(v)):
        raise OptionError(f"{name} = {_checks.show(value)} is invalid; allowed: {size} finite numbers ({labels})")
    return v


def linear_to_control(
    crane,
    config: str | None = None,
    *,
    friction: bool | None = None,
    z0=None,
    u0=None,
    name: str = "crane_lin",
):
    r"""The crane linearised about ``(z0, u0)``: a ``control.StateSpace`` with the crane's names.

    Parameters
    ----------
    crane, config, friction
        As :func:`crane_of` takes them.
    z0 : array_like, shape (2n,), optional
        The state to linearise about, in the order of the state names
        (default: :func:`operating_point`'s).
    u0 : array_like, shape (m,), optional
        The inputs there (default: :func:`operating_point`'s).
    name : str, default ``"crane_lin"``
        The system's name.

    Returns
    -------
    control.StateSpace
        :math:`A = \partial\dot z/\partial z`, :math:`B = \partial\dot z/\partial u`
        from the generated Jacobians; :math:`C = I`, :math:`D = 0`; states,
        inputs and outputs deviations from ``(z0, u0)``, named as in :func:`to_control`.

    Raises
    ------
    OptionError
        On a ``z0`` or ``u0`` of the wrong size or with a non-finite entry, and as :func:`crane_of`.

    Examples
    --------
    >>> lin = linear_to_control("paper")
    >>> lin.A.shape, lin.B.shape, lin.input_labels
    ((4, 4), (4, 1), ['F'])
    """
    model = crane_of(crane, config, friction=friction)
    z_eq, u_eq = operating_point(model)
    states = list(model.state_names)
    inputs = list(model.input_names)
    z = z_eq if z0 is None else _point("z0", z0, z_eq.size, ", ".join(states))
    u = u_eq if u0 is None else _point("u0", u0, u_eq.size, ", ".join(inputs) or "none")
    if isinstance(model, MemberModel):
        A, B = family_linear.linearize(model, z, u)
    else:
        A, B = model.jacobian(z, u if inputs else None)
    ns = len(states)
    return ct.ss(A, B, np.eye(ns), np.zeros((ns, len(inputs))), states=states, inputs=inputs, outputs=states, name=name)
