r"""Coverage of the fit's standard errors: seeded trials on logs synthesised from a known crane.

A :class:`CoverageCase` is sized from the crane alone.  Its undamped natural frequencies (from the
stiffness block :math:`\partial\ddot q/\partial q` of the state Jacobian at the hanging rest,
:meth:`~.plant.IdPlant.derivatives`; a lightly damped sway oscillates near them, an overdamped one
such as the paper's crane's decays at their scale) set the band :math:`[f_\text{lo}, f_\text{hi}]`;
the log runs :data:`PERIODS` periods of the slowest mode, sampled :data:`SAMPLES_PER_PERIOD` times in
the fastest one.  Three experiments excite every input: two
multisines (:func:`~.design.multisine`, bands :math:`[0.3 f_\text{lo}, 2 f_\text{hi}]` and
:math:`[0.6 f_\text{lo}, 3 f_\text{hi}]`) and a pseudo-random binary sequence
(:func:`~.design.prbs`, held a quarter of the fastest period), each input's excitation on a band
shifted by 13 % from the previous input's; the inputs hold the crane at rest (a hoist's weight) plus
the excitation, scaled so that the largest sway of the true response is :data:`SWAY` rad.  The
sensors (:class:`~gantrylab.sim.sensors.Sensor`) read every coordinate: a translation by an encoder
of resolution :data:`RESOLUTION` of its range (``floor``, no noise), an angle by a sensor of that
resolution with Gaussian noise of one count (``round``).  Each trial draws each quantiser's grid
offset (:func:`~.synth.read_sensors` with ``grid``): with the true response the same in every trial,
a fixed grid would give every trial the same quantisation error, and the trials' scatter would
miss it.

:func:`run_trial` draws the sensors' noise of one seed, fits the free parameters from a start
10 % off the truth and returns :math:`z = (\hat\vartheta - \vartheta)/\mathrm{SE}`;
:func:`summarise` gives, per parameter, the share of trials with :math:`|z| < 3` (with its exact
binomial interval) and the ratio of the mean standard error to the estimates' standard deviation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gantrylab.errors import OptionError
from gantrylab.sim.sensors import Sensor
from gantrylab.studies.campaign.stats import pass_rate
from gantrylab.studies.identification.design import multisine, prbs
from gantrylab.studies.identification.fit import fit
from gantrylab.studies.identification.plant import IdPlant, plant_for
from gantrylab.studies.identification.synth import synthesise, true_response

__all__ = [
    "CoverageCase",
    "coverage_case",
    "mode_frequencies",
    "run_trial",
    "summarise",
    "FREE",
    "PERIODS",
    "SWAY",
    "RESOLUTION",
]

#: The parameters each preset's trials estimate.
FREE: dict[str, tuple[str, ...]] = {
    "paper": ("M", "l", "b1", "b2"),
    "light": ("M", "l", "b2", "m1"),
    "industrial": ("M", "l", "b2", "m1"),
    "ip02-pendulum": ("M_t", "b_t", "l", "b_1"),
    "inteco-3dcrane": ("M_b", "b_x", "M_t", "b_t"),
    "two-load": ("M_t", "l", "l_2", "m_p"),
}
#: The log's length in periods of the slowest oscillatory mode.
PERIODS = 10.0
#: Samples per period of the fastest mode (the rate is rounded up to a multiple of 10 Hz above 10 Hz).
SAMPLES_PER_PERIOD = 80.0
#: The largest sway angle of the true response [rad].
SWAY = 0.1
#: The sensors' resolution as a share of each coordinate's range over the experiments.
RESOLUTION = 1.0 / 2000.0
#: The start's relative error on every free parameter.
START_ERROR = 0.1


@dataclass(frozen=True, eq=False)
class CoverageCase:
    """One crane's synthetic experiments: the true responses, the sensors, the free parameters.

    Attributes
    ----------
    plant : IdPlant
    free : tuple of str
    truth : ndarray
        The free parameters' true values.
    t : ndarray
        Sample times [s].
    inputs : list of ndarray, shape (N, m)
    states : list of ndarray, shape (N, nw)
        The true responses.
    channels : tuple of str
    sensors : dict of str to Sensor
    frequencies : ndarray
        The oscillatory modes' frequencies [Hz].
    """

    plant: IdPlant
    free: tuple[str, ...]
    truth: np.ndarray
    t: np.ndarray
    inputs: list
    states: list
    channels: tuple[str, ...]
    sensors: dict = field(default_factory=dict)
    frequencies: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _rest(plant: IdPlant) -> tuple[np.ndarray, np.ndarray]:
    """The hanging rest: its state and the inputs holding it (least squares on the accelerations)."""
    z = np.zeros((2 * plant.n, 1))
    for k, v in plant.crane_state_defaults.items():
        z[plant.state_names.index(k)] = v
    u = np.zeros((plant.m, 1))
    zdot, _, du, _ = plant.derivatives(z, u, plant.values, np.zeros(0, dtype=int))
    if plant.m:
        u[:, 0] = np.linalg.lstsq(du[plant.qd_idx, :, 0], -zdot[plant.qd_idx, 0], rcond=None)[0]
    return z[:, 0], u[:, 0]


def mode_frequencies(plant: IdPlant) -> np.ndarray:
    """The undamped natural frequencies [Hz] of the crane at the hanging rest (the nonzero ones), ascending."""
    z, u = _rest(plant)
    _, dz, _, _ = plant.derivatives(z[:, None], u[:, None], plant.values, np.zeros(0, dtype=int))
    stiffness = -dz[plant.qd_idx[:, None], plant.q_idx[None, :], 0]
    ev = np.linalg.eigvals(stiffness)
    ev = ev.real[(np.abs(ev.imag) < 1e-9 * (1 + np.abs(ev.real))) & (ev.real > 1e-9)]
    return np.sort(np.sqrt(ev) / (2 * math.pi))


def coverage_case(
    crane: str | IdPlant, free=None, *, periods: float = PERIODS, encoder_noise: float = 0.0
) -> CoverageCase:
    """The synthetic experiments of a crane (module notes); ``free`` defaults to :data:`FREE`.

    ``encoder_noise`` gives the translations' encoders a Gaussian noise of that many counts (0: none,
    the default; a diagnosis of how far a noise-free encoder's error is from white).
    """
    plant = crane if isinstance(crane, IdPlant) else plant_for(crane)
    if free is None:
        if plant.name not in FREE:
            raise OptionError(f"crane {plant.name!r} has no default free parameters; allowed: {', '.join(FREE)}")
        free = FREE[plant.name]
    f = mode_frequencies(plant)
    if f.size == 0:
        raise OptionError(f"crane {plant.name!r} has no natural frequency to size its experiments by")
    f_lo, f_hi = float(f[0]), float(f[-1])
    rate = SAMPLES_PER_PERIOD * f_hi
    rate = 10.0 * math.ceil(rate / 10.0) if rate > 10 else rate
    duration = periods / f_lo
    z0, u0 = _rest(plant)
    shapes = []
    for kind in range(3):
        cols = []
        for j in range(plant.m):
            s = 1.13**j
            if kind < 2:
                lo, hi = ((0.3 * f_lo, 2 * f_hi), (0.6 * f_lo, 3 * f_hi))[kind]
                hi = min(hi * s, 0.45 * rate)
                cols.append(multisine(duration, rate, (lo * s, hi), 1.0, lines=12)[1])
            else:
                hold = max(1, round(rate / (4 * f_hi) * s))
                cols.append(prbs(duration, rate, hold, 1.0, seed=7 + 31 * j)[1])
        shapes.append(np.column_stack(cols) if cols else np.zeros((int(round(duration * rate)) + 1, 0)))
    h = 1.0 / rate
    angles = [i for i, c in enumerate(plant.state_names) if c in plant.coordinates and _is_angle(plant, c)]
    inputs = []
    for shape in shapes:
        unit = true_response(plant, {}, [u0 + shape], [z0], h, substeps=2)[0]  # response to a unit excitation
        peak = max(float(np.max(np.abs(unit[:, angles]))), 1e-12) if angles else 1.0
        gain = SWAY / peak
        for _ in range(3):  # the response is nearly linear in the gain: a few corrections
            trial = true_response(plant, {}, [u0 + gain * shape], [z0], h, substeps=2)[0]
            peak = float(np.max(np.abs(trial[:, angles]))) if angles else SWAY
            gain *= SWAY / peak
        inputs.append(u0 + gain * shape)
    states = true_response(plant, {}, inputs, [z0] * 3, h, substeps=4)
    t = np.arange(inputs[0].shape[0]) * h
    channels = plant.coordinates
    sensors = {}
    for c in channels:
        i = plant.state_names.index(c)
        span = max(float(np.ptp(np.concatenate([s[:, i] for s in states]))), 1e-12)
        counts = 1.0 / (RESOLUTION * span)
        if _is_angle(plant, c):
            sensors[c] = Sensor(counts=counts, noise=RESOLUTION * span, rounding="round")
        else:
            sensors[c] = Sensor(counts=counts, noise=encoder_noise / counts)
    truth = np.array([plant.values[plant.param_names.index(n)] for n in free])
    return CoverageCase(plant, tuple(free), truth, t, inputs, states, tuple(channels), sensors, f)


def _is_angle(plant: IdPlant, name: str) -> bool:
    return plant.units.get(name) == "rad"


def run_trial(case: CoverageCase, seed: int, *, segment: int = 10) -> dict:
    """One seeded trial: the fit of ``case.free`` on the sensors' readings of ``seed``.

    Returns
    -------
    dict
        ``estimates``, ``standard_errors``, ``z`` (arrays in the order of ``case.free``),
        ``converged``, ``iterations``, ``residual_variance``.
    """
    exps = synthesise(case.plant, case.states, case.inputs, case.t, case.channels, case.sensors, seed, grid=True)
    start = {}
    for n, v in zip(case.free, case.truth):
        lo, hi = case.plant.bounds(n)
        start[n] = float(min(max(v * (1 + START_ERROR), lo), hi))
    res = fit(case.plant, exps, case.free, start=start, segment=segment)
    return {
        "estimates": res.estimates.copy(),
        "standard_errors": res.standard_errors.copy(),
        "z": (res.estimates - case.truth) / res.standard_errors,
        "converged": bool(res.converged),
        "iterations": int(res.iterations),
        "residual_variance": float(res.residual_variance),
    }


def summarise(free, truth, trials: list[dict], *, bound: float = 3.0) -> dict:
    """Coverage figures of trials: per parameter and jointly, the share within ``bound`` standard errors.

    Returns
    -------
    dict
        ``trials``, ``converged``, ``joint`` (every parameter within the bound: share, low, high),
        and per parameter (``parameters``): ``truth``, ``within`` (share, low, high; exact 95 %
        interval), ``mean_z``, ``scatter`` (the estimates' standard deviation), ``mean_se``,
        ``se_over_scatter``, ``z_std``.
    """
    Z = np.array([t["z"] for t in trials])
    E = np.array([t["estimates"] for t in trials])
    S = np.array([t["standard_errors"] for t in trials])
    inside = np.abs(Z) < bound
    out = {
        "trials": len(trials),
        "converged": int(sum(t["converged"] for t in trials)),
        "joint": pass_rate(np.all(inside, axis=1)).as_dict(),
        "all_estimates": pass_rate(inside.reshape(-1)).as_dict(),
        "parameters": {},
    }
    for k, n in enumerate(free):
        scatter = float(np.std(E[:, k], ddof=1)) if len(trials) > 1 else math.nan
        out["parameters"][n] = {
            "truth": float(truth[k]),
            "within": pass_rate(inside[:, k]).as_dict(),
            "mean_z": float(np.mean(Z[:, k])),
            "z_std": float(np.std(Z[:, k], ddof=1)) if len(trials) > 1 else math.nan,
            "scatter": scatter,
            "mean_se": float(np.mean(S[:, k])),
            "se_over_scatter": float(np.mean(S[:, k]) / scatter) if scatter > 0 else math.nan,
        }
    return out
