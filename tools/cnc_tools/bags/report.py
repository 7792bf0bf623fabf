"""Report of a recorded contour run: contour-error metrics, circular test, plots (no rclpy).

``cnc report BAG [--out DIR]`` reads /cnc/program (std_msgs/String, the run description) and
/cnc/joint_states (sensor_msgs/JointState) from a rosbag2 (see :mod:`cnc_tools.bags.read`),
rebuilds the measured positions on the sample grid from the header stamps and writes into DIR
(default ``BAG/../<bag name>-report``):

* ``report.json``: the contour-error metrics per segment (max, RMS, mean |e|, µm), in the same
  form as the contour monitor's results.json (:func:`cnc_interpolator.results.evaluate_run`),
  plus ``circles``: the ISO 230-4 figures of each arc (:mod:`cnc_tools.bags.ballbar`: circular
  deviation G about the least-squares centre, radial deviation F max/min, centre offset,
  reversal-spike heights, µm, with the approach after the arc's start left out), their worst
  values per direction (``circles_by_direction``) and the evaluation settings
  (``circle_settings``);
* ``xy_path.png``, ``contour_error.png`` (segments labelled), ``polar.png`` (the ballbar plot,
  in µm about the nominal circle), drawn by :mod:`cnc_tools.bags.plots`.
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

from cnc_interpolator.errors import PathError
from cnc_interpolator.geometry import Arc, Line, Program
from cnc_interpolator.program_io import parse_part, parse_run
from cnc_interpolator.results import PartRunResult, RunResult, evaluate_part_run, evaluate_run
from cnc_interpolator.trajectory import sample_program
from cnc_tools.bags import plots as bag_plots
from cnc_tools.bags.ballbar import (
    APPROACH_DEG,
    SPIKE_WINDOW_DEG,
    BallbarError,
    BallbarFigures,
    ballbar_figures,
    check_settings,
)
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
        polar: Each arc's figures with its label, for the polar plot.
        circle_settings: The evaluation settings of the circles (approach left out, spike
            window, centre), JSON-ready.
    """

    result: RunResult | PartRunResult
    duplicates: int
    circles: list[dict[str, Any]]
    polar: list[bag_plots.PolarTrace]
    circle_settings: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON-ready report (the results.json keys, plus circles and duplicates)."""
        return {**self.result.to_dict(), "duplicates": self.duplicates,
                "circles": self.circles, "circles_by_direction": by_direction(self.circles),
                "circle_settings": self.circle_settings}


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


def circle_entry(index: int, arc: Arc, figures: BallbarFigures) -> dict[str, Any]:
    """Return the JSON entry of one arc's figures (µm; G, F max/min after ISO 230-4)."""
    return {"segment": index, "direction": "cw" if arc.clockwise else "ccw",
            "radius_mm": arc.radius, "full_circle": bool(arc.is_full_circle),
            "samples": int(figures.deviation_um.size),
            "approach_samples": figures.approach_samples,
            "approach_deg": figures.approach_deg, "evaluated_sweep_deg": figures.sweep_deg,
            "centre": figures.centre, "centre_offset_um": list(figures.centre_offset_um),
            "radius_error_um": figures.radius_error_um,
            "circular_deviation_um": figures.circular_deviation_um,
            "radial_max_um": figures.radial_max_um,
            "radial_min_um": figures.radial_min_um,
            "radial_median_um": figures.radial_median_um,
            "reversal_spike_um": {f"{r.angle_deg:g}": r.height_um for r in figures.reversals},
            "reversal_axis": {f"{r.angle_deg:g}": r.axis for r in figures.reversals},
            "max_reversal_spike_um": figures.max_spike_um}


