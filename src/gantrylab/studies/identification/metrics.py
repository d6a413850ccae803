r"""Validation metrics of a model against measured experiments.

For each measured channel: the normalised RMS error :math:`\mathrm{NRMSE} = \lVert y - \hat y\rVert /
\lVert y - \bar y\rVert`, the fit percentage :math:`100\,(1 - \mathrm{NRMSE})` (the figure
system-identification toolboxes report), and the largest error.  For the sway, the frequency and
damping ratio of its dominant mode, identified from the measured free decay of the data and from the
model's output alike (:func:`sway_mode`), and the residual's spectrum (:func:`residual_spectrum`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["channel_metrics", "sway_mode", "residual_spectrum"]


def channel_metrics(y: np.ndarray, y_hat: np.ndarray) -> dict[str, float]:
    """NRMSE, fit percentage, RMS and largest error of one channel (``y`` measured, ``y_hat`` the model)."""
    e = np.asarray(y, float) - np.asarray(y_hat, float)
    spread = np.linalg.norm(y - np.mean(y))
    nrmse = float(np.linalg.norm(e) / spread) if spread > 0 else float("inf")
    return {
        "nrmse": nrmse,
        "fit_percent": 100.0 * (1.0 - nrmse),
        "rms_error": float(np.sqrt(np.mean(e * e))),
        "max_error": float(np.max(np.abs(e))),
    }


def sway_mode(y: np.ndarray, h: float, order: int = 8) -> tuple[float, float]:
    r"""The dominant oscillatory mode of a signal: frequency [rad/s] and damping ratio.

    A linear predictor of ``order`` (least squares, :math:`y_j = \sum_i a_i y_{j-i}`) is fitted to
    the signal; of its roots :math:`\lambda = e^{s h}` the oscillatory one with the largest
    residue-weighted amplitude is taken, :math:`\omega = |s|`, :math:`\zeta = -\mathrm{Re}\,s/|s|`.
    """
    y = np.asarray(y, float) - np.mean(y)
    N = y.size
    X = np.column_stack([y[order - i - 1 : N - i - 1] for i in range(order)])
    a = np.linalg.lstsq(X, y[order:], rcond=None)[0]
    roots = np.roots(np.concatenate([[1.0], -a]))
    s = np.log(roots.astype(complex)) / h
    osc = s[(np.imag(s) > 1e-6) & (np.abs(roots) < 1.0 + 1e-9) & (np.abs(roots) > 1e-6)]
    if osc.size == 0:
        return float("nan"), float("nan")
    # the mode with the most energy in the signal: project the signal on each mode
    t = np.arange(N) * h
    best, amp = osc[0], -1.0
    for sk in osc:
        basis = np.column_stack([np.exp(sk.real * t) * np.cos(sk.imag * t), np.exp(sk.real * t) * np.sin(sk.imag * t)])
        coef = np.linalg.lstsq(basis, y, rcond=None)[0]
        val = float(np.linalg.norm(basis @ coef))
        if val > amp:
            best, amp = sk, val
    w = float(abs(best))
    return w, float(-best.real / w)


def residual_spectrum(e: np.ndarray, h: float, segments: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The residual's power spectral density (Welch, Hann window): frequencies [Hz] and PSD."""
    from scipy.signal import welch

    e = np.asarray(e, float)
    f, pxx = welch(e - np.mean(e), fs=1.0 / h, nperseg=max(16, e.size // segments))
    return f, pxx
