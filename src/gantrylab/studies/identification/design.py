r"""Experiment design: excitation signals within a drive's limits, and the standard errors they promise.

:func:`multisine` sums sines on a band of frequencies with Schroeder's phases (a low crest factor),
scaled to the drive's force limit; :func:`prbs` is a pseudo-random binary sequence of a maximum-length
shift register.  :func:`predicted_errors` simulates the crane under a candidate excitation and
returns the standard errors a fit of the chosen parameters would have, from the Gauss-Newton
covariance with the sensors' known error variance, before any experiment is run.
"""

from __future__ import annotations

import math

import numpy as np

from gantrylab.errors import OptionError
from gantrylab.studies.identification.experiment import Experiment, channel_sigma
from gantrylab.studies.identification.plant import IdPlant

__all__ = ["multisine", "prbs", "predicted_errors"]


def multisine(duration: float, rate: float, band: tuple[float, float], amplitude: float, *, lines: int = 12):
    r"""A multisine of ``lines`` equal sines on ``band`` [Hz], peak ``amplitude``, sampled at ``rate``.

    .. math:: u(t) = a \sum_{k=1}^{n} \cos(2\pi f_k t + \phi_k), \qquad
              \phi_k = -\pi k (k - 1)/n \ \ \text{(Schroeder)},

    the frequencies :math:`f_k` spread evenly over the band on multiples of :math:`1/T`, and
    :math:`a` chosen so that :math:`\max|u| = ` ``amplitude``.

    Returns
    -------
    (ndarray, ndarray)
        Times [s] and the signal, shape (N,).
    """
    lo, hi = band
    if not (0 < lo < hi < rate / 2):
        raise OptionError(f"band = {band!r} is invalid; allowed: 0 < low < high < rate / 2 = {rate / 2:g} Hz")
    t = np.arange(int(round(duration * rate)) + 1) / rate
    base = 1.0 / duration
    ks = np.unique(np.round(np.linspace(lo, hi, lines) / base).astype(int))
    ks = ks[ks > 0]
    n = ks.size
    phase = -math.pi * np.arange(1, n + 1) * np.arange(n) / n
    u = np.sum(np.cos(2 * math.pi * ks[:, None] * base * t[None, :] + phase[:, None]), axis=0)
    return t, amplitude * u / np.max(np.abs(u))


def prbs(duration: float, rate: float, hold: int, amplitude: float, *, seed: int = 1):
    """A pseudo-random binary sequence of ``±amplitude``, each value held ``hold`` samples (a 10-bit LFSR).

    Returns
    -------
    (ndarray, ndarray)
        Times [s] and the signal, shape (N,).
    """
    N = int(round(duration * rate)) + 1
    state = (seed % 1023) or 1
    bits = []
    while len(bits) * hold < N:
        bit = ((state >> 9) ^ (state >> 6)) & 1
        state = ((state << 1) | bit) & 0x3FF
        bits.append(bit)
    u = np.repeat(np.array(bits) * 2.0 - 1.0, hold)[:N]
    return np.arange(N) / rate, amplitude * u


def predicted_errors(plant: IdPlant, inputs: list, h: float, free, channels, sensors, *, tau=None, segment=10):
    """The standard errors a fit of ``free`` would have on experiments with ``inputs`` (from rest).

    Parameters
    ----------
    plant : IdPlant
        The crane, at the values the experiment is expected to meet.
    inputs : list of ndarray, shape (N, m)
        Each planned experiment's input.
    h : float
        The sample period [s].
    free : sequence of str
        The parameters to identify.
    channels : sequence of str
        The measured states.
    sensors : dict of str to Sensor
        The sensors (their noise and quantisation set the weights; every channel needs one).

    Returns
    -------
    dict of str to float
        The predicted standard error of each free parameter.
    """
    from gantrylab.studies.identification.fit import fit
    from gantrylab.studies.identification.synth import true_response

    for c in channels:
        if channel_sigma(sensors.get(c))[0] is None:
            raise OptionError(f"channel {c!r} has no sensor with noise or quantisation; its error is needed")
    nz = 2 * plant.n
    z0 = np.zeros(nz)
    for k, v in plant.crane_state_defaults.items():
        z0[plant.state_names.index(k)] = v
    truth = true_response(plant, {}, inputs, [z0] * len(inputs), h, tau=tau, substeps=1)
    t = np.arange(inputs[0].shape[0]) * h
    names = plant.state_names
    exps = [
        Experiment(t, u, z[:, [names.index(c) for c in channels]], tuple(channels), f"planned {i + 1}", dict(sensors))
        for i, (z, u) in enumerate(zip(truth, inputs))
    ]
    res = fit(plant, exps, free, tau=tau, segment=segment, max_iter=0, initial=truth, unit_variance=True)
    return dict(zip(res.names, map(float, res.standard_errors)))
