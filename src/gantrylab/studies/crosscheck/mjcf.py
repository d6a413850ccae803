r"""MJCF (MuJoCo's XML) generated from :class:`~gantrylab.params.CraneParams`.

The model follows dm_control's ``cartpole.xml``: a cart on a *slide* joint
along world x, a pendulum on a *hinge*, the RK4 integrator, contacts off and
energy computation on.  Differences from cartpole, all to make the two
formulations the same mechanical system:

* Explicit ``<inertial>`` elements (``inertiafromgeom="false"``), so the
  geoms are only drawn: the rod body has mass :math:`m_2` at
  :math:`(0, 0, -l/2)` with inertia :math:`m_2 l^2/12` about the hinge axis
  (a slender rod, as in the model), and a child body (no joint, welded) holds
  the sphere, mass :math:`m_1` at :math:`(0, 0, -l)`, inertia
  :math:`\tfrac25 m_1 r^2`.  The cart's mass :math:`M` sits at the pivot.
* The hinge axis is :math:`(0, -1, 0)`.  With z up, a rotation by
  :math:`\theta` about :math:`-y` moves the sphere from :math:`(0, 0, -l)` to
  :math:`(l\sin\theta, 0, -l\cos\theta)`: the load's horizontal position is
  :math:`x + l\sin\theta` and :math:`\theta > 0` is counter-clockwise in the
  model's sketch, as gantrylab's convention requires.
* The spring is the slide joint's ``stiffness`` :math:`K` (``springref`` 0)
  when the configuration has the spring; :math:`b_2` is the slide's
  ``damping`` and :math:`b_1` the hinge's when it has friction.  MuJoCo's
  joint damping acts on the joint velocity, i.e. :math:`-b_1\dot\theta` is
  relative to the cart, as in the model.  ``armature`` and ``frictionloss``
  are written as 0 explicitly.
* The force :math:`F` is a ``motor`` on the slide (gear 1, unlimited) when the
  configuration has the force input.  A continuous controller's internal
  states are the activations of extra ``general`` actuators with
  ``dyntype="integrator"`` (so :math:`\dot s = u`) and zero gain and gear (so
  they push nothing); see :mod:`gantrylab.studies.crosscheck.runs`.
* The pivot is at world height 0 and the cart's centre of mass on it, so
  MuJoCo's potential energy (gravity :math:`\sum m_i g z_i` plus the spring
  :math:`\tfrac12 K x^2`) has the same zero as the model's.

MuJoCo's generalised coordinates are ``qpos = (x, theta)``,
``qvel = (x_dot, theta_dot)``; gantrylab's state is
``(theta, theta_dot, x, x_dot)``; :func:`state_to_mujoco` and
:func:`state_from_mujoco` convert.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.io import write_text
from gantrylab.model.crane import CONFIGS, CraneConfig
from gantrylab.params import CraneParams
from gantrylab.studies.crosscheck.parts import PAPER_CART_SIZE, PAPER_ROD_RADIUS

__all__ = [
    "mjcf_xml",
    "write_mjcf",
    "mujoco_model",
    "resolve_config",
    "check_timestep",
    "state_to_mujoco",
    "state_from_mujoco",
    "HINGE_AXIS",
    "DEFAULT_TIMESTEP",
]

#: The hinge axis that makes MuJoCo's hinge angle equal gantrylab's theta.
HINGE_AXIS = (0.0, -1.0, 0.0)
#: Default MuJoCo time step [s] of the cross-check.
DEFAULT_TIMESTEP = 1e-3


def resolve_config(config: str | CraneConfig) -> CraneConfig:
    """A :class:`~gantrylab.model.crane.CraneConfig` from its name or itself.

    Raises
    ------
    OptionError
        On an unknown configuration name.
    """
    if isinstance(config, CraneConfig):
        return config
    return CONFIGS[_checks.choice("config", config, CONFIGS)]


def check_timestep(timestep: float) -> float:
    """Validate a MuJoCo time step [s]: a finite number in (0, 0.1].

    Raises
    ------
    OptionError
        Naming the option and the allowed range.
    """
    return _checks.number("timestep", timestep, 0.0, 0.1, high_open=False, unit="s")


def _f(v: float) -> str:
    return repr(float(v))  # shortest round-trip text: MuJoCo reads back the exact double


def _vec(vs: Sequence[float]) -> str:
    return " ".join(_f(v) for v in vs)


def mjcf_xml(
    params: CraneParams,
    config: str | CraneConfig = "free",
    *,
    timestep: float = DEFAULT_TIMESTEP,
    n_controller_states: int = 0,
    cart_size: tuple[float, float, float] = PAPER_CART_SIZE,
    rod_radius: float = PAPER_ROD_RADIUS,
) -> str:
    r"""The MJCF text of the crane.

    Parameters
    ----------
    params : CraneParams
        The crane.  Masses and inertias in the XML equal the model's exactly
        (numbers are written with full double precision).
    config : str or CraneConfig, default ``"free"``
        Which terms are on: ``"free"`` (spring, no friction, no force),
        ``"forced"`` (no spring, friction, force), ``"full"``.
    timestep : float, default :data:`DEFAULT_TIMESTEP`
        MuJoCo's time step [s], in (0, 0.1].
    n_controller_states : int, default 0
        Extra integrator actuators holding a continuous controller's internal
        states (requires the force input).
    cart_size : (float, float, float), default :data:`~gantrylab.studies.crosscheck.parts.PAPER_CART_SIZE`
        Size of the drawn cart block [m] (visual only).
    rod_radius : float, default :data:`~gantrylab.studies.crosscheck.parts.PAPER_ROD_RADIUS`
        Radius of the drawn rod [m] (visual only).

    Returns
    -------
    str
        The XML.

    Raises
    ------
    OptionError
        On a bad configuration, time step or number of controller states.

    Examples
    --------
    >>> from gantrylab import CraneParams
    >>> xml = mjcf_xml(CraneParams.preset("paper"), "free")
    >>> 'integrator="RK4"' in xml and 'axis="0.0 -1.0 0.0"' in xml
    True
    """
    cfg = resolve_config(config)
    h = check_timestep(timestep)
    _checks.integer("n_controller_states", n_controller_states, 0)
    if n_controller_states and not cfg.force:
        raise OptionError(
            f"n_controller_states = {n_controller_states} needs a configuration with the "
            f"force input; config {cfg.name!r} has none"
        )
    if not isinstance(params, CraneParams):
        raise TypeError(f"params must be a CraneParams, got {type(params).__name__}")
    p = params
    cx, cy, cz = (float(s) / 2.0 for s in cart_size)
    rod_I = p.m2 * p.l**2 / 12.0
    sph_I = 0.4 * p.m1 * p.r**2
    stiffness = p.K if cfg.spring else 0.0
    b1 = p.b1 if cfg.friction else 0.0
    b2 = p.b2 if cfg.friction else 0.0
    rail = max(1.0, 4 * p.l)
    sphere_size = p.r if p.r > 0 else 0.1 * p.l  # drawn only
    lines = [
        f'<mujoco model="gantrylab crane [{cfg.name}]">',
        f"  <!-- generated by gantrylab from CraneParams: {', '.join(f'{k}={v!r}' for k, v in p.as_dict().items())}",
        "       theta = 0 hanging down, positive counter-clockwise (hinge axis 0 -1 0); SI units -->",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(h)}" integrator="RK4" gravity="0 0 {_f(-p.g)}" density="0" viscosity="0">',
        '    <flag contact="disable" energy="enable"/>',
        "  </option>",
        '  <visual><global offwidth="1280" offheight="720"/></visual>',
        "  <default>",
        '    <joint armature="0" frictionloss="0" damping="0" stiffness="0"/>',
        '    <geom contype="0" conaffinity="0"/>',
        "  </default>",
        "  <asset>",
        '    <material name="rail" rgba="0.5 0.5 0.5 1"/>',
        '    <material name="cart" rgba="0.2 0.4 0.8 1"/>',
        '    <material name="rod" rgba="0.7 0.7 0.7 1"/>',
        '    <material name="sphere" rgba="0.85 0.3 0.2 1"/>',
        "  </asset>",
        "  <worldbody>",
        '    <light name="light" pos="0 -1 1" dir="0 1 -1"/>',
        f'    <camera name="side" pos="0 {_f(-6 * p.l)} {_f(-p.l / 2)}" xyaxes="1 0 0 0 0 1"/>',
        f'    <geom name="rail" type="capsule" fromto="{_f(-rail)} 0 0 {_f(rail)} 0 0" size="0.004" material="rail"/>',
        '    <body name="cart" pos="0 0 0">',
        f'      <joint name="slide" type="slide" axis="1 0 0" stiffness="{_f(stiffness)}" springref="0" '
        f'damping="{_f(b2)}"/>',
        f'      <inertial pos="0 0 0" mass="{_f(p.M)}" diaginertia="{_vec(_box_inertia(p.M, cart_size))}"/>',
        f'      <geom name="cart" type="box" size="{_vec((cx, cy, cz))}" material="cart"/>',
        '      <body name="rod" pos="0 0 0">',
        f'        <joint name="hinge" type="hinge" axis="{_vec(HINGE_AXIS)}" damping="{_f(b1)}"/>',
        f'        <inertial pos="0 0 {_f(-p.l / 2)}" mass="{_f(p.m2)}" diaginertia="{_vec((rod_I, rod_I, 0.0))}"/>',
        f'        <geom name="rod" type="capsule" fromto="0 0 0 0 0 {_f(-p.l)}" size="{_f(rod_radius)}" '
        'material="rod"/>',
        f'        <body name="sphere" pos="0 0 {_f(-p.l)}">',
        f'          <inertial pos="0 0 0" mass="{_f(p.m1)}" diaginertia="{_vec((sph_I, sph_I, sph_I))}"/>',
        f'          <geom name="sphere" type="sphere" size="{_f(sphere_size)}" material="sphere"/>',
        "        </body>",
        "      </body>",
        "    </body>",
        "  </worldbody>",
    ]
    if cfg.force:
        lines.append("  <actuator>")
        lines.append('    <motor name="F" joint="slide" gear="1"/>')
        for i in range(int(n_controller_states)):
            lines.append(
                f'    <general name="controller_state_{i}" joint="slide" gear="0" dyntype="integrator" '
                'gaintype="fixed" gainprm="0" biastype="none"/>'
            )
        lines.append("  </actuator>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"


def _box_inertia(mass: float, size: Sequence[float]) -> tuple[float, float, float]:
    a, b, c = (float(s) for s in size)
    return (mass * (b * b + c * c) / 12.0, mass * (a * a + c * c) / 12.0, mass * (a * a + b * b) / 12.0)


def write_mjcf(
    path: str | Path, params: CraneParams, config: str | CraneConfig = "free", *, timestep: float = DEFAULT_TIMESTEP
) -> Path:
    """Write the crane's MJCF to a file (atomically), e.g. to open it in MuJoCo's viewer.

    Parameters
    ----------
    path : str or Path
        Target file (``.xml``).
    params : CraneParams
        The crane.
    config : str or CraneConfig, default ``"free"``
        The configuration (see :func:`mjcf_xml`).
    timestep : float, default :data:`DEFAULT_TIMESTEP`
        MuJoCo's time step [s].

    Returns
    -------
    Path
        The written file.

    Examples
    --------
    >>> write_mjcf("crane.xml", CraneParams.preset("paper"))  # doctest: +SKIP
    >>> # python -m mujoco.viewer --mjcf=crane.xml
    """
    return write_text(path, mjcf_xml(params, config, timestep=timestep))


def mujoco_model(
    params: CraneParams,
    config: str | CraneConfig = "free",
    *,
    timestep: float = DEFAULT_TIMESTEP,
    n_controller_states: int = 0,
):
    """Compile the crane's MJCF into a ``mujoco.MjModel``.

    Parameters
    ----------
    params : CraneParams
        The crane.
    config : str or CraneConfig, default ``"free"``
        The configuration (see :func:`mjcf_xml`).
    timestep : float, default :data:`DEFAULT_TIMESTEP`
        MuJoCo's time step [s].
    n_controller_states : int, default 0
        Integrator actuators for a continuous controller's internal states.

    Returns
    -------
    mujoco.MjModel
        The compiled model (MuJoCo's constant model part; states live in ``MjData``).
    """
    import mujoco

    return mujoco.MjModel.from_xml_string(
        mjcf_xml(params, config, timestep=timestep, n_controller_states=n_controller_states)
    )


def state_to_mujoco(z: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos, qvel) = ((x, theta), (x_dot, theta_dot))`` from gantrylab's ``(theta, theta_dot, x, x_dot)``."""
    th, thd, x, xd = (float(v) for v in z)
    return np.array([x, th]), np.array([xd, thd])


def state_from_mujoco(qpos: Sequence[float], qvel: Sequence[float]) -> np.ndarray:
    """gantrylab's ``(theta, theta_dot, x, x_dot)`` from MuJoCo's ``qpos = (x, theta)``, ``qvel``."""
    return np.array([qpos[1], qvel[1], qpos[0], qvel[0]], dtype=float)
