"""The results of a run as plain data: per-segment and overall contour-error statistics.

Used by the monitor node at the end of a run and by anything that re-evaluates a recorded run;
the JSON form is the project's machine-readable results file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cnc_interpolator.contour import contour_error
from cnc_interpolator.geometry import Program
from cnc_interpolator.metrics import SegmentStats, stats_to_dict, summarize
from cnc_interpolator.program_format import program_to_dict
from cnc_interpolator.trajectory import sample_program

__all__ = ["RunResult", "evaluate_run", "save_trace"]

MM_TO_UM = 1000.0


@dataclass(frozen=True)
class RunResult:
    """Contour-error results of one run.

    Attributes:
        program: The program that ran.
        ts: Sample time, s.
        axes: Axis names (X, Y).
        measured: (N, 2) measured positions, mm.
        reference: (N, 2) reference positions, mm.
        contour_error_um: (N,) geometric contour error, µm.
        segments: Per-segment statistics (last entry: the final hold).
    """

    program: Program
    ts: float
    axes: tuple[str, ...]
    measured: np.ndarray
    reference: np.ndarray
    contour_error_um: np.ndarray
    segments: list[SegmentStats]

    def overall(self) -> dict[str, float]:
        """Return max, RMS and mean |contour error| over the whole run, in µm."""
        e = self.contour_error_um
        return {"max_um": float(e.max()), "rms_um": float(np.sqrt(np.mean(e**2))),
                "mean_abs_um": float(np.mean(np.abs(e)))}

    def to_dict(self, **extra: Any) -> dict[str, Any]:
        """Return the JSON-ready results, with ``extra`` entries added at the top."""
        return {**extra, "ts": self.ts, "axes": list(self.axes),
                "n_samples": int(self.measured.shape[0]),
                "program": program_to_dict(self.program), "overall": self.overall(),
                "segments": stats_to_dict(self.segments)}


def evaluate_run(program: Program, ts: float, axes: tuple[str, ...], measured: np.ndarray,
                 *, settle_time: float = 0.2) -> RunResult:
    """Evaluate measured positions (N, 2) in mm of a run of ``program`` sampled at ``ts``."""
    traj = sample_program(program, dt=ts)
    error_um = contour_error(program.segments, measured) * MM_TO_UM
    stats = summarize(program, traj, measured, settle_time=settle_time)
    return RunResult(program, ts, axes, np.asarray(measured), traj.position, error_um, stats)


def save_trace(path: Path, result: RunResult, velocity: np.ndarray) -> None:
    """Write the per-sample trace (k, measured, velocity, reference, contour error) as .npz."""
    np.savez(path, k=np.arange(result.measured.shape[0]), measured=result.measured,
             velocity=velocity, reference=result.reference,
             contour_error_um=result.contour_error_um)
