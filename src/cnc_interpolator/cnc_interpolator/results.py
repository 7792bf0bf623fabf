"""The results of a run as plain data: per-segment and overall contour-error statistics.

A G-code part run (:func:`evaluate_part_run`) is judged against its commanded path (blends
included) and reports the blend's own deviation from the programmed path separately, with the
G-code lines of the largest contour errors.

Used by the monitor node at the end of a run and by anything that re-evaluates a recorded run;
the JSON form is the project's machine-readable results file.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from cnc_interpolator.contour import contour_error
from cnc_interpolator.geometry import Program
from cnc_interpolator.metrics import SegmentStats, stats_to_dict, summarize
from cnc_interpolator.program_format import program_to_dict
from cnc_interpolator.trajectory import sample_program

if TYPE_CHECKING:
    from pathlib import Path

__all__ = [
    "PartRunResult",
    "RunResult",
    "evaluate_part_run",
    "evaluate_run",
    "evaluate_run_prefix",
    "line_per_sample",
    "save_part_trace",
    "save_trace",
]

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


def evaluate_run_prefix(program: Program, ts: float, axes: tuple[str, ...],
                        measured: np.ndarray, *, settle_time: float = 0.2) -> RunResult:
    """Evaluate the first n samples (n, 2) in mm of a run cut short (a fault): n <= N.

    The reference is the program's, cut at the same sample, so every statistic covers the
    samples measured (a segment not reached has none).
    """
    traj = sample_program(program, dt=ts)
    n = measured.shape[0]
    traj = replace(traj, position=traj.position[:n], velocity=traj.velocity[:n],
                   acceleration=traj.acceleration[:n], segment=traj.segment[:n],
                   cruise=traj.cruise[:n])
    error_um = contour_error(program.segments, measured) * MM_TO_UM
    stats = summarize(program, traj, measured, settle_time=settle_time)
    return RunResult(program, ts, axes, np.asarray(measured), traj.position, error_um, stats)


def save_trace(path: Path, result: RunResult, velocity: np.ndarray) -> None:
    """Write the per-sample trace (k, measured, velocity, reference, contour error) as .npz."""
    np.savez(path, k=np.arange(result.measured.shape[0]), measured=result.measured,
             velocity=velocity, reference=result.reference,
             contour_error_um=result.contour_error_um)


def line_per_sample(line_marks: list[list[int]], n_samples: int) -> np.ndarray:
    """Return the G-code line number of every sample from ``[[k, line], ...]`` marks (0: none)."""
    lines = np.zeros(n_samples, dtype=np.int64)
    for (k, line), (k_next, _) in zip(line_marks, [*line_marks[1:], [n_samples, 0]],
                                      strict=True):
        lines[max(k, 0):min(k_next, n_samples)] = line
    return lines


@dataclass(frozen=True)
class PartRunResult:
    """Contour-error results of a G-code part run.

    Attributes:
        program: The commanded path (programmed moves and blend arcs).
        ts: Sample time, s.
        axes: Axis names (X, Y).
        measured: (N, 2) measured positions, mm.
        contour_error_um: (N,) contour error against the commanded path, µm.
        line: (N,) G-code line number per sample (0 during the final hold).
        part: The run description's ``part`` entry (source, blend deviation, cycle time).
    """

    program: Program
    ts: float
    axes: tuple[str, ...]
    measured: np.ndarray
    contour_error_um: np.ndarray
    line: np.ndarray
    part: dict[str, Any]

    def overall(self) -> dict[str, float]:
        """Return max, RMS and mean |contour error| (µm), blend deviation (µm), cycle time (s)."""
        e = self.contour_error_um
        return {"max_um": float(e.max()), "rms_um": float(np.sqrt(np.mean(e**2))),
                "mean_abs_um": float(np.mean(np.abs(e))),
                "blend_deviation_um": float(self.part["blend_deviation_mm"]) * MM_TO_UM,
                "cycle_time_s": float(self.part["cycle_time_s"])}

    def worst_lines(self, count: int = 10) -> list[dict[str, float]]:
        """Return the ``count`` G-code lines with the largest contour error, worst first."""
        lines = self.line[self.line > 0]
        errors = self.contour_error_um[self.line > 0]
        if lines.size == 0:
            return []
        order = np.argsort(lines, kind="stable")
        lines, errors = lines[order], errors[order]
        starts = np.flatnonzero(np.diff(lines, prepend=-1))
        peaks = np.maximum.reduceat(errors, starts)
        worst = np.argsort(-peaks, kind="stable")[:count]
        return [{"line": int(lines[starts[i]]), "max_um": float(peaks[i])} for i in worst]

    def to_dict(self, **extra: Any) -> dict[str, Any]:
        """Return the JSON-ready results, with ``extra`` entries added at the top."""
        part = {k: v for k, v in self.part.items() if k != "line_marks"}
        return {**extra, "kind": "gcode", "ts": self.ts, "axes": list(self.axes),
                "n_samples": int(self.measured.shape[0]), "part": part,
                "program": program_to_dict(self.program), "overall": self.overall(),
                "worst_lines": self.worst_lines()}


def evaluate_part_run(program: Program, ts: float, axes: tuple[str, ...], measured: np.ndarray,
                      part: dict[str, Any]) -> PartRunResult:
    """Evaluate measured positions (N, 2) in mm of a G-code part run against its commanded path."""
    error_um = contour_error(program.segments, measured) * MM_TO_UM
    lines = line_per_sample(part.get("line_marks", []), measured.shape[0])
    return PartRunResult(program, ts, axes, np.asarray(measured), error_um, lines, part)


def save_part_trace(path: Path, result: PartRunResult, velocity: np.ndarray) -> None:
    """Write the per-sample trace (k, measured, velocity, contour error, G-code line) as .npz."""
    np.savez(path, k=np.arange(result.measured.shape[0]), measured=result.measured,
             velocity=velocity, contour_error_um=result.contour_error_um, line=result.line)
