"""Logs synthesised from a known crane: the true response, read through sensor models.

The true response is the crane's integrated with the classical Runge-Kutta scheme at a fraction of
the sample period (``substeps`` steps a sample), the input held over each sample; each channel is
then read as its :class:`~gantrylab.sim.sensors.Sensor` reads it (noise, then quantisation), with
the noise drawn from a seeded generator.
"""

from __future__ import annotations

import numpy as np

from gantrylab.sim.sensors import Sensor
from gantrylab.studies.identification.experiment import Experiment
from gantrylab.studies.identification.plant import IdPlant
from gantrylab.studies.identification.shooting import Dynamics, integrate_segments

__all__ = ["true_response", "read_sensors", "synthesise"]


def true_response(plant: IdPlant, values: dict, inputs: list, z0s: list, h: float, *, tau=None, substeps: int = 4):
    """The true states of several experiments (same length), shape (N, nw) each.

    Parameters
    ----------
    plant : IdPlant
    values : dict
        Parameter values that differ from the plant's.
    inputs : list of ndarray, shape (N, m)
        Each experiment's input, held over each sample.
    z0s : list of ndarray
        Each experiment's initial crane state.
    h : float
        The sample period [s].
    tau : float, optional
        A drive lag (the inputs are then its commands; it starts at rest).
    substeps : int
        Runge-Kutta steps per sample.
    """
    p = plant.values.copy()
    for k, v in values.items():
        p[plant.param_names.index(k)] = v
    dyn = Dynamics(plant, p, np.zeros(0, dtype=int), tau, False)
    U = np.stack(inputs, axis=-1)  # (N, m, E)
    N = U.shape[0]
    s0 = np.stack([np.concatenate([z, np.zeros(dyn.n_states - z.size)]) for z in z0s], axis=-1)
    fine = np.repeat(U[: N - 1], substeps, axis=0)
    w = integrate_segments(dyn, s0, fine, h / substeps, sensitivities=False)
    return [w[::substeps, :, e] for e in range(U.shape[2])]


def read_sensors(states: np.ndarray, names, channels, sensors: dict[str, Sensor], rng, *, grid=False) -> np.ndarray:
    r"""The readings of ``channels`` of the states (N, nz), each through its sensor, shape (N, c).

    With ``grid``, each quantiser's grid of counts lies at a sub-count offset :math:`\delta` from the
    channel's zero, drawn uniformly in :math:`[0, 1/c)` from ``rng`` (an encoder's zero is wherever
    the crane stood when it was reset): the reading is :math:`Q(z + \delta) - \delta`, whose error
    has the quantiser's mean and variance while it differs from one draw to the next.
    """
    out = np.empty((states.shape[0], len(channels)))
    for i, c in enumerate(channels):
        v = states[:, list(names).index(c)].copy()
        s = sensors.get(c)
        if s is not None:
            if s.noise > 0:
                v = v + s.noise * rng.standard_normal(v.size)
            if s.counts is not None:
                shift = rng.uniform(0.0, 1.0) / s.counts if grid else 0.0
                w = (v + shift) * s.counts
                v = (np.floor(w) if s.rounding == "floor" else np.floor(w + 0.5)) / s.counts - shift
        out[:, i] = v
    return out


def synthesise(plant: IdPlant, truth: list, inputs: list, t: np.ndarray, channels, sensors, seed: int, *, grid=False):
    """Experiments read from true responses (:func:`true_response`) with the noise of ``seed``.

    ``grid``: each experiment's quantisers at a grid offset of its own (:func:`read_sensors`).
    """
    rng = np.random.default_rng(seed)
    names = plant.state_names
    return [
        Experiment(
            t,
            u,
            read_sensors(z[:, : len(names)], names, channels, sensors, rng, grid=grid),
            tuple(channels),
            f"synthetic {e + 1}",
            dict(sensors),
        )
        for e, (z, u) in enumerate(zip(truth, inputs))
    ]
