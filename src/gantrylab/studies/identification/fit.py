r"""Output-error identification by multiple shooting, with the Gauss-Newton covariance.

The unknowns are the free parameters :math:`\vartheta` (the crane's, the drive lag
``tau``, sensor offsets ``offset.NAME``) and the initial state :math:`s_k` of every shooting
segment (:mod:`.shooting`).  The fit minimises the weighted output error

.. math::

    \sum_{e,j,c} \Big(\frac{y_{ejc} - \hat y_c(t_{ej}; s, \vartheta)}{\sigma_c}\Big)^2
    \quad\text{subject to}\quad s_{k+1} = \varphi(s_k, \vartheta)

(the continuity of the segments of each experiment) by a constrained Gauss-Newton method with
condensing: each iteration linearises the segments, eliminates the continuity conditions by the
chain of segment sensitivities, so that the step solves a least-squares problem in
:math:`\vartheta` and the first state of each experiment only, with Levenberg-Marquardt damping
(:func:`numpy.linalg.lstsq`).  The segments start from the measured data, which keeps the
iterations away from the local minima of a long, lightly damped log.

At the solution the segments join and the condensed Jacobian :math:`J` is the Jacobian of a
single simulation per experiment; the covariance of the estimates is
:math:`s^2 (J^T J)^{-1}`, :math:`s^2` the residual variance
:math:`\lVert r\rVert^2/(N - p)`.  A channel's weight :math:`1/\sigma_c` is that of its sensor
(noise and quantisation, :func:`~.experiment.channel_sigma`), or else estimated from the residuals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gantrylab.errors import OptionError, SimulationError
from gantrylab.studies.identification.experiment import Experiment, channel_sigma
from gantrylab.studies.identification.plant import DRIVE_LAG, IdPlant
from gantrylab.studies.identification.shooting import Dynamics, integrate_segments

__all__ = ["fit", "FitResult", "OFFSET"]

#: The prefix of a sensor offset among the free parameters (``offset.theta``).
OFFSET = "offset."


@dataclass(frozen=True, eq=False)
class FitResult:
    """The estimates, their standard errors and correlations, and the fit of every experiment.

    Attributes
    ----------
    names : tuple of str
        The free parameters.
    estimates, standard_errors : ndarray
        Their values and standard errors (SI).
    correlation, covariance : ndarray
        Their correlation and covariance matrices.
    start : ndarray
        The starting values.
    values : dict of str to float
        Every model parameter after the fit (the free ones estimated, the others as given).
    tau : float or None
        The drive lag after the fit (None without a drive lag).
    offsets : dict of str to float
        The sensor offsets after the fit.
    sigma : dict of str to float
        The standard deviation of each channel's error the weights used.
    residual_variance : float
        :math:`s^2`, the weighted residual sum of squares over the degrees of freedom.
    predicted : list of ndarray
        The model's output for each experiment, shape (N, c).
    initial_states : list of ndarray
        The estimated initial state of each experiment.
    iterations : int
    converged : bool
    message : str
    experiments : list of Experiment
    plant : IdPlant
    """

    names: tuple[str, ...]
    estimates: np.ndarray
    standard_errors: np.ndarray
    correlation: np.ndarray
    covariance: np.ndarray
    start: np.ndarray
    values: dict[str, float]
    tau: float | None
    offsets: dict[str, float]
    sigma: dict[str, float]
    residual_variance: float
    predicted: list
    initial_states: list
    iterations: int
    converged: bool
    message: str
    experiments: list = field(repr=False, default_factory=list)
    plant: IdPlant | None = field(repr=False, default=None)
    delay: int = 0

    def residuals(self, i: int) -> np.ndarray:
        """Measured minus predicted of experiment ``i``, shape (N, c)."""
        return self.experiments[i].y - self.predicted[i]

    def table(self) -> list[dict]:
        """One row per free parameter: name, start, estimate, standard error, unit."""
        rows = []
        for k, name in enumerate(self.names):
            rows.append(
                {
                    "name": name,
                    "start": float(self.start[k]),
                    "estimate": float(self.estimates[k]),
                    "standard_error": float(self.standard_errors[k]),
                    "unit": _unit(self.plant, name, self.experiments),
                }
            )
        return rows

    def crane_changes(self) -> dict[str, float]:
        """The estimated crane parameters (free model parameters only)."""
        return {n: float(v) for n, v in zip(self.names, self.estimates) if n in self.plant.param_names}


def _unit(plant: IdPlant, name: str, experiments) -> str:
    if name == DRIVE_LAG:
        return "s"
    if name.startswith(OFFSET):
        return plant.units.get(name[len(OFFSET) :], "")
    return plant.unit(name)


def _check_free(plant: IdPlant, free, channels) -> None:
    allowed = [*plant.param_names, DRIVE_LAG, *(OFFSET + c for c in channels)]
    for name in free:
        if name not in allowed:
            raise OptionError(f"--free {name!r} is not a parameter of {plant.name!r}; allowed: {', '.join(allowed)}")
    if len(set(free)) != len(free):
        raise OptionError(f"--free names a parameter twice: {', '.join(free)}")


@dataclass
class _Layout:
    """The segments of every experiment, laid side by side (the trailing axis ``K``)."""

    L: int
    first: list  # index of each experiment's first segment
    exp_of: np.ndarray  # (K,) experiment of each segment
    start: np.ndarray  # (K,) first sample of each segment
    U: np.ndarray  # (L, m, K)
    Y: np.ndarray  # (L + 1, c, K)
    mask: np.ndarray  # (L + 1, K)
    h: np.ndarray  # (K,)
    follows: np.ndarray  # (K,) bool: segment k + 1 continues segment k


def _layout(experiments: list[Experiment], L: int, delay: int, m: int) -> _Layout:
    segs_u, segs_y, masks, hs, exp_of, starts, first, follows = [], [], [], [], [], [], [], []
    for e, ex in enumerate(experiments):
        N = ex.t.size
        u = ex.u
        if delay:
            u = np.concatenate([np.repeat(u[:1], delay, axis=0), u[:-delay]])
        nseg = max(1, math.ceil((N - 1) / L))
        first.append(len(exp_of))
        for k in range(nseg):
            a = k * L
            idx = np.minimum(np.arange(a, a + L + 1), N - 1)
            segs_u.append(u[idx[:L]])
            segs_y.append(ex.y[idx])
            last = k == nseg - 1
            top = min(L, N - 1 - a) if last else L - 1
            mk = np.zeros(L + 1, bool)
            mk[: top + 1] = True
            masks.append(mk)
            hs.append(ex.period)
            exp_of.append(e)
            starts.append(a)
            follows.append(not last)
    return _Layout(
        L,
        first,
        np.array(exp_of),
        np.array(starts),
        np.moveaxis(np.array(segs_u), 0, -1).reshape(L, m, -1),
        np.moveaxis(np.array(segs_y), 0, -1),
        np.array(masks).T,
        np.array(hs),
        np.array(follows),
    )


def _slope(y: np.ndarray, h: float, half: int = 4) -> np.ndarray:
    """The local slope of ``y``: a least-squares line over ``2 half + 1`` samples (fewer at the ends)."""
    n = y.size
    out = np.empty(n)
    k = np.arange(-half, half + 1)
    if n > 2 * half:
        out[half : n - half] = np.convolve(y, k[::-1] / (h * np.sum(k * k)), mode="valid")
    for j in (*range(min(half, n)), *range(max(half, n - half), n)):
        a, b = max(0, j - half), min(n, j + half + 1)
        tt = np.arange(a, b) * h
        out[j] = np.polyfit(tt, y[a:b], 1)[0] if b - a > 1 else 0.0
    return out


def _initial_states(plant, dyn, experiments, lay, offsets, bias, tau) -> np.ndarray:
    """Each segment's initial state from the data: measured positions, their slopes, the lagged input."""
    nz = 2 * plant.n
    nw = dyn.n_states
    s0 = np.zeros((nw, lay.exp_of.size))
    for e, ex in enumerate(experiments):
        ks = np.flatnonzero(lay.exp_of == e)
        at = lay.start[ks]
        full = np.zeros((ex.t.size, nz))
        for i, name in enumerate(plant.state_names):
            if name in ex.channels:
                c = ex.channels.index(name)
                full[:, i] = ex.y[:, c] - offsets.get(name, 0.0) - bias[c]
            elif name.endswith("_dot") and name[:-4] in ex.channels:
                c = ex.channels.index(name[:-4])
                full[:, i] = _slope(ex.y[:, c], ex.period)
            elif name in plant.crane_state_defaults:
                full[:, i] = plant.crane_state_defaults[name]
        s0[:nz, ks] = full[at].T
        if tau is not None:
            a = math.exp(-ex.period / tau)
            force = np.zeros_like(ex.u)
            for j in range(1, ex.t.size):
                force[j] = a * force[j - 1] + (1 - a) * ex.u[j - 1]
            s0[nz:, ks] = force[at].T
    return s0


