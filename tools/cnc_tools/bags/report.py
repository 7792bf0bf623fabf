"""Report of a recorded contour run: contour-error metrics, circular test, plots (no rclpy).

``cnc report BAG [--out DIR]`` reads /cnc/program (std_msgs/String, the run description) and
/cnc/joint_states (sensor_msgs/JointState) from a rosbag2 (see :mod:`cnc_tools.bags.read`),
rebuilds the measured positions on the sample grid from the header stamps and writes into DIR
(default ``BAG/../<bag name>-report``):

* ``report.json``: the contour-error metrics per segment (max, RMS, mean |e|, µm), in the same
  form as the contour monitor's results.json (:func:`cnc_interpolator.results.evaluate_run`),
  plus ``circles``: the ISO 230-4 style figures of each arc (circular deviation, radial
  deviation max/min, reversal-spike heights, µm) and their worst values per direction;
* ``xy_path.png``, ``contour_error.png``, ``polar.png`` (drawn by :mod:`cnc_tools.bags.plots`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial import cKDTree

from cnc_interpolator.circular import circle_figures
from cnc_interpolator.errors import PathError
from cnc_interpolator.geometry import Arc, Program
from cnc_interpolator.program_io import parse_part, parse_run
from cnc_interpolator.results import PartRunResult, RunResult, evaluate_part_run, evaluate_run
from cnc_interpolator.trajectory import sample_program
from cnc_tools.bags import plots as bag_plots
from cnc_tools.bags.options import add_report_arguments
from cnc_tools.bags.read import BagError, RecordedRun, read_run
from cnc_tools.evaluation.parts_report import line_ticks
from cnc_tools.summary import format_summary

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

__all__ = ["Report", "compute_report", "main", "measured_positions", "run", "write_report"]

PATH_POINTS_PER_MM = 200  # density of the programmed path used for the magnified XY plot
PROGRESS_STEPS = 10  # progress lines per bag


@dataclass(frozen=True)
class Report:
    """Everything computed from one bag.

    Attributes:
        result: The contour-error evaluation (same as the online monitor's).
        duplicates: joint_states messages whose sample had already been seen (resends).
        circles: ISO 230-4 figures of each arc, JSON-ready.
        polar: (label, angle deg, radial deviation µm) per arc, for the polar plot.
    """

    result: RunResult | PartRunResult
    duplicates: int
    circles: list[dict[str, Any]]
    polar: list[tuple[str, np.ndarray, np.ndarray]]

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON-ready report (the results.json keys, plus circles and duplicates)."""
        return {**self.result.to_dict(), "duplicates": self.duplicates,
                "circles": self.circles, "circles_by_direction": by_direction(self.circles)}


def _run_description(text: str) -> tuple[Program, float, list[str], int]:
    try:
        program, ts, axes, n = parse_run(text)
    except PathError as error:
        raise BagError(f"/cnc/program: {error}") from error
    if program is None:
        raise BagError("/cnc/program: the run streamed a raw reference, it has no geometry")
    return program, ts, axes, n


def measured_positions(run: RecordedRun, ts: float, axes: Sequence[str],
                       n_samples: int) -> tuple[np.ndarray, int]:
    """Return the (n_samples, 2) measured positions in mm and the number of duplicates.

    A sample's first message wins (the monitor does the same).

    Raises:
        BagError: a stamp is off the grid of ``ts`` s, an axis is missing, or samples are
            missing.
    """
    period_ns = round(ts * 1e9)
    measured = np.full((n_samples, 2), np.nan)
    seen = np.zeros(n_samples, dtype=bool)
    duplicates = 0
    for stamp, names, position in zip(run.stamp_ns, run.names, run.position, strict=True):
        k, rest = divmod(int(stamp), period_ns)
        if rest:
            raise BagError(f"joint_states stamp {stamp} ns is not a multiple of ts={ts} s")
        if not 0 <= k < n_samples:
            continue
        if seen[k]:
            duplicates += 1
            continue
        try:
            measured[k] = [position[names.index(a)] for a in axes]
        except (ValueError, IndexError) as error:
            raise BagError(f"joint_states sample {k} lacks axis {axes} ({names})") from error
        seen[k] = True
    if not seen.all():
        first = int(np.argmin(seen))
        raise BagError(f"joint_states holds {int(seen.sum())} of {n_samples} samples "
                       f"(first missing: sample {first})")
    return measured, duplicates


def _circle(index: int, arc: Arc, points: np.ndarray) -> tuple[dict[str, Any], np.ndarray,
                                                              np.ndarray]:
    figures = circle_figures(arc, points)
    entry = {"segment": index, "direction": "cw" if arc.clockwise else "ccw",
             "radius_mm": arc.radius, "full_circle": bool(arc.is_full_circle),
             "samples": int(points.shape[0]),
             "circular_deviation_um": figures.circular_deviation_um,
             "radial_max_um": float(figures.radial_um.max()),
             "radial_min_um": float(figures.radial_um.min()),
             "radial_median_um": figures.mean_radial_um,
             "reversal_spike_um": {f"{a:g}": v for a, v in figures.glitch_um.items()},
             "max_reversal_spike_um": figures.max_glitch_um}
    order = np.argsort(figures.angle_deg)
    return entry, figures.angle_deg[order], figures.radial_um[order]


def by_direction(circles: Sequence[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Return per direction (cw/ccw) the worst circular deviation and radial extremes, µm."""
    out: dict[str, dict[str, float]] = {}
    for direction in ("ccw", "cw"):
        chosen = [c for c in circles if c["direction"] == direction]
        if chosen:
            out[direction] = {
                "circular_deviation_um": max(c["circular_deviation_um"] for c in chosen),
                "radial_max_um": max(c["radial_max_um"] for c in chosen),
                "radial_min_um": min(c["radial_min_um"] for c in chosen),
                "max_reversal_spike_um": max((c["max_reversal_spike_um"] for c in chosen
                                              if not math.isnan(c["max_reversal_spike_um"])),
                                             default=math.nan)}
    return out


def compute_report(run: RecordedRun, *, settle_time: float = 0.2) -> Report:
    """Evaluate a recorded run: the monitor's metrics and the circular-test figures.

    Raises:
        BagError: the run description or the joint states do not make a complete run.
    """
    program, ts, axes, n = _run_description(run.program_text)
    measured, duplicates = measured_positions(run, ts, axes, n)
    try:
        part = parse_part(run.program_text)
    except PathError as error:
        raise BagError(f"/cnc/program: {error}") from error
    if part is not None:  # a G-code part: against the commanded path, no circle figures
        return Report(evaluate_part_run(program, ts, tuple(axes), measured, part), duplicates,
                      [], [])
    result = evaluate_run(program, ts, tuple(axes), measured, settle_time=settle_time)
    segment = sample_program(program, dt=ts).segment
    circles, polar = [], []
    for index, seg in enumerate(program.segments):
        if isinstance(seg, Arc) and np.any(segment == index):
            entry, angle, radial = _circle(index, seg, measured[segment == index])
            circles.append(entry)
            polar.append((f"{index}: {entry['direction']} R={seg.radius:g} mm", angle, radial))
    return Report(result, duplicates, circles, polar)


def magnified_path(program: Program, measured: np.ndarray,
                   magnification: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the dense programmed path and the measured path with its deviation magnified.

    Each measured point p moves to q + magnification (p - q), q its nearest path point (on a
    path sampled every 1/PATH_POINTS_PER_MM mm).
    """
    pieces = []
    for seg in program.segments:
        length = seg.length()
        count = max(2, math.ceil(length * PATH_POINTS_PER_MM))
        pieces.append(seg.point_at(np.linspace(0.0, length, count)))
    path = np.vstack(pieces)
    _, nearest = cKDTree(path).query(measured)
    return path, path[nearest] + magnification * (measured - path[nearest])


def auto_magnification(path_mm: np.ndarray, max_error_um: float) -> float:
    """Return a round magnification that draws the largest error as ~10 % of the path size."""
    size_mm = float(np.ptp(path_mm, axis=0).max()) or 1.0
    if max_error_um <= 0.0:
        return 1.0
    raw = 0.1 * size_mm / (max_error_um * 1e-3)
    return float(10 ** math.floor(math.log10(max(raw, 1.0))))


def write_report(report: Report, out: Path) -> list[Path]:
    """Write report.json and the three PNGs into ``out``; return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    result = report.result
    json_path = out / "report.json"
    json_path.write_text(json.dumps(report.to_dict(), indent=2))
    path, _ = magnified_path(result.program, result.measured, 1.0)
    gain = auto_magnification(path, float(result.contour_error_um.max()))
    path, magnified = magnified_path(result.program, result.measured, gain)
    time_s = np.arange(result.measured.shape[0]) * result.ts
    traces = [bag_plots.PolarTrace(label, angle, radial) for label, angle, radial in report.polar]
    if isinstance(result, PartRunResult):  # G-code: block starts labelled with their lines
        ticks = line_ticks(time_s, result.line)
        return [json_path,
                bag_plots.plot_xy(path, magnified, gain, out / "xy_path.png"),
                bag_plots.plot_error_time(time_s, result.contour_error_um, ticks[0],
                                          out / "contour_error.png", line_labels=ticks[1])]
    segment = sample_program(result.program, dt=result.ts).segment
    starts = [float(time_s[np.argmax(segment == i)]) for i in range(len(result.program.segments))
              if np.any(segment == i)]
    return [json_path,
            bag_plots.plot_xy(path, magnified, gain, out / "xy_path.png"),
            bag_plots.plot_error_time(time_s, result.contour_error_um, starts[1:],
                                      out / "contour_error.png"),
            bag_plots.plot_polar(traces, out / "polar.png")]


def format_circles(circles: Sequence[dict[str, Any]]) -> str:
    """Return one summary line per circle (µm)."""
    lines = []
    for c in circles:
        spikes = ", ".join(f"{a} deg {v:.3f}" for a, v in c["reversal_spike_um"].items()) or "-"
        lines.append(f"circle seg {c['segment']} {c['direction']} R={c['radius_mm']:g} mm: "
                     f"circular deviation {c['circular_deviation_um']:.3f} um, radial "
                     f"{c['radial_min_um']:+.3f}..{c['radial_max_um']:+.3f} um, reversal "
                     f"spikes: {spikes}")
    return "\n".join(lines)


def _progress(done: int, total: int) -> None:
    step = max(1, total // PROGRESS_STEPS)
    if done % step == 0 or done == total:
        print(f"report: read {done}/{total} joint_states messages", flush=True)


def run(args: argparse.Namespace) -> int:
    """Write the report of ``args.bag``; return the exit code (2: unusable bag)."""
    try:
        report = compute_report(read_run(args.bag, _progress), settle_time=args.settle_time)
    except BagError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    out = args.out or args.bag.parent / f"{args.bag.name}-report"
    paths = write_report(report, out)
    print(format_summary(report.to_dict()))
    if report.circles:
        print(format_circles(report.circles))
    for path in paths:
        print(f"wrote {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``cnc report``."""
    parser = argparse.ArgumentParser(prog="cnc report", description=__doc__.split("\n")[0])
    add_report_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
