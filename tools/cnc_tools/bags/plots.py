"""Drawing of the bag report (matplotlib, Agg): the figures only, every number comes computed.

Three PNGs: the XY path with the contour deviation magnified, the contour error against time
with its segments labelled, and the polar plot of each circle's radial deviation on a scale
in µm about the nominal circle (a ballbar plot). Each ``draw_*`` function returns the
:class:`~matplotlib.figure.Figure` (so a test can read its axes); ``plot_*`` saves it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import matplotlib as mpl

mpl.use("Agg")
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import to_hex
from matplotlib.ticker import FuncFormatter, MaxNLocator
from matplotlib.transforms import blended_transform_factory

from cnc_tools.bags.ballbar import BallbarFigures

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.projections.polar import PolarAxes

__all__ = ["PolarTrace", "Span", "deviation_label", "deviation_ticks", "draw_error_time",
           "draw_polar", "plot_error_time", "plot_polar", "plot_xy"]

DPI = 120
#: Radial room inside the deviation band, as a multiple of the band (the band is the outer
#: 1 / (1 + ORIGIN_BANDS) of the plot radius).
ORIGIN_BANDS = 1.5
MIN_SCALE_UM = 1.0  # the deviation scale spans at least this much
MAX_ANNOTATED_TRACES = 2  # spike heights are written next to the spikes up to this many traces
SPIKE_TEXT_PT = 12.0  # distance of a spike's label from its peak, points
POLAR_IN = 7.5  # width of the polar figure and height of its plot part, inches
TEXT_LINE_IN = 0.16  # height of one line of figures under the plot, inches
LEGEND_COLUMNS = 4
RLABEL_DEG = 52.5  # polar angle of the deviation scale's labels (clear of the reversals)


@dataclass(frozen=True)
class PolarTrace:
    """One circle for the polar plot.

    Attributes:
        label: Legend text (direction, radius).
        radius_mm: Nominal radius, mm.
        figures: Its circular-test figures (deviation per sample, G, F, spikes).
    """

    label: str
    radius_mm: float
    figures: BallbarFigures


@dataclass(frozen=True)
class Span:
    """A labelled stretch of the time axis (one program segment).

    Attributes:
        start_s: Start, s.
        end_s: End, s.
        label: Text, e.g. "1 arc ccw R10".
    """

    start_s: float
    end_s: float
    label: str


def plot_xy(path_mm: np.ndarray, magnified_mm: np.ndarray, magnification: float,
            out: Path) -> Path:
    """Draw the programmed path (N, 2) in mm and the measured path with magnified deviation."""
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.plot(path_mm[:, 0], path_mm[:, 1], color="0.5", lw=1.0, label="programmed")
    ax.plot(magnified_mm[:, 0], magnified_mm[:, 1], color="tab:red", lw=1.0,
            label=f"measured, deviation x{magnification:g}")
    ax.set(xlabel="X [mm]", ylabel="Y [mm]", title="XY path (contour deviation magnified)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best")
    return _save(fig, out)


def _label_spans(ax: Axes, spans: Sequence[Span]) -> None:
    """Write each span's label at its middle, just under the top of the axes."""
    where = blended_transform_factory(ax.transData, ax.transAxes)
    for i, span in enumerate(spans):
        ax.text(0.5 * (span.start_s + span.end_s), 0.97 - 0.06 * (i % 2), span.label,
                transform=where, ha="center", va="top", fontsize=8,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.7", "lw": 0.5})


def draw_error_time(time_s: np.ndarray, error_um: np.ndarray, boundaries_s: Sequence[float],
                    *, line_labels: Sequence[str] = (), spans: Sequence[Span] = ()) -> Figure:
    """Draw the contour error (µm) against time (s), with segment starts as dashed lines.

    ``line_labels`` (G-code runs): the G-code line number of each boundary, shown on an
    upper time axis so a peak can be traced to its block. ``spans`` (programs): each
    segment's label ("0 line", "1 arc ccw R10", ...) written over its stretch of time.
    """
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(time_s, error_um, color="tab:blue", lw=0.8)
    for t in boundaries_s:
        ax.axvline(t, color="0.6", ls="--", lw=0.7)
    if line_labels:
        top = ax.secondary_xaxis("top")
        top.set_xticks(list(boundaries_s), list(line_labels), fontsize=6)
        top.set_xlabel("G-code line")
    if spans:
        ax.set_ylim(top=float(np.max(error_um, initial=0.0)) * 1.25 or 1.0)
        _label_spans(ax, spans)
    ax.set(xlabel="time [s]", ylabel="contour error [µm]", title="Contour error")
    ax.grid(True, lw=0.3)
    return fig


def plot_error_time(time_s: np.ndarray, error_um: np.ndarray, boundaries_s: Sequence[float],
                    out: Path, *, line_labels: Sequence[str] = (),
                    spans: Sequence[Span] = ()) -> Path:
    """Save :func:`draw_error_time` to ``out``."""
    return _save(draw_error_time(time_s, error_um, boundaries_s, line_labels=line_labels,
                                 spans=spans), out)


def deviation_ticks(low_um: float, high_um: float) -> np.ndarray:
    """Return round deviation ticks (µm), symmetric about 0, that enclose ``low_um..high_um``.

    The scale is symmetric, as on a ballbar plot, so the nominal circle (0) is the middle
    ring; it spans at least ``MIN_SCALE_UM`` on either side.
    """
    reach = max(abs(low_um), abs(high_um), MIN_SCALE_UM)
    ticks = np.asarray(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10], symmetric=True)
                       .tick_values(-reach, reach), dtype=float)
    top = float(ticks[ticks >= reach].min())
    return np.asarray(ticks[np.abs(ticks) <= top])


