"""Drawing of the bag report (matplotlib, Agg): the figures only, every number comes computed.

Three PNGs: the XY path with the contour deviation magnified, the contour error against time,
and the polar radial-deviation plot of each circle.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib as mpl

mpl.use("Agg")
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

    from matplotlib.figure import Figure

__all__ = ["PolarTrace", "plot_error_time", "plot_polar", "plot_xy"]

DPI = 120


@dataclass(frozen=True)
class PolarTrace:
    """One circle's radial deviation for the polar plot.

    Attributes:
        label: Legend text.
        angle_deg: Polar angle per sample, deg.
        radial_um: Radial deviation per sample, µm.
    """

    label: str
    angle_deg: np.ndarray
    radial_um: np.ndarray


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


def plot_error_time(time_s: np.ndarray, error_um: np.ndarray, boundaries_s: Sequence[float],
                    out: Path, *, line_labels: Sequence[str] = ()) -> Path:
    """Draw the contour error (µm) against time (s), with segment starts as dashed lines.

    ``line_labels`` (G-code runs): the G-code line number of each boundary, shown on an
    upper time axis so a peak can be traced to its block.
    """
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(time_s, error_um, color="tab:blue", lw=0.8)
    for t in boundaries_s:
        ax.axvline(t, color="0.6", ls="--", lw=0.7)
    if line_labels:
        top = ax.secondary_xaxis("top")
        top.set_xticks(list(boundaries_s), list(line_labels), fontsize=6)
        top.set_xlabel("G-code line")
    ax.set(xlabel="time [s]", ylabel="contour error [µm]", title="Contour error")
    ax.grid(True, lw=0.3)
    return _save(fig, out)


def plot_polar(traces: Sequence[PolarTrace], out: Path) -> Path:
    """Draw each circle's radial deviation on polar axes, offset so the band shows.

    The radius drawn is ``e_r - min(e_r) + band`` in µm (band = the largest circular
    deviation, at least 1 µm), so the reference circle is the inner ring.
    """
    fig = plt.figure(figsize=(7, 7))
    ax = fig.add_subplot(projection="polar")
    low = min((float(np.min(t.radial_um)) for t in traces if t.radial_um.size), default=0.0)
    band = max((float(np.ptp(t.radial_um)) for t in traces if t.radial_um.size), default=1.0)
    band = max(band, 1.0)
    for trace in traces:
        ax.plot(np.radians(trace.angle_deg), trace.radial_um - low + band, lw=0.8,
                label=trace.label)
    ax.set_title(f"Radial deviation (inner ring = {low:.2f} µm, scale µm)")
    if traces:
        ax.legend(loc="lower left", fontsize=8)
    return _save(fig, out)


def _save(fig: Figure, out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out
