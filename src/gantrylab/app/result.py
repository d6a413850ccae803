"""What a job returns: its record, the text for the terminal, its exit code."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

__all__ = ["JobResult"]


@dataclass(frozen=True)
class JobResult:
    """The outcome of a job (a CLI command, a stage of the report).

    Attributes
    ----------
    summary : dict
        The JSON-ready record of the run (what the job writes as JSON, with ``files``).
    text : str
        What the command prints on the terminal.
    exit_code : int
        0 when done; 1 when a check that ran failed (the CLI's exit code).
    json : object, optional
        What ``--json`` prints, when it is not ``summary`` (e.g. a shorter record).

    Notes
    -----
    A result unpacks as ``summary, text = result``.
    """

    summary: dict
    text: str
    exit_code: int = 0
    json: Any = None

    def __iter__(self) -> Iterator[Any]:
        yield self.summary
        yield self.text

    @property
    def printed_json(self) -> Any:
        """What ``--json`` prints: :attr:`json`, or else :attr:`summary`."""
        return self.summary if self.json is None else self.json