def fit(
    plant: IdPlant,
    experiments: list[Experiment],
    free,
    *,
    start: dict | None = None,
    tau: float | None = None,
    priors: dict | None = None,
    segment: int = 10,
    delay: int = 0,
    max_iter: int = 60,
    initial: list | None = None,
    unit_variance: bool = False,
) -> FitResult:
    r"""Estimate the free parameters of a crane from its logged experiments.

    Parameters
    ----------
    plant : IdPlant
        The crane (its nominal values are the start and the fixed values).
    experiments : list of Experiment
        The logs; every one measures the same channels.
    free : sequence of str
        The parameters to estimate: the model's (``plant.param_names``), ``tau`` (the drive lag;
        needs ``tau``), ``offset.NAME`` (a constant offset of a measured channel).
    start : dict, optional
        Starting values of some free parameters (default: the plant's values, 0 for offsets).
    tau : float, optional
        The drive lag's time constant [s] (fixed, or the start of a free ``tau``); None: the log's
        input is the force itself.
    priors : dict of str to float, optional
        A Gaussian prior's standard deviation for some free parameters, centred on the start.
    segment : int, default 10
        Samples per shooting segment (>= 1); a segment as long as the log is single shooting.
    delay : int, default 0
        The input's delay in samples (>= 0).
    max_iter : int, default 60
        Largest number of Gauss-Newton iterations.
    initial : list of ndarray, optional
        Each experiment's integrated state at every sample, shape (N, nw), for the segments' start
        (default: from the data).
    unit_variance : bool, default False
        Scale the covariance with the channels' known error variance instead of the residuals'
        (the prediction of an experiment design).

    Returns
    -------
    FitResult

    Raises
    ------
    OptionError
        On an unknown free parameter, a channel that is no state, inputs that do not match.
    SimulationError
        If the model's integration leaves finite numbers.
    """
    free = tuple(free)
    if not experiments:
        raise OptionError("no experiments; allowed: at least one log")
    channels = experiments[0].channels
    for ex in experiments:
        if ex.channels != channels:
            raise OptionError(f"experiment {ex.name!r} measures {ex.channels}; the first measures {channels}")
        if ex.u.shape[1] != plant.m:
            raise OptionError(
                f"experiment {ex.name!r} has {ex.u.shape[1]} inputs; {plant.name!r} has {', '.join(plant.input_names)}"
            )
    for c in channels:
        if c not in plant.state_names:
            raise OptionError(
                f"channel {c!r} is not a state of {plant.name!r}; allowed: {', '.join(plant.state_names)}"
            )
    _check_free(plant, free, channels)
    if DRIVE_LAG in free and tau is None:
        raise OptionError("--free tau needs a drive lag: give its starting value (--lag SECONDS)")
    if tau is not None and not (math.isfinite(tau) and tau > 0):
        raise OptionError(f"tau = {tau!r} is invalid; allowed: a drive lag > 0 [s]")
    start = dict(start or {})
    priors = dict(priors or {})

    model_free = [n for n in free if n in plant.param_names]
    free_idx = np.array([plant.param_names.index(n) for n in model_free], dtype=int)
    tau_free = DRIVE_LAG in free
    off_names = [n for n in free if n.startswith(OFFSET)]
    order = [*model_free, *([DRIVE_LAG] if tau_free else []), *off_names]  # the layout of theta
    p = plant.values.copy()
    for n in model_free:
        if n in start:
            p[plant.param_names.index(n)] = float(start[n])
    theta0 = np.array(
        [
            p[plant.param_names.index(n)] if n in plant.param_names else (tau if n == DRIVE_LAG else start.get(n, 0.0))
            for n in order
        ],
        dtype=float,
    )
    lo = np.array(
        [plant.bounds(n)[0] if n in plant.param_names else (1e-6 if n == DRIVE_LAG else -np.inf) for n in order]
    )
    hi = np.array([plant.bounds(n)[1] if n in plant.param_names else np.inf for n in order])
    n_dyn = len(model_free) + (1 if tau_free else 0)
    n_th = len(order)

    ch_idx = np.array([plant.state_names.index(c) for c in channels])
    nc = len(channels)
    known = [channel_sigma(experiments[0].sensors.get(c)) for c in channels]
    bias = np.array([b for _, b in known])
    sig_known = [s for s, _ in known]
    sigma = np.array(
        [
            s if s is not None else max(1e-3 * np.ptp(np.concatenate([e.y[:, i] for e in experiments])), 1e-12)
            for i, s in enumerate(sig_known)
        ]
    )

    L = max(1, int(segment))
    lay = _layout(experiments, L, int(delay), plant.m)
    K = lay.exp_of.size
    E = len(experiments)

    def unpack(theta):
        pp = p.copy()
        pp[free_idx] = theta[: len(model_free)]
        tt = theta[len(model_free)] if tau_free else tau
        off = np.zeros(nc)
        for k, n in enumerate(off_names):
            off[channels.index(n[len(OFFSET) :])] = theta[n_dyn + k]
        return Dynamics(plant, pp, free_idx, tt, tau_free), off

    dyn0, off0 = unpack(theta0)
    nw = dyn0.n_states
    s_all = _initial_states(plant, dyn0, experiments, lay, dict(zip(channels, off0)), bias, dyn0.tau)
    if initial is not None:
        for e, z in enumerate(initial):
            ks = np.flatnonzero(lay.exp_of == e)
            s_all[:, ks] = np.asarray(z, dtype=float)[lay.start[ks]].T
    scale = np.sqrt(np.mean(s_all**2, axis=1)) + 1e-9
    nv = n_th + E * nw
    prior_names = [n for n in order if n in priors]

    def evaluate(theta, s, sens):
        dyn, off = unpack(theta)
        out = integrate_segments(dyn, s, lay.U, lay.h, sensitivities=sens)
        w, S = out if sens else (out, None)
        if not np.all(np.isfinite(w)):
            raise SimulationError("the model's integration gave non-finite numbers; the parameters are far off")
        pred = w[:, ch_idx, :] + (off + bias)[None, :, None]
        r = (lay.Y - pred) / sigma[None, :, None] * lay.mask[:, None, :]
        c = w[L][:, lay.follows] - s[:, np.flatnonzero(lay.follows) + 1]
        return r, c, w, S

    def merit(r, c, theta):
        pr = sum(((theta[order.index(n)] - theta0[order.index(n)]) / priors[n]) ** 2 for n in prior_names)
        return float(np.sum(r * r) + np.sum((c / (1e-6 * scale[:, None])) ** 2) + pr)

    def condensed(theta, r, c, S):
        """The condensed Jacobian (rows: masked outputs) and the residual's linear offset."""
        A = np.zeros((K, nw, nv))
        a = np.zeros((K, nw))
        ci = 0
        for k in range(K):
            e = lay.exp_of[k]
            if k == lay.first[e]:
                A[k, :, n_th + e * nw : n_th + (e + 1) * nw] = np.eye(nw)
            if lay.follows[k]:
                Phi = S[L, :, :nw, k]
                Psi = S[L, :, nw:, k]
                A[k + 1] = Phi @ A[k]
                A[k + 1, :, :n_dyn] += Psi
                a[k + 1] = Phi @ a[k] + c[:, ci]
                ci += 1
        G = S[:, ch_idx, :, :]  # (L+1, c, nw + n_dyn, K)
        Js = -np.einsum("tcwK,Kwv->tcvK", G[:, :, :nw], A) / sigma[None, :, None, None]
        Js[:, :, :n_dyn] -= G[:, :, nw:] / sigma[None, :, None, None]
        for k, n in enumerate(off_names):
            Js[:, channels.index(n[len(OFFSET) :]), n_dyn + k] -= 1.0 / sigma[channels.index(n[len(OFFSET) :])]
        b = r - np.einsum("tcwK,Kw->tcK", G[:, :, :nw], a) / sigma[None, :, None]
        sel = np.broadcast_to(lay.mask[:, None, :], r.shape)
        J = np.moveaxis(Js, 2, -1)[sel]  # (rows, nv)
        return J, b[sel], A, a

    def prior_rows(theta):
        rows, res = [], []
        for n in prior_names:
            k = order.index(n)
            row = np.zeros(nv)
            row[k] = 1.0 / priors[n]
            rows.append(row)
            res.append((theta[k] - theta0[k]) / priors[n])
        return np.array(rows).reshape(-1, nv), np.array(res)

    theta, s = theta0.copy(), s_all
    lam = 1e-3
    converged, message, it = False, "", 0
    rounds = [False] if all(x is not None for x in sig_known) else [True, False]
    if max_iter == 0:
        rounds = []
        r, c, w, S = evaluate(theta, s, True)
    for reestimate in rounds:
        r, c, w, S = evaluate(theta, s, True)
        f = merit(r, c, theta)
        for _ in range(max_iter):
            it += 1
            J, b, A, a = condensed(theta, r, c, S)
            Pj, pr = prior_rows(theta)
            Jall = np.vstack([J, Pj])
            ball = np.concatenate([b, pr])
            D = np.sqrt(np.sum(Jall**2, axis=0)) + 1e-300
            joined = np.max(np.abs(c) / scale[:, None], initial=0.0) < 1e-6
            # the Gauss-Newton step's predicted decrease of the merit: nothing left to gain is convergence
            gn = np.linalg.lstsq(Jall, -ball, rcond=None)[0]
            gain = float(ball @ ball - np.sum((ball + Jall @ gn) ** 2))
            if joined and gain <= 1e-10 * f:
                converged, message = True, "converged"
                break
            step_ok = False
            while lam < 1e12:
                M = np.vstack([Jall, math.sqrt(lam) * np.diag(D)])
                v = np.linalg.lstsq(M, -np.concatenate([ball, np.zeros(nv)]), rcond=None)[0]
                th_new = np.clip(theta + v[:n_th], lo, hi)
                ds = np.einsum("Kwv,v->wK", A, v) + a.T
                s_new = s + ds
                try:  # the trial point without sensitivities; they are integrated once it is taken
                    r2, c2, _, _ = evaluate(th_new, s_new, False)
                    f2 = merit(r2, c2, th_new)
                except SimulationError:
                    f2 = math.inf
                if f2 <= f:
                    step_ok = True
                    break
                lam *= 10.0
            if not step_ok:
                converged = joined
                message = "converged" if joined else "no step reduces the output error; the segments do not join"
                break
            small = np.all(np.abs(th_new - theta) <= 1e-9 * (np.abs(theta) + 1e-12)) or f - f2 <= 1e-12 * f
            theta, s, f = th_new, s_new, f2
            r, c, w, S = evaluate(theta, s, True)
            lam = max(lam / 10.0, 1e-9)
            if small and np.max(np.abs(c) / scale[:, None], initial=0.0) < 1e-6:
                converged, message = True, "converged"
                break
        else:
            message = f"stopped after {max_iter} iterations"
        if reestimate:
            sel = lay.mask
            for i in range(nc):
                if sig_known[i] is None:
                    sigma[i] *= math.sqrt(np.sum(r[:, i, :][sel] ** 2) / max(1, np.sum(sel)))
            lam = 1e-3

    J, b, A, a = condensed(theta, r, c, S)
    Pj, _ = prior_rows(theta)
    n_rows = J.shape[0]
    s2 = 1.0 if unit_variance else float(np.sum(r * r) / max(1, n_rows - nv))
    H = J.T @ J + Pj.T @ Pj
    cov_v = s2 * np.linalg.pinv(H)
    cov = cov_v[:n_th, :n_th]
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    dyn, off = unpack(theta)
    predicted, z0s = [], []
    for e, ex in enumerate(experiments):
        ks = np.flatnonzero(lay.exp_of == e)
        N = ex.t.size
        out = np.empty((N, nc))
        for k in ks:
            a0 = lay.start[k]
            take = np.flatnonzero(lay.mask[:, k])
            out[a0 + take] = w[take][:, ch_idx, k] + off + bias
        predicted.append(out[:N])
        z0s.append(s[:, ks[0]].copy())
    values = dict(zip(plant.param_names, map(float, dyn.p)))
    return FitResult(
        names=tuple(order),
        estimates=theta,
        standard_errors=se,
        correlation=corr,
        covariance=cov,
        start=theta0,
        values=values,
        tau=dyn.tau,
        offsets={c: float(o) for c, o in zip(channels, off)},
        sigma={c: float(v) for c, v in zip(channels, sigma)},
        residual_variance=s2,
        predicted=predicted,
        initial_states=z0s,
        iterations=it,
        converged=converged,
        message=message,
        experiments=list(experiments),
        plant=plant,
        delay=int(delay),
    )
