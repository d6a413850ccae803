"""The result of a simulation: named signals with units, solver statistics."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gantrylab.io import write_csv, write_sidecar

__all__ = ["SimResult", "PARAMS_SIDECAR"]

#: The kind of the sidecar that carries a run's crane: ``run.csv`` -> ``run.params.json``.
PARAMS_SIDECAR = "params"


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

    def header(self, columns: Sequence[str] | None = None) -> list[str]:
        """CSV column headers with units, e.g. ``theta [rad]``.

        Parameters
        ----------
        columns : sequence of str, optional
            The signals (default: all, in column order); time comes first.
        """
        names = self.names if columns is None else tuple(columns)
        return ["t [s]"] + [f"{n} [{self.units[n]}]" for n in names]

    def to_csv(self, path: str | Path, columns: Sequence[str] | None = None, *, params=None) -> Path:
        """Write the signals to a CSV file (atomically), units in the header.

        Parameters
        ----------
        path : str or Path
            The file to write (its folder is created).
        columns : sequence of str, optional
            The signals to write, in this order (default: all); time comes first.
        params : CraneParams, optional
            The crane of the run: also write it beside the CSV as
            ``NAME.params.json`` (:func:`gantrylab.io.write_sidecar`, with the
            CSV's SHA-256), which ``gantrylab animate`` reads.

        Returns
        -------
        Path
            The CSV (the sidecar is :func:`gantrylab.io.sidecar_path` ``(path, "params")``).
        """
        names = self.names if columns is None else tuple(columns)
        csv = write_csv(path, self.header(names), [self.t] + [self[n] for n in names])
        if params is not None:
            from gantrylab.params import FIELDS

            write_sidecar(
                csv,
                PARAMS_SIDECAR,
                {"params": params.as_dict(), "units": {k: f.unit for k, f in FIELDS.items()}},
            )
        return csv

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
        """max ``|E(t) - E(0)|`` / scale, from the ``energy`` signal."""
        e = self.signals["energy"]
        return float(np.max(np.abs(e - e[0])) / scale)

    @classmethod
    def from_arrays(cls, model, controller, t, Z, S, U, stats: dict, message: str) -> SimResult:
        """Assemble the result of a successful run from its arrays.

        Parameters
        ----------
        model : NumericModel
            The crane that was run (names, units and the energy of its states).
        controller : Controller or None
            The controller, for its extra signals and the names of its states.
        t : ndarray, shape (N,)
            Sample times [s].
        Z : ndarray, shape (n_states, N)
            The crane's states at the samples.
        S : ndarray, shape (n_controller_states, N)
            The controller's states at the samples.
        U : ndarray, shape (N,), or None
            The input at the samples (``None``: zero).
        stats : dict
            Solver statistics.
        message : str
            The integrator's message.
        """
        signals: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        for i, (name, unit) in enumerate(zip(model.state_names, model.state_units)):
            signals[name] = Z[i].copy()
            units[name] = unit
        if model.n_inputs:
            signals[model.input_names[0]] = np.zeros_like(t) if U is None else U
            units[model.input_names[0]] = "N"
        signals["energy"] = np.asarray(model.energy(Z), dtype=float)
        units["energy"] = "J"
        if controller is not None:
            for name, (values, unit) in controller.signals(t, Z, S).items():
                signals[name] = np.asarray(values, dtype=float)
                units[name] = unit
            for i, name in enumerate(controller.state_names):
                signals[name] = S[i].copy()
                units[name] = getattr(controller, "state_units", {}).get(name, "")
        return cls(
            t=t, signals=signals, units=units, state_names=model.state_names, success=True, message=message, stats=stats
        )
