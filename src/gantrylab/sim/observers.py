r"""Observers meet the loop: their measurement models from the sensors, a noisy plant, their consistency.

The filters of :mod:`gantrylab.control.estimation` take plain noise
covariances (the control layer knows no sensor); this module makes them from
the loop's objects and judges the filters on the loop's runs:

- :func:`readings` turns the :class:`~gantrylab.sim.sensors.Sensor` of each
  measured channel into a :class:`~gantrylab.control.estimation.Reading`: the
  variance :math:`\sigma^2 + q^2/12` of its noise and quantisation (step
  :math:`q = 1/c`, the error of a reading uniform over a count), the offset
  :math:`-q/2` of an encoder that counts down (``floor``), its period as a
  whole number of samples; a delayed sensor is refused (latency is not
  modelled), and so is a derived velocity (a difference of another reading,
  correlated with it);
- :class:`ForceNoise` is a crane with a random force added on its inputs, a
  plant for :func:`gantrylab.sim.loop.run_loop`: the truth of a run whose
  process noise is known;
- :func:`nees` forms the normalised estimation error squared of a run of an
  :class:`~gantrylab.control.observed.ObservedController` from its recorded
  predictions and covariances against the true state.

:class:`ForceNoise`'s force is a sequence of independent normal values
:math:`w_j` of standard deviation :math:`\sigma` at :math:`t_0 + j\,\delta`,
interpolated linearly (continuous, so the loop's RK4 steps need no cut).  Over
a time :math:`T` its integral is a sum of :math:`T/\delta` values each weighted
:math:`\delta`, of variance :math:`\sigma^2\delta\,T`: at the frequencies well
below :math:`1/\delta` (the sway's, when :math:`\delta` is a control period) it
is white noise of spectral density :math:`S = \sigma^2\delta` [N²·s]
(:attr:`ForceNoise.density`), what a filter takes as ``input_noise``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gantrylab import _checks
from gantrylab.control.estimation import Reading, nees_band
from gantrylab.control.observed import ObservedController
from gantrylab.errors import OptionError
from gantrylab.model.family.numeric import MemberModel
from gantrylab.model.numeric import NumericModel
from gantrylab.sim.loop import _Plant
from gantrylab.sim.sensors import Difference, Sensor, Sensors

__all__ = ["readings", "ForceNoise", "nees"]


def readings(sensors: Sensors, channels: Sequence[str], Ts: float) -> tuple[Reading, ...]:
    """The filter's readings of ``channels`` from the loop's sensors (module notes).

    Parameters
    ----------
    sensors : Sensors
        The loop's sensors; each channel in ``channels`` must have a Sensor.
    channels : sequence of str
        The channels the filter reads, in order.
    Ts : float
        The controller's period [s].

    Returns
    -------
    tuple of Reading

    Raises
    ------
    OptionError
        For a channel without a Sensor, a derived velocity, a delayed sensor, or a
        sensor period that is not a whole number of control periods.

    Examples
    --------
    >>> r = readings(Sensors({"x": Sensor(counts=1e4)}), ["x"], 0.01)
    >>> r[0].offset, round(r[0].variance / (1e-4**2 / 12), 12)
    (-5e-05, 1.0)
    """
    if not isinstance(sensors, Sensors):
        raise OptionError(f"sensors is a {type(sensors).__name__}; allowed: Sensors")
    Ts = _checks.positive("Ts", Ts, unit="s", words=_checks.RANGE)
    out = []
    for name in channels:
        s = sensors.channels.get(name)
        if s is None:
            raise OptionError(f"channel {name!r} has no Sensor (a perfect reading); allowed: {_with(sensors)}")
        if isinstance(s, Difference):
            raise OptionError(
                f"channel {name!r} is a Difference of {s.of!r}; allowed: a channel with a Sensor (the filter "
                "derives velocities itself)"
            )
        if s.delay:
            raise OptionError(f"sensor {name!r} delay = {s.delay}; allowed: 0 (the filters do not model latency)")
        q = 0.0 if s.counts is None else 1.0 / s.counts
        variance = s.noise**2 + q**2 / 12
        if variance <= 0:
            raise OptionError(
                f"sensor {name!r} has neither noise nor counts (a perfect reading); allowed: noise > 0 or counts"
            )
        every = 1
        if s.period is not None:
            every = round(s.period / Ts)
            if every < 1 or abs(every * Ts - s.period) > 1e-9 * s.period:
                raise OptionError(
                    f"sensor {name!r} period = {s.period:g} s; allowed: a whole number of control periods ({Ts:g} s)"
                )
        offset = -q / 2 if s.rounding == "floor" else 0.0
        out.append(Reading(name, variance, offset, every))
    return tuple(out)


def _with(sensors: Sensors) -> str:
    have = [n for n, s in sensors.channels.items() if isinstance(s, Sensor)]
    return "a channel with a Sensor (" + (", ".join(have) or "none") + ")"


class ForceNoise:
    """A crane with a seeded random force on each input: a plant for :func:`~gantrylab.sim.loop.run_loop`.

    The loop does not know this plant's rest: give it ``z0``.

    Parameters
    ----------
    model : NumericModel or MemberModel
        The crane.
    std : float or sequence of float
        Standard deviation of the force's values [N] (one per input, or one for all), >= 0.
    step : float
        Their spacing :math:`\\delta` [s], > 0 (the control period).
    duration : float
        The length of the record [s] from ``t0``, > 0 (the run's).
    seed : int
        Seed of the values, >= 0.
    t0 : float
        Start of the record [s].

    Attributes
    ----------
    density : ndarray
        The force's spectral density on each input, :math:`\\sigma^2\\delta` [N²·s]
        (module notes): what a filter takes as ``input_noise``.
    """

    def __init__(self, model, std, step: float, duration: float, seed: int, t0: float = 0.0) -> None:
        if not isinstance(model, NumericModel | MemberModel):
            raise OptionError(f"model is a {type(model).__name__}; allowed: a NumericModel or a MemberModel")
        self.model = model
        self.state_names = tuple(model.state_names)
        self.input_names = tuple(model.input_names)
        m = len(self.input_names)
        sd = np.array(std, dtype=float).reshape(-1) if np.ndim(std) <= 1 else np.full(0, np.nan)
        if sd.size == 1:
            sd = np.full(m, sd[0])
        if sd.shape != (m,) or not np.all(np.isfinite(sd)) or np.any(sd < 0):
            raise OptionError(f"std = {_checks.show(std)} is invalid; allowed: {m} standard deviations >= 0 [N]")
        self.std = sd
        self.step = _checks.positive("step", step, unit="s", words=_checks.RANGE)
        duration = _checks.positive("duration", duration, unit="s", words=_checks.RANGE)
        self.seed = _checks.integer("seed", seed, 0)
        self.t0 = _checks.number("t0", t0)
        count = math.ceil(duration / self.step) + 2
        self._w = np.random.default_rng(self.seed).standard_normal((count, m)) * sd
        self.density = sd**2 * self.step
        self._plant = _Plant(model)  # the loop's own view of the crane: its units, rhs and drive velocities
        self.state_units = tuple(self._plant.state_units[n] for n in self.state_names)
        self.input_units = tuple(self._plant.input_units)
        self._end = (count - 1) * self.step

    def force(self, t: float) -> np.ndarray:
        """The random force on each input at ``t`` [N] (linear between the values).

        Parameters
        ----------
        t : float
            Time [s], inside the record.

        Raises
        ------
        OptionError
            For a time outside the record.
        """
        if not 0.0 <= t - self.t0 <= self._end:
            raise OptionError(
                f"t = {t:g} s is outside the random force's record; allowed: {self.t0:g} to "
                f"{self.t0 + self._end:g} s (give ForceNoise the run's duration)"
            )
        s = (t - self.t0) / self.step
        j = min(max(int(math.floor(s)), 0), len(self._w) - 2)
        a = s - j
        return (1 - a) * self._w[j] + a * self._w[j + 1]

    def rhs(self, t, z, u):
        """dz/dt with the random force added to the inputs ``u``."""
        return self._plant.rhs(t, z, np.asarray(u, dtype=float) + self.force(t))

    def input_velocity(self, z):
        """The velocities conjugate to the inputs, :math:`B(q)^T\\dot q`."""
        return self._plant.velocity(np.asarray(z, dtype=float))


def nees(result, controller: ObservedController, probability: float = 0.95, channels=None) -> dict:
    r"""The normalised estimation error squared of a run, sample by sample, with its chi-square band.

    :math:`\epsilon_k = (z_k - \hat z_k^-)^T (P_k^-)^{-1} (z_k - \hat z_k^-)` with
    :math:`z_k` the true state, :math:`\hat z_k^-` and :math:`P_k^-` the filter's
    prediction for sample :math:`k` and its covariance (the controller's recorded
    state), over the full state of :math:`N` entries or over the ``channels`` given
    (the error of those entries against their block of :math:`P_k^-`): each is
    :math:`\chi^2_N` for a consistent filter (:math:`N` the entries used), so about
    ``probability`` of them fall in the two-sided band
    (:func:`~gantrylab.control.estimation.nees_band` with one run).

    Parameters
    ----------
    result : SimResult
        A run of ``controller`` (:func:`~gantrylab.sim.loop.run_loop`).
    controller : ObservedController
        The controller of the run.
    probability : float
        The band's probability (default 0.95).
    channels : sequence of str, optional
        The state channels judged (default: all), e.g. ``("theta", "theta_dot")``
        for the sway alone.

    Returns
    -------
    dict
        ``t`` (the samples after the first), ``nees``, ``band`` (lo, hi), ``inside`` (the
        fraction of samples in the band), ``dof``, and ``error`` and ``std`` (shape
        (N, K): the prediction's error and its standard deviations, all N states).
    """
    if not isinstance(controller, ObservedController):
        raise OptionError(f"controller is a {type(controller).__name__}; allowed: an ObservedController")
    names = controller.observer.state_names
    missing = [n for n in (*names, f"{names[0]}_hat") if n not in result.names]
    if missing:
        raise OptionError(f"result has no {', '.join(missing)}; allowed: a run of this controller")
    Z = np.array([result[n] for n in names])
    S = np.array([result[n] for n in controller.state_names[: 1 + len(names) + controller._nP]])
    if channels is None:
        use = np.arange(len(names))
    else:
        chosen = [channels] if isinstance(channels, str) else list(channels)
        bad = [c for c in chosen if c not in names]
        if bad or not chosen or len(set(chosen)) != len(chosen):
            raise OptionError(
                f"channels = {_checks.show(channels)} is invalid; allowed: distinct state channels ({', '.join(names)})"
            )
        use = np.array([names.index(c) for c in chosen])
    E = Z - S[1 : 1 + len(names)]
    K = Z.shape[1]
    eps = np.empty(K)
    std = np.empty_like(E)
    for k in range(K):
        P = controller.covariance(S[:, k])
        e = E[use, k]
        eps[k] = float(e @ np.linalg.solve(P[np.ix_(use, use)], e))
        std[:, k] = np.sqrt(np.diag(P))
    eps, E, std = eps[1:], E[:, 1:], std[:, 1:]  # the first prediction is the user's guess
    lo, hi = nees_band(use.size, 1, probability)
    return {
        "t": np.asarray(result.t)[1:],
        "nees": eps,
        "band": (lo, hi),
        "inside": float(np.mean((eps >= lo) & (eps <= hi))),
        "dof": int(use.size),
        "error": E,
        "std": std,
    }
