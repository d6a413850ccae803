"""Reading logged experiments: CSV (or Parquet) with units in the headers, and a column mapping.

A log has a time column ``t [s]`` and one column per signal, headed ``NAME [UNIT]`` as gantrylab
writes them (:meth:`~gantrylab.sim.result.SimResult.to_csv`).  The inputs are the plant's input
names (``F [N]``, ``F_x [N]``), the measured channels its state names (``x [m]``,
``theta [rad]``).  A mapping renames a log's own columns to these (``{"cart_pos": "x"}``).  A
malformed log is refused with one line that names the file, the column and the row: a missing
column, a unit other than the model's, a time that does not increase, a value that is not a number.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np

from gantrylab.errors import ConfigFileError, OptionError
from gantrylab.sim.sensors import ROUNDINGS, Sensor
from gantrylab.studies.identification.experiment import Experiment

__all__ = ["read_log", "parse_mapping", "parse_sensors"]

_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[([^\]]*)\])?\s*$")


def parse_mapping(text: str | None) -> dict[str, str]:
    """``"col=name,col2=name2"`` as a dict from the log's column names to the model's names."""
    out: dict[str, str] = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        col, sep, name = item.partition("=")
        if not sep or not col.strip() or not name.strip():
            raise ConfigFileError(f"--map item {item!r} is not of the form COLUMN=NAME (e.g. cart_pos=x)")
        out[col.strip()] = name.strip()
    return out


def _pairs(option: str, text: str | None, channels) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not value.strip():
            raise OptionError(f"{option} item {item!r} is not of the form CHANNEL=VALUE")
        if name not in channels:
            raise OptionError(f"{option} channel {name!r} is not measured; allowed: {', '.join(channels)}")
        out[name] = value.strip()
    return out


def _number(option: str, name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise OptionError(f"{option} {name}={text!r} is not a number") from None


def parse_sensors(counts: str | None, noise: str | None, rounding: str | None, channels) -> dict[str, Sensor]:
    """The sensors of the measured ``channels`` from ``CHANNEL=VALUE,...`` texts of the three options.

    ``counts`` are counts per unit (the quantisation step is their inverse), ``noise`` the standard
    deviation of the Gaussian noise (unit of the channel), ``rounding`` ``floor`` (an encoder's
    count, the default) or ``round``.  A channel named in none of them gets no sensor (its error is
    then estimated from the residuals).

    Raises
    ------
    OptionError
        One line naming the option, the channel and the allowed values.
    """
    c = {k: _number("--counts", k, v) for k, v in _pairs("--counts", counts, channels).items()}
    n = {k: _number("--noise", k, v) for k, v in _pairs("--noise", noise, channels).items()}
    r = _pairs("--rounding", rounding, channels)
    out = {}
    for name in channels:
        if name not in c and name not in n and name not in r:
            continue
        if c.get(name, 1.0) <= 0 or not math.isfinite(c.get(name, 1.0)):
            raise OptionError(f"--counts {name}={c[name]!r} is invalid; allowed: counts per unit > 0")
        if n.get(name, 0.0) < 0 or not math.isfinite(n.get(name, 0.0)):
            raise OptionError(f"--noise {name}={n[name]!r} is invalid; allowed: a standard deviation >= 0")
        if r.get(name, "floor") not in ROUNDINGS:
            raise OptionError(f"--rounding {name}={r[name]!r} is invalid; allowed: {', '.join(ROUNDINGS)}")
        out[name] = Sensor(counts=c.get(name), noise=n.get(name, 0.0), rounding=r.get(name, "floor"))
    return out


def _table(path: Path) -> tuple[list[str], list[list[str]] | np.ndarray, int]:
    """The header and the rows of a CSV or Parquet file; the line number of the first data row."""
    if path.suffix.lower() in (".parquet", ".pq"):
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise ConfigFileError(f"log {str(path)!r}: reading Parquet needs pyarrow (pip install pyarrow)") from None
        table = pq.read_table(path)
        cols = list(table.column_names)
        data = np.column_stack([np.asarray(table.column(c).to_numpy(), dtype=float) for c in cols])
        return cols, data, 1
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ConfigFileError(f"log {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    rows = [r for r in rows if r and not r[0].startswith("#")]
    if not rows:
        raise ConfigFileError(f"log {str(path)!r} is empty; allowed: a header line, then rows of numbers")
    return rows[0], rows[1:], 2


def read_log(path, inputs, channels, units: dict[str, str], mapping: dict[str, str] | None = None) -> Experiment:
    """Read one experiment: the time, the ``inputs`` and the measured ``channels`` of a log.

    Parameters
    ----------
    path : str or Path
        A CSV file (or Parquet, with pyarrow).
    inputs, channels : sequence of str
        The model's names of the input columns and of the measured columns.
    units : dict of str to str
        The model's unit of each name; a header's unit must match it.
    mapping : dict of str to str, optional
        The log's column names (without units) to the model's names.

    Raises
    ------
    ConfigFileError
        One line naming the file, the column and the row.
    """
    p = Path(path)
    mapping = dict(mapping or {})
    header, rows, first = _table(p)
    where: dict[str, int] = {}
    for i, h in enumerate(header):
        m = _HEADER.match(h)
        if not m:
            continue
        name, unit = m.group(1), m.group(2)
        name = mapping.get(name, name)
        want = "s" if name == "t" else units.get(name)
        if want is not None and unit is not None and unit != want:
            raise ConfigFileError(
                f"log {str(p)!r}: column {h!r} has unit {unit!r}; allowed: {want!r} (the model's unit of {name})"
            )
        where.setdefault(name, i)
    need = ["t", *inputs, *channels]
    for name in need:
        if name not in where:
            raise ConfigFileError(
                f"log {str(p)!r}: column {name!r} is missing; the log has {', '.join(header)} "
                "(rename a column with --map COLUMN=NAME)"
            )
    idx = [where[n] for n in need]
    if isinstance(rows, np.ndarray):
        data = rows[:, idx]
    else:
        data = np.empty((len(rows), len(idx)))
        for r, row in enumerate(rows):
            for j, i in enumerate(idx):
                text = row[i] if i < len(row) else ""
                try:
                    data[r, j] = float(text)
                except ValueError:
                    data[r, j] = math.nan
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        r, j = bad[0]
        raise ConfigFileError(
            f"log {str(p)!r}: row {r + first} (line of the file), column {need[j]!r} is not a finite number"
        )
    t = data[:, 0]
    if t.size < 3:
        raise ConfigFileError(f"log {str(p)!r} has {t.size} rows; allowed: at least 3")
    dt = np.diff(t)
    down = np.flatnonzero(dt <= 0)
    if down.size:
        r = int(down[0]) + 1
        raise ConfigFileError(
            f"log {str(p)!r}: row {r + first}, column 't': time {t[r]!r} s does not increase (previous {t[r - 1]!r} s)"
        )
    h = (t[-1] - t[0]) / (t.size - 1)
    off = np.flatnonzero(np.abs(dt - h) > 1e-6 * h + 1e-9)
    if off.size:
        r = int(off[0]) + 1
        raise ConfigFileError(
            f"log {str(p)!r}: row {r + first}, column 't': step {dt[r - 1]!r} s differs from the log's period "
            f"{h!r} s; allowed: uniform sampling"
        )
    ni = len(inputs)
    return Experiment(t, data[:, 1 : 1 + ni], data[:, 1 + ni :], tuple(channels), p.name)
