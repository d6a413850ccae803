"""The app's *open in report*: ``gantrylab reproduce`` for the page's set-up, one at a time, in the background.

:class:`ReportJob` runs :func:`gantrylab.app.report.pipeline.run_reproduce`
(which builds the report beside its folder and swaps it in only when done:
the folder never holds half a report) for the crane of the page's set-up: the
paper's crane with the set-up's parameters and, when the gains differ from the
paper's, those gains as the report's "tuned" ones; or, from the page *Family*,
the paper's crane with a section for the member.  The report goes into
``OUT/report`` (the app's ``--out``); :meth:`ReportJob.status` says where,
with the run's progress lines.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gantrylab.app.web.setup import SetupError
from gantrylab.errors import GantrylabError

__all__ = ["ReportJob"]

#: The most progress lines kept of a run.
MAX_LINES = 200


class ReportJob:
    """At most one report at a time, written into ``out / "report"`` by a thread.

    Parameters
    ----------
    out : str or Path
        The app's output folder.
    stages : tuple of Stage, optional
        The paper's stages to run (default: all of them, as ``gantrylab reproduce``).
    workers : int
        Processes for the independent stages.
    """

    def __init__(self, out: str | Path, stages=None, workers: int = 2) -> None:
        self.folder = Path(out) / "report"
        self.stages, self.workers = stages, workers
        self._lock = threading.Lock()
        self._state: dict[str, Any] = {"state": "idle", "folder": str(self.folder), "lines": []}

    def status(self) -> dict:
        """``state`` (``idle``, ``running``, ``done``, ``failed``), ``folder``, ``lines``, and when done ``report``
        (the path of ``report.html``) and ``exit_code``; when failed ``error``."""
        with self._lock:
            return {**self._state, "lines": list(self._state["lines"])}

    def start(self, page: str, setup: Mapping[str, Any]) -> dict:
        """Check the set-up of ``page`` (``loop`` or ``member``) and start its report; the status.

        Raises
        ------
        SetupError
            A refused set-up (as its page refuses it), an unknown page, or a report still running.
        """
        params, kwargs, what = self._crane(page, setup)
        with self._lock:
            if self._state["state"] == "running":
                raise SetupError({"": f"a report is being written into {self.folder}; wait until it is done"})
            self._state = {"state": "running", "folder": str(self.folder), "lines": [], "what": what}
        threading.Thread(target=self._run, args=(params, kwargs), daemon=True).start()
        return self.status()

    def _crane(self, page: str, setup: Mapping[str, Any]):
        from gantrylab.params import preset

        if page == "loop":
            from gantrylab.app.web.setup import prepare
            from gantrylab.control.law import gains_preset

            prep = prepare(setup)
            gains = None if prep.gains == gains_preset("paper") else prep.gains
            return prep.params, {"tuned_gains": gains}, f"the closed loop's crane ({prep.setup['crane']}, as set)"
        if page == "member":
            from gantrylab.app.web.member import crane_of

            desc, name = crane_of(setup)
            return (
                preset("paper"),
                {"member": desc, "member_label": name, "member_origin": "the app's page Family"},
                (f"the paper's crane with a section for {name}"),
            )
        raise SetupError({"": f"page {page!r} has no report; allowed: loop, member"})

    def _say(self, line: str) -> None:
        with self._lock:
            lines = self._state["lines"]
            lines.append(line)
            del lines[:-MAX_LINES]

    def _run(self, params, kwargs) -> None:
        from gantrylab.app.report.pipeline import run_reproduce

        try:
            result = run_reproduce(
                params, self.folder, progress=self._say, workers=self.workers, stages=self.stages, **kwargs
            )
        except (GantrylabError, OSError) as exc:
            with self._lock:
                self._state.update(state="failed", error=str(exc))
            return
        except Exception as exc:  # a fault of the run: failed, so that the next report may start
            with self._lock:
                self._state.update(state="failed", error=f"{type(exc).__name__}: {exc}")
            raise
        with self._lock:
            self._state.update(
                state="done", report=str(self.folder / "report.html"), exit_code=int(result.summary["exit_code"])
            )
