r"""Controllers as discrete-time objects that any loop can call, one sample at a time.

A digital controller is called by its loop at :math:`t_k = t_0 + k\,T_s`, reads
the measurements of that instant and returns the commands to hold until the
next call.  :class:`DiscreteController` is that object for every controller of
gantrylab::

    ctrl = DiscreteController(TwoLoopPID(model, gains.replace(Ts=0.01), path))
    ctrl.reset(0.0, z0)
    for k in range(n):
        u = ctrl.step(k * 0.01, measure())     # -> array of the commands, here [F]
        plant.apply(u)                           # held for 10 ms by the user's loop

The loop is the user's: gantrylab integrates nothing between the calls.  What
happens at a call is what :func:`gantrylab.simulate` does at a sample of a
sampled controller (see :mod:`gantrylab.control.base`): the command is the
controller's output at :math:`(t_k, z_k, s_k)`, then its internal state steps
to :math:`s_{k+1}` with :meth:`~gantrylab.control.base.Controller.step`.  A loop
that holds the command and integrates the plant as ``simulate`` does therefore
reproduces ``simulate``'s sampled run.

Channels carry names and SI units: the measurements are the plant's state in
the model's order (for the paper's crane ``theta`` [rad], ``theta_dot``
[rad/s], ``x`` [m], ``x_dot`` [m/s]), the commands its inputs (``F`` [N]).
A measurement is an array in channel order or a mapping from channel names.

A *continuous* controller (``Ts`` None) has no step of its own: its internal
states follow :math:`\dot s = g(t, z, s)`.  Between two calls the measurement
is held, so by default the state goes from :math:`s_k` to :math:`s_{k+1}` by
:func:`held_rk4_step`: ``substeps`` RK4 steps of :math:`\dot s = g(t, z_k, s)`
over the period, restarted at the controller's breakpoints.  A reference model
among the states (the feed-forward designs' nominal crane) then moves as in the
continuous design.  Forward Euler, :math:`s_{k+1} = s_k + T_s\,g(t_k, z_k, s_k)`,
what a digital controller with a plain integrator does, is the option
``method="euler"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gantrylab import _checks
from gantrylab.errors import OptionError

__all__ = ["Channel", "DiscreteController", "held_rk4_step", "PAPER_MEASUREMENTS", "FORCE_COMMAND", "METHODS"]


@dataclass(frozen=True)
class Channel:
    """A named signal with its SI unit."""

    name: str
    unit: str

    def __str__(self) -> str:
        return f"{self.name} [{self.unit}]"


#: The paper crane's state as a controller measures it (the order of ``NumericModel.state_names``).
PAPER_MEASUREMENTS = (
    Channel("theta", "rad"),
    Channel("theta_dot", "rad/s"),
    Channel("x", "m"),
    Channel("x_dot", "m/s"),
)
#: The force on the cart.
FORCE_COMMAND = (Channel("F", "N"),)
#: How a continuous controller's internal states step from one sample to the next.
METHODS = ("rk4", "euler")


def held_rk4_step(controller, t: float, z, s, Ts: float, substeps: int) -> np.ndarray:
    r"""A continuous controller's internal state one sample period on, the measurement held.

    ``substeps`` RK4 steps of :math:`\dot s = g(t, z, s)` (``controller.derivative``)
    from :math:`s` at :math:`t` to :math:`t + T_s`, with :math:`z` held; the period is
    split at the controller's breakpoints inside it (``controller.breakpoints()``),
    each piece taking as many equal steps as keep them at most :math:`T_s/`\ ``substeps``,
    and a piece's last stage evaluated at the left limit of its end, so that a jump of
    :math:`g` there belongs to the next piece.

    Parameters
    ----------
    controller : Controller
        With ``derivative(t, z, s)`` and ``breakpoints()``.
    t : float
        The sample's time [s].
    z : ndarray
        The measurement, held over the period.
    s : ndarray
        The internal state at ``t``.
    Ts : float
        The period [s], > 0.
    substeps : int
        RK4 steps per period, >= 1.

    Returns
    -------
    ndarray
        The internal state at ``t + Ts`` (``s`` itself when it is empty).
    """
    s = np.asarray(s, dtype=float)
    if not s.size:
        return s
    g = controller.derivative
    cuts = sorted(b - t for b in controller.breakpoints() if t < b < t + Ts)
    edges = [0.0, *cuts, Ts]
    hmax = Ts / substeps
    for a, b in zip(edges[:-1], edges[1:]):
        n = max(1, math.ceil((b - a) / hmax - 1e-9))
        h = (b - a) / n
        end = math.nextafter(t + b, -math.inf)  # the left limit: a jump at b belongs to the next piece
        for j in range(n):
            tj = t + a + j * h
            k1 = np.asarray(g(tj, z, s), dtype=float)
            k2 = np.asarray(g(tj + h / 2, z, s + h / 2 * k1), dtype=float)
            k3 = np.asarray(g(tj + h / 2, z, s + h / 2 * k2), dtype=float)
            k4 = np.asarray(g(min(tj + h, end), z, s + h * k3), dtype=float)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def _channels(model) -> tuple[tuple[Channel, ...], tuple[Channel, ...]]:
    """The measurement and command channels of a plant model: the paper crane's, or a member's from its description."""
    names = tuple(getattr(model, "state_names", ()))
    if not names:
        return PAPER_MEASUREMENTS, FORCE_COMMAND
    inputs = tuple(getattr(model, "input_names", ("F",))) or ("F",)
    desc = getattr(model, "desc", None)
    if desc is not None:  # a member of the crane family: its description knows every unit
        units = desc.units()
        return tuple(Channel(n, units[n]) for n in names), tuple(Channel(u, units[u]) for u in inputs)
    state_units = tuple(getattr(model, "state_units", ()))
    return tuple(Channel(n, u) for n, u in zip(names, state_units)), tuple(Channel(u, "N") for u in inputs)


def _named_values(field: str, value, names) -> np.ndarray:
    """``value`` as one finite number per name (a 1-d float array), or an OptionError naming the field."""
    try:
        v = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise OptionError(f"{field} = {_checks.show(value)}; allowed: {len(names)} numbers") from None
    if v.size != len(names):
        raise OptionError(f"{field} has {v.size} values; allowed: {len(names)} finite numbers ({', '.join(names)})")
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise OptionError(f"{field} {names[bad[0]]} = {float(v[bad[0]])!r}; allowed: a finite number")
    return v


class DiscreteController:
    """A gantrylab controller called at its sample period from any loop.

    Parameters
    ----------
    controller : Controller
        A sampled controller (``controller.Ts`` set: TwoLoopPID with
        ``gains.Ts``, LQRTracker, FlatnessController, MPCController with their
        ``Ts``), or a continuous one with ``Ts`` given: its internal states then
        step as ``method`` says (module notes).
    Ts : float, optional
        Sample period [s] of a continuous controller; must equal the
        controller's own if that is set.
    method : {"rk4", "euler"}, optional
        How a continuous controller's internal states step: ``"rk4"`` (the
        default) by :func:`held_rk4_step`, ``"euler"`` by forward Euler,
        :math:`s_{k+1} = s_k + T_s\\,\\dot s(t_k)`.  Not for a sampled
        controller (it steps itself).
    substeps : int, optional
        RK4 steps per period for ``"rk4"``, >= 1 (default 8).
    measurements, commands : tuple of Channel, optional
        The channels (default: the controller's ``measurement_channels`` and
        ``command_channels`` when it declares them, else the state and the
        inputs of its ``model`` when it has one, else the paper crane's).
    jitter : float
        Largest allowed difference of a call's time from :math:`t_0 + k T_s`, as a
        fraction of :math:`T_s`, in [0, 0.5] (default 1e-6; 0: an exact clock,
        only round-off allowed): a call off its sample instant (a missed or
        repeated sample) is an error.

    Attributes
    ----------
    Ts : float
        Sample period [s].
    method : str or None
        ``"rk4"`` or ``"euler"`` for a continuous controller, None for a sampled one.
    substeps : int or None
        RK4 steps per period (``"rk4"`` only).
    measurements, commands : tuple of Channel
    k : int
        The number of the next sample (0 after :meth:`reset`).
    """

    def __init__(
        self,
        controller,
        Ts: float | None = None,
        *,
        measurements=None,
        commands=None,
        jitter: float = 1e-6,
        method: str | None = None,
        substeps: int | None = None,
    ):
        own = getattr(controller, "Ts", None)
        if not hasattr(controller, "output") or not hasattr(controller, "initial_state"):
            raise OptionError(f"controller {controller!r}: not a gantrylab Controller (it has no output/initial_state)")
        Ts = _checks.positive("Ts", Ts, unit="s", none=True, words=_checks.RANGE)
        if own is None and Ts is None:
            raise OptionError(
                f"Ts = None for the continuous controller {type(controller).__name__}; allowed: a sample period "
                "> 0 [s] (or build the controller sampled, e.g. with its gains' Ts)"
            )
        if own is not None and Ts is not None and not math.isclose(own, Ts, rel_tol=1e-12):
            raise OptionError(f"Ts = {Ts:g} s; allowed: the controller's own sample period {own:g} s (or None)")
        self.controller = controller
        self.Ts = float(own if own is not None else Ts)
        if own is not None and (method is not None or substeps is not None):
            given = "method" if method is not None else "substeps"
            raise OptionError(
                f"{given} = {_checks.show(method if method is not None else substeps)} for the sampled controller "
                f"{type(controller).__name__}; allowed: None (it steps itself)"
            )
        self.method = self.substeps = None
        if own is None:
            self.method = _checks.choice("method", "rk4" if method is None else method, METHODS)
            if self.method == "rk4":
                self.substeps = _checks.integer("substeps", 8 if substeps is None else substeps, 1, 10**6)
            elif substeps is not None:
                raise OptionError(f"substeps = {_checks.show(substeps)} with method = 'euler'; allowed: None")
        meas, cmds = _channels(getattr(controller, "model", None))
        meas = getattr(controller, "measurement_channels", meas)  # a controller that reads other channels
        cmds = getattr(controller, "command_channels", cmds)
        self.measurements = tuple(measurements) if measurements is not None else meas
        self.commands = tuple(commands) if commands is not None else cmds
        self.jitter = _checks.number("jitter", jitter, 0.0, 0.5, low_open=False, high_open=False, words=_checks.RANGE)
        self._t0 = None
        self._s = None
        self.k = 0

    def __repr__(self) -> str:
        m = ", ".join(map(str, self.measurements))
        c = ", ".join(map(str, self.commands))
        how = "" if self.method is None else f", {self.method}" + (f" x{self.substeps}" if self.substeps else "")
        return (
            f"DiscreteController({type(self.controller).__name__}, Ts={self.Ts:g} s{how}, measures {m}, commands {c})"
        )

    @property
    def state(self) -> np.ndarray:
        """The controller's internal state now (a copy; empty before :meth:`reset`)."""
        return np.array([] if self._s is None else self._s, dtype=float)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the internal states."""
        return tuple(getattr(self.controller, "state_names", ()))

    def measurement(self, value) -> np.ndarray:
        """A measurement as the array in channel order (checked: every channel, finite numbers).

        Parameters
        ----------
        value : array_like or mapping
            The values in the order of :attr:`measurements`, or ``{name: value}``
            with every channel's name.
        """
        names = [c.name for c in self.measurements]
        if isinstance(value, Mapping):
            missing = [n for n in names if n not in value]
            extra = [str(n) for n in value if n not in names]
            if missing or extra:
                what = f"missing {', '.join(missing)}" if missing else f"unknown {', '.join(extra)}"
                raise OptionError(f"measurement: {what}; allowed: the channels {', '.join(names)}")
            value = [value[n] for n in names]
        return _named_values("measurement", value, names)

    def reset(self, t0: float = 0.0, measurement=None, state=None) -> None:
        """Start (again) at time ``t0``.

        Parameters
        ----------
        t0 : float
            Time of the first sample [s].
        measurement : array_like or mapping, optional
            The measurement at ``t0``, from which the controller sets its
            internal state (its ``initial_state``); default: zeros.
        state : array_like, optional
            The internal state to start from instead.
        """
        self._t0 = _checks.number("t0", t0)
        z = self.measurement(measurement) if measurement is not None else np.zeros(len(self.measurements))
        if state is not None:
            s = _named_values("state", state, self.state_names)
        else:
            s = np.asarray(self.controller.initial_state(self._t0, z), dtype=float).reshape(-1)
        self._s = s.copy()
        self.k = 0

    def step(self, t: float, measurement) -> np.ndarray:
        """The commands for the sample at ``t`` (held by the loop until the next call).

        Parameters
        ----------
        t : float
            The sample's time [s]: :math:`t_0 + k\\,T_s` for the k-th call after
            :meth:`reset` (within ``jitter``).
        measurement : array_like or mapping
            The measurements at ``t``.

        Returns
        -------
        ndarray
            The commands in the order of :attr:`commands`.
        """
        if self._s is None:
            raise OptionError("step before reset: call reset(t0, measurement) first")
        t = _checks.number("t", t)
        due = self._t0 + self.k * self.Ts
        if abs(t - due) > self.jitter * self.Ts + 1e-12 * max(1.0, abs(due)):
            raise OptionError(
                f"t = {t!r} s at sample {self.k}; allowed: {due!r} s (t0 + k Ts, Ts = {self.Ts:g} s): "
                "a sample was missed or repeated"
            )
        z = self.measurement(measurement)
        tk = due
        u = np.atleast_1d(np.asarray(self.controller.output(tk, z, self._s), dtype=float)).reshape(-1)
        if self.method == "euler":
            s_next = self._s + self.Ts * np.asarray(self.controller.derivative(tk, z, self._s), dtype=float)
        elif self.method == "rk4":
            s_next = held_rk4_step(self.controller, tk, z, self._s, self.Ts, self.substeps)
        else:
            s_next = np.asarray(self.controller.step(tk, z, self._s), dtype=float).reshape(self._s.shape)
        self._s = s_next
        self.k += 1
        return u
