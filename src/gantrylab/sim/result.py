"""The result of a simulation: named signals with units, solver statistics."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_path

__all__ = ["SimResult"]


@dataclass(frozen=True)
class SimResult:
    """Time series of a simulation, indexed by signal name.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times [s].
    signals : dict of str to ndarray
        Every signal (states, inputs, energy) by name, each of shape (N,).
    units : dict of str to str
        Unit of every signal.
    state_names : tuple of str
        Names of the state components, in state order.
    success : bool
        Whether the integrator reached the end of the time span.
    message : str
        The integrator's message.
    stats : dict
        Solver statistics (``nfev``, ``njev``, ``nlu``, ``method``, ``rtol``,
        ``atol``, ``segments``).

    Examples
    --------
    >>> res["theta"]          # doctest: +SKIP
    >>> res.to_csv("free.csv")  # doctest: +SKIP
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    state_names: tuple[str, ...]
    success: bool
    message: str
    stats: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in ("t", "time"):
            return self.t
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; known: t, {', '.join(self.signals)}") from None

    @property
    def names(self) -> tuple[str, ...]:
        """Names of all signals, in column order."""
        return tuple(self.signals)

    @property
    def states(self) -> np.ndarray:
        """The state trajectory, shape (N, n_states)."""
        return np.column_stack([self.signals[n] for n in self.state_names])

    @property
    def final_state(self) -> dict[str, float]:
        """The state at the last sample, by name."""
        return {n: float(self.signals[n][-1]) for n in self.state_names}

    def header(self) -> list[str]:
        """CSV column headers with units, e.g. ``theta [rad]``."""
        return ["t [s]"] + [f"{n} [{self.units[n]}]" for n in self.signals]

    def to_csv(self, path: str | Path) -> Path:
        """Write all signals to a CSV file (atomically), units in the header.

        Parameters
        ----------
        path : str or Path
            The file to write (its folder is created).
        """
        data = np.column_stack([self.t] + [self.signals[n] for n in self.signals])
        with atomic_path(path) as tmp:
            np.savetxt(tmp, data, delimiter=",", header=",".join(self.header()),
                       comments="", fmt="%.17g")
        return Path(path)

    def to_dataframe(self):
        """The signals as a ``pandas.DataFrame`` indexed by time (needs pandas)."""
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - optional dependency
            raise ImportError("to_dataframe() needs pandas: pip install pandas") from None
        df = pd.DataFrame({f"{n} [{self.units[n]}]": v for n, v in self.signals.items()})
        df.index = pd.Index(self.t, name="t [s]")
        return df

    def energy_drift(self, scale: float) -> float:
        """max |E(t) - E(0)| / scale, from the ``energy`` signal."""
        e = self.signals["energy"]
        return float(np.max(np.abs(e - e[0])) / scale)

    def plot(self, *names: str, **kwargs):
        """Convenience: :func:`gantrylab.plotting.response_plot` of this result."""
        from ..plotting import response_plot

        return response_plot(self, *names, **kwargs)
