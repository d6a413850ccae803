"""A logged experiment: sampled inputs and measured channels, and what is known of the sensors."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gantrylab.errors import OptionError
from gantrylab.sim.sensors import Sensor

__all__ = ["Experiment", "channel_sigma"]


@dataclass(frozen=True, eq=False)
class Experiment:
    """One experiment: inputs held over each sample, and measurements of some states.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times [s], uniformly spaced.
    u : ndarray, shape (N, m)
        The inputs (the drive's commands, or the forces without a drive lag), held from each
        sample to the next, in the plant's input order.
    y : ndarray, shape (N, c)
        The measured channels.
    channels : tuple of str
        The state measured by each column of ``y`` (e.g. ``("x", "theta")``).
    name : str
        Where it comes from (a file name).
    sensors : dict of str to Sensor
        What is known of a channel's sensor (noise, quantisation); a channel without one has its
        noise estimated from the residuals.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    channels: tuple[str, ...]
    name: str = ""
    sensors: dict[str, Sensor] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        u = np.asarray(self.u, dtype=float).reshape(t.size, -1)
        y = np.asarray(self.y, dtype=float).reshape(t.size, -1)
        if t.size < 3:
            raise OptionError(f"experiment {self.name!r} has {t.size} samples; allowed: at least 3")
        if y.shape[1] != len(self.channels):
            raise OptionError(f"experiment {self.name!r}: {y.shape[1]} measured columns for channels {self.channels}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "channels", tuple(self.channels))

    @property
    def period(self) -> float:
        """The sample period [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration(self) -> float:
        """The log's length [s]."""
        return float(self.t[-1] - self.t[0])


def channel_sigma(sensor: Sensor | None) -> tuple[float | None, float]:
    r"""A channel's known standard deviation of error and its mean, from its sensor.

    The error of a reading is the noise plus the quantisation error: variance
    :math:`\sigma^2 + \Delta^2/12` (:math:`\Delta` = 1 / counts), mean :math:`-\Delta/2` for a
    ``floor`` quantiser, 0 for ``round``.

    Returns
    -------
    (float or None, float)
        The standard deviation (None: unknown, or no sensor), and the mean error.
    """
    if sensor is None:
        return None, 0.0
    q = 0.0 if sensor.counts is None else 1.0 / sensor.counts
    var = sensor.noise**2 + q * q / 12.0
    bias = -q / 2.0 if sensor.rounding == "floor" else 0.0
    return (float(np.sqrt(var)) if var > 0 else None), bias
