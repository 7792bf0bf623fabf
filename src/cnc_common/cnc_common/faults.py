"""The run's fault log: one line per fault, shared by every process of a run.

A node that finishes with a fault, and the launcher when a node dies, append the fault text to
the file named by ``$CNC_FAULT_FILE`` (the launcher sets it to ``<run dir>/faults.log``). The
contour monitor, cut short, puts those lines into the results file it still writes, and the job
prints them, so the run's outcome names the fault whichever process saw it first.

Pure: no rclpy.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = ["FAULT_FILE_ENV", "append_fault", "fault_file", "read_faults", "record_fault"]

FAULT_FILE_ENV = "CNC_FAULT_FILE"


def fault_file(environ: Mapping[str, str] | None = None) -> Path | None:
    """Return the run's fault log named by ``$CNC_FAULT_FILE`` (None: not set or empty)."""
    value = (os.environ if environ is None else environ).get(FAULT_FILE_ENV, "")
    return Path(value) if value else None


def append_fault(path: Path, text: str) -> None:
    """Append ``text`` (newlines folded into spaces) as one line of the fault log ``path``.

    One ``write`` of a short line in append mode, so lines of several processes never mix.
    """
    line = " ".join(text.split()) + "\n"
    with path.open("a", encoding="utf-8") as log:
        log.write(line)


def record_fault(text: str, environ: Mapping[str, str] | None = None) -> None:
    """Append ``text`` to the run's fault log, if the run has one; a write error is ignored.

    A fault must never hide behind a failure to log it: the caller ends the node regardless.
    """
    path = fault_file(environ)
    if path is None:
        return
    with contextlib.suppress(OSError):
        append_fault(path, text)


def read_faults(path: Path | None) -> list[str]:
    """Return the fault lines of ``path`` in the order written ([] when there is none)."""
    if path is None or not path.is_file():
        return []
    return [line for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
