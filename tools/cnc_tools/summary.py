"""The contour-error table of a run (a results.json or report.json mapping), as text.

Shared by the main job (the monitor's results) and the bag report (the same keys): one row
per segment with max, RMS and mean |contour error| and the steady-state following errors, µm.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = ["format_part_summary", "format_summary"]


def _fmt(value: float | None, width: int = 9, digits: int = 3) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:{width}.{digits}f}"


def format_part_summary(results: Mapping[str, Any]) -> str:
    """Return the summary of a G-code part run: overall figures and the worst G-code lines."""
    total, part = results["overall"], results["part"]
    lines = [f"scenario {results.get('scenario', '')}: G-code part {part.get('source', '')}",
             f"cycle time {total['cycle_time_s']:.3f} s; contour error against the commanded "
             f"path: max {total['max_um']:.3f} um, rms {total['rms_um']:.3f} um, mean "
             f"{total['mean_abs_um']:.3f} um; blend deviation from the programmed path "
             f"{total['blend_deviation_um']:.3f} um",
             "worst G-code lines (max contour error, um): " + ", ".join(
                 f"line {w['line']}: {w['max_um']:.3f}" for w in results.get("worst_lines", []))]
    return "\n".join(lines)


def format_summary(results: Mapping[str, Any]) -> str:
    """Return the per-segment table of a results file's content (G-code parts: a summary)."""
    if results.get("kind") == "gcode":
        return format_part_summary(results)
    axes = results["axes"]
    head = (f"{'segment':<10}{'samples':>8}{'max':>9}{'rms':>9}{'mean|e|':>9}{'ss max':>9}"
            + "".join(f"{'ss e_' + a:>10}" for a in axes))
    lines = [f"scenario {results.get('scenario', '')}: contour error in um "
             "(ss = steady state; e_axis = following error ref - meas)", head]
    for seg in results["segments"]:
        label = f"{seg['index']}:{seg['kind']}" if seg["index"] >= 0 else "end hold"
        lines.append(f"{label:<10}{seg['samples']:>8}{_fmt(seg['max_um'])}{_fmt(seg['rms_um'])}"
                     f"{_fmt(seg['mean_abs_um'])}{_fmt(seg['steady_max_um'])}"
                     + "".join(_fmt(v, 10) for v in seg["steady_following_um"]))
    total = results["overall"]
    lines.append(f"{'overall':<10}{results['n_samples']:>8}{_fmt(total['max_um'])}"
                 f"{_fmt(total['rms_um'])}{_fmt(total['mean_abs_um'])}")
    return "\n".join(lines)