def by_direction(circles: Sequence[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Return per direction (cw/ccw) the worst G, F max, F min and |spike| of its arcs, µm."""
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


def _circles(program: Program, ts: float, measured: np.ndarray, approach_deg: float,
             window_deg: float) -> tuple[list[dict[str, Any]], list[bag_plots.PolarTrace],
                                         list[dict[str, Any]]]:
    """The figures of every arc: JSON entries, polar traces, and the arcs too short for them."""
    segment = sample_program(program, dt=ts).segment
    circles, polar, skipped = [], [], []
    for index, seg in enumerate(program.segments):
        if not (isinstance(seg, Arc) and np.any(segment == index)):
            continue
        try:
            figures = ballbar_figures(seg, measured[segment == index],
                                      approach_deg=approach_deg, window_deg=window_deg)
        except BallbarError as error:
            skipped.append({"segment": index, "reason": str(error)})
            continue
        circles.append(circle_entry(index, seg, figures))
        direction = "cw" if seg.clockwise else "ccw"
        polar.append(bag_plots.PolarTrace(f"{index} arc {direction} R{seg.radius:g}",
                                          seg.radius, figures))
    return circles, polar, skipped


def compute_report(run: RecordedRun, *, settle_time: float = 0.2,
                   approach_deg: float = APPROACH_DEG,
                   window_deg: float = SPIKE_WINDOW_DEG) -> Report:
    """Evaluate a recorded run: the monitor's metrics and the circular-test figures.

    Args:
        run: The bag's content.
        settle_time: s into a cruise phase before samples count as steady.
        approach_deg: Travel after each arc's programmed start left out of its circular
            figures and polar trace (deg, 0 <= value < sweep; :data:`APPROACH_DEG`).
        window_deg: Width of the reversal-spike windows (deg, 0 < value <= 90).

    Raises:
        BagError: the run description or the joint states do not make a complete run.
        BallbarError: ``approach_deg`` or ``window_deg`` is out of its range.
    """
    check_settings(approach_deg, window_deg)
    settings = {"approach_deg": approach_deg, "spike_window_deg": window_deg,
                "centre": "least squares (programmed for arcs evaluated over < 180 deg)"}
    program, ts, axes, n = _run_description(run.program_text)
    measured, duplicates = measured_positions(run, ts, axes, n)
    try:
        part = parse_part(run.program_text)
    except PathError as error:
        raise BagError(f"/cnc/program: {error}") from error
    if part is not None:  # a G-code part: against the commanded path, no circle figures
        return Report(evaluate_part_run(program, ts, tuple(axes), measured, part), duplicates,
                      [], [], settings)
    result = evaluate_run(program, ts, tuple(axes), measured, settle_time=settle_time)
    circles, polar, skipped = _circles(program, ts, measured, approach_deg, window_deg)
    return Report(result, duplicates, circles, polar, {**settings, "skipped": skipped})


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
    if isinstance(result, PartRunResult):  # G-code: block starts labelled with their lines
        ticks = line_ticks(time_s, result.line)
        return [json_path,
                bag_plots.plot_xy(path, magnified, gain, out / "xy_path.png"),
                bag_plots.plot_error_time(time_s, result.contour_error_um, ticks[0],
                                          out / "contour_error.png", line_labels=ticks[1])]
    spans = segment_spans(result.program, result.ts, time_s)
    return [json_path,
            bag_plots.plot_xy(path, magnified, gain, out / "xy_path.png"),
            bag_plots.plot_error_time(time_s, result.contour_error_um,
                                      [s.start_s for s in spans[1:]],
                                      out / "contour_error.png", spans=spans),
            bag_plots.plot_polar(report.polar, out / "polar.png")]


def segment_label(index: int, seg: Line | Arc) -> str:
    """Return a segment's label: "0 line", "1 arc ccw R10" (index as in the summary table)."""
    if isinstance(seg, Arc):
        return f"{index} arc {'cw' if seg.clockwise else 'ccw'} R{seg.radius:g}"
    return f"{index} line"


def segment_spans(program: Program, ts: float, time_s: np.ndarray) -> list[bag_plots.Span]:
    """Return the time span and label of each segment on the sample grid, then the end hold."""
    segment = sample_program(program, dt=ts).segment
    spans = []
    for index in range(-1, len(program.segments)):
        on = np.flatnonzero(segment == index)
        if on.size:
            label = "end hold" if index < 0 else segment_label(index, program.segments[index])
            spans.append(bag_plots.Span(float(time_s[on[0]]), float(time_s[on[-1]]), label))
    return sorted(spans, key=lambda s: s.start_s)


def format_circles(circles: Sequence[dict[str, Any]]) -> str:
    """Return one summary line per circle (µm)."""
    lines = []
    for c in circles:
        spikes = ", ".join(f"{c['reversal_axis'][a]} at {a} deg {v:+.3f}"
                           for a, v in c["reversal_spike_um"].items()) or "-"
        dx, dy = c["centre_offset_um"]
        lines.append(f"circle seg {c['segment']} {c['direction']} R={c['radius_mm']:g} mm "
                     f"(first {c['approach_deg']:g} deg, {c['approach_samples']} samples, left "
                     f"out): circular deviation G {c['circular_deviation_um']:.3f} um, radial "
                     f"deviation F {c['radial_min_um']:+.3f}..{c['radial_max_um']:+.3f} um "
                     f"about the {c['centre'].replace('_', '-')} centre (offset {dx:+.3f}, "
                     f"{dy:+.3f} um), reversal spikes: {spikes}")
    return "\n".join(lines)


def _progress(done: int, total: int) -> None:
    step = max(1, total // PROGRESS_STEPS)
    if done % step == 0 or done == total:
        print(f"report: read {done}/{total} joint_states messages", flush=True)


def run(args: argparse.Namespace) -> int:
    """Write the report of ``args.bag``; return the exit code (2: unusable bag)."""
    try:
        approach = APPROACH_DEG if args.approach_deg is None else args.approach_deg
        report = compute_report(read_run(args.bag, _progress), settle_time=args.settle_time,
                                approach_deg=approach)
    except (BagError, BallbarError) as error:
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