def deviation_label(value_um: float) -> str:
    """Return a tick label of the deviation scale: "0 µm", "+2 µm", "-2.5 µm"."""
    return "0 µm" if value_um == 0.0 else f"{value_um:+g} µm"


def _figures_line(trace: PolarTrace) -> str:
    f = trace.figures
    spikes = ", ".join(f"{r.axis}{r.angle_deg:g}° {r.height_um:+.2f}" for r in f.reversals)
    return (f"{trace.label}: G {f.circular_deviation_um:.2f} µm, F max "
            f"{f.radial_max_um:+.2f}, F min {f.radial_min_um:+.2f} µm; spikes [µm] "
            f"{spikes or '-'}; centre offset ({f.centre_offset_um[0]:+.2f}, "
            f"{f.centre_offset_um[1]:+.2f}) µm")


def _footer(traces: Sequence[PolarTrace]) -> str:
    approach = ", ".join(f"{a:g}°" for a in dict.fromkeys(t.figures.approach_deg for t in traces))
    left = ", ".join(str(n) for n in dict.fromkeys(t.figures.approach_samples for t in traces))
    centres = ", ".join(c.replace("_", "-") for c in dict.fromkeys(t.figures.centre
                                                                  for t in traces))
    return (f"G = F max - F min (ISO 230-4), F = radial deviation about the {centres} centre "
            f"and the nominal radius; the first {approach} of travel after each arc's start "
            f"(the approach after the exact stop; {left} samples) is left out; spike = "
            "residual after removing harmonics 0-2, after an axis reversal")


def _mark_spikes(ax: PolarAxes, trace: PolarTrace, color: str, *, annotate: bool) -> None:
    for r in trace.figures.reversals:
        theta = np.radians(r.peak_angle_deg)
        ax.plot([theta], [r.peak_deviation_um], marker="v", ms=6, color=color, ls="none")
        if annotate:  # written radially outward of the peak
            ax.annotate(f"{r.axis} reversal\n{r.height_um:+.2f} µm", (theta, r.peak_deviation_um),
                        xytext=(SPIKE_TEXT_PT * np.cos(theta), SPIKE_TEXT_PT * np.sin(theta)),
                        textcoords="offset points", fontsize=7, color=color,
                        ha="left" if np.cos(theta) >= 0.0 else "right",
                        va="bottom" if np.sin(theta) >= 0.0 else "top")


