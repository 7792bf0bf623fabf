"""Tables and plots of the laws on the G-code parts (drawing kept apart from computing).

The contour-error plot of a part shows time on its lower axis and the G-code line numbers
along an upper axis at the samples where those blocks start, and marks each law's peak with
the line that caused it.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

    from cnc_tools.evaluation.parts import PartResult

__all__ = ["line_ticks", "parts_table", "write_parts_report"]

_MAX_TICKS = 14
_FLOOR_UM = 1e-3


def parts_table(results: Sequence[PartResult]) -> str:
    """Return the figures of every law on every part as a Markdown table."""
    lines = ["| condition | part | law | cycle s | max µm | RMS µm | blend dev µm |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {r.condition} | {r.part} | {r.law} | {r.cycle_time_s:.3f} | {r.max_um:.3f} |"
              f" {r.rms_um:.3f} | {r.blend_deviation_um:.3f} |" for r in results]
    return "\n".join(lines)


def line_ticks(time_s: np.ndarray, line: np.ndarray,
               max_ticks: int = _MAX_TICKS) -> tuple[list[float], list[str]]:
    """Return (times, labels) of the G-code line starts, at most ``max_ticks`` of them.

    Every block start is a candidate; when there are more than ``max_ticks`` they are thinned
    evenly, keeping the first.
    """
    starts = np.flatnonzero((np.diff(line, prepend=-1) != 0) & (line > 0))
    if starts.size > max_ticks:
        starts = starts[np.linspace(0, starts.size - 1, max_ticks).round().astype(int)]
    return [float(time_s[k]) for k in starts], [str(int(line[k])) for k in starts]


def _part_plot(group: Sequence[PartResult], out: Path) -> Path:
    first = group[0]
    fig, ax = plt.subplots(figsize=(9, 4))
    for r in group:
        ax.plot(r.time_s, r.contour_um, lw=0.8, label=r.law)
        k = int(np.argmax(r.contour_um))
        ax.annotate(f"line {int(r.line[k])}", (r.time_s[k], r.contour_um[k]), fontsize=6,
                    xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("contour error (µm)")
    ax.set_yscale("log")
    peak = max(float(r.contour_um.max()) for r in group)
    ax.set_ylim(_FLOOR_UM, max(10.0 * peak, 10.0 * _FLOOR_UM))  # below 1 nm: at the floor
    ax.legend(fontsize=7, ncol=2)
    top = ax.secondary_xaxis("top")
    times, labels = line_ticks(first.time_s, first.line)
    top.set_xticks(times, labels, fontsize=6)
    top.set_xlabel("G-code line")
    ax.set_title(f"{first.part}, condition ({first.condition})", fontsize=9)
    fig.tight_layout()
    path = out / f"part_{first.part}_{first.condition}.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_parts_report(results: Sequence[PartResult], out: Path) -> list[Path]:
    """Write parts_results.json, parts.md and one contour-error plot per part and condition."""
    mpl.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    json_path = out / "parts_results.json"
    json_path.write_text(json.dumps([r.row() for r in results], indent=2))
    md_path = out / "parts.md"
    md_path.write_text("# Laws on G-code parts\n\n" + parts_table(results) + "\n")
    plots = [_part_plot([r for r in results if (r.part, r.condition) == key], out)
             for key in dict.fromkeys((r.part, r.condition) for r in results)]
    return [json_path, md_path, *plots]
