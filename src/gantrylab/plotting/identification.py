"""Figures of a fit: measured against simulated for each experiment, and the residuals' spectra."""

from __future__ import annotations

import numpy as np

__all__ = ["fit_figure"]


def fit_figure(runs, channels, units, spectra):
    """Measured and simulated channels of each experiment, and each channel's residual spectrum.

    Parameters
    ----------
    runs : list of (str, ndarray, ndarray, ndarray)
        Per experiment: its name, times (N,), measured (N, c) and simulated (N, c).
    channels : sequence of str
        The channels' names.
    units : dict of str to str
        Their units.
    spectra : list of (str, ndarray, ndarray)
        Per experiment: its name, frequencies [Hz] (F,) and residual PSD (F, c).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    nc = len(channels)
    rows = len(runs) + 1
    fig = Figure(figsize=(4.2 * nc, 2.3 * rows), layout="constrained")
    axes = fig.subplots(rows, nc, squeeze=False)
    for i, (name, t, y, yhat) in enumerate(runs):
        for j, c in enumerate(channels):
            ax = axes[i, j]
            ax.plot(t, y[:, j], lw=0.8, color="0.55", label="measured")
            ax.plot(t, yhat[:, j], lw=1.0, color="C0", label="simulated")
            ax.set_title(f"{name}: {c}", fontsize=9)
            ax.set_ylabel(f"{c} [{units.get(c, '')}]")
            if i == len(runs) - 1:
                ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    for j, c in enumerate(channels):
        ax = axes[-1, j]
        for name, f, pxx in spectra:
            ax.loglog(f[1:], np.maximum(pxx[1:, j], 1e-300), lw=0.8, label=name)
        ax.set_title(f"residual spectrum: {c}", fontsize=9)
        ax.set_xlabel("f [Hz]")
        ax.set_ylabel(f"PSD [{units.get(c, '')}^2/Hz]")
    axes[-1, 0].legend(fontsize=7)
    return fig