def _default_title(traces: Sequence[PolarTrace]) -> str:
    fitted = all(t.figures.centre == "least_squares" for t in traces)
    where = "the least-squares centre" if fitted else "each circle's centre (below)"
    return f"Circular test (ISO 230-4): radial deviation F [µm] about {where}"


def draw_polar(traces: Sequence[PolarTrace], *, title: str = "") -> Figure:
    """Draw each circle's radial deviation F (µm) about the nominal circle, as a ballbar does.

    The radial axis is the deviation itself, in µm: the nominal circle is the ring at 0 (drawn
    in black), the rings are ``deviation_ticks`` (e.g. -4, -2, 0, +2 µm), and the centre of
    the plot lies ``ORIGIN_BANDS`` band widths inside the lowest ring. G, F max and min, the
    reversal spikes (marked at their peaks) and the approach left out are written under it.
    """
    lines = [_figures_line(t) for t in traces] or ["no circle in the program"]
    legend_rows = math.ceil((len(traces) + 1) / LEGEND_COLUMNS)
    text_in = TEXT_LINE_IN * (len(lines) + legend_rows + 3)  # legend, figures, footer
    height = POLAR_IN + text_in
    fig = plt.figure(figsize=(POLAR_IN, height))
    ax: PolarAxes = fig.add_axes(  # type: ignore[assignment]
        (0.1, (text_in + 0.3) / height, 0.8, (POLAR_IN - 0.9) / height), projection="polar")
    low = min((t.figures.radial_min_um for t in traces), default=0.0)
    high = max((t.figures.radial_max_um for t in traces), default=0.0)
    ticks = deviation_ticks(low, high)
    ax.set_rorigin(float(ticks[0] - ORIGIN_BANDS * (ticks[-1] - ticks[0])))
    ax.set_rlim(float(ticks[0]), float(ticks[-1]))
    ax.set_rticks(list(ticks))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: deviation_label(float(v))))
    ax.set_rlabel_position(RLABEL_DEG)
    ax.tick_params(axis="y", labelsize=8)
    full = np.linspace(0.0, 2.0 * np.pi, 721)
    radii = ", ".join(f"R{r:g}" for r in dict.fromkeys(t.radius_mm for t in traces))
    ax.plot(full, np.zeros_like(full), color="k", lw=1.3,
            label=f"nominal circle {radii} mm (0 µm)".replace("  ", " "))
    annotate = len(traces) <= MAX_ANNOTATED_TRACES
    for trace in traces:
        f = trace.figures
        (line,) = ax.plot(np.radians(f.angle_deg), f.deviation_um, lw=0.8, label=trace.label)
        _mark_spikes(ax, trace, to_hex(line.get_color()), annotate=annotate)
    ax.set_title(title or _default_title(traces), fontsize=10)
    ax.spines["inner"].set_color("0.7")
    top = (text_in + 0.2) / height
    ax.legend(loc="upper left", bbox_to_anchor=(0.01, top), bbox_transform=fig.transFigure,
              fontsize=7, ncol=LEGEND_COLUMNS, frameon=False)
    step = TEXT_LINE_IN / height
    below = top - (legend_rows + 0.5) * step
    fig.text(0.02, below, "\n".join(lines), fontsize=6.2, va="top")
    if traces:
        fig.text(0.02, below - (len(lines) + 0.4) * step, _footer(traces), fontsize=6,
                 va="top", color="0.3", wrap=True)
    return fig


def plot_polar(traces: Sequence[PolarTrace], out: Path, *, title: str = "") -> Path:
    """Save :func:`draw_polar` to ``out``."""
    return _save(draw_polar(traces, title=title), out, tight=False)


def _save(fig: Figure, out: Path, *, tight: bool = True) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    if tight:
        fig.tight_layout()
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out
