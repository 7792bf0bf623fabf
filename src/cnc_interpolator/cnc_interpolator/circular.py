"""Circular-test figures (after ISO 230-4): radial deviation and reversal glitches, free of ROS.

For a circle of centre c and radius R traced by measured points p(k):

    e_r(k) = |p(k) - c| - R                    radial deviation (mm; > 0 outside the circle)
    F      = max e_r - min e_r                 circular deviation (the band that holds the trace)

An axis reverses where its velocity changes sign: X at the top and bottom of the circle
(90 deg, 270 deg), Y at its left and right (180 deg, 0 deg). Static friction holds the reversing
axis for a moment, which shows as a spike of e_r just after the reversal (a "quadrant glitch").
The glitch height is the largest |e_r - e_base| within ``window_deg`` after a reversal, where
e_base is the median radial deviation of the circle's steady part (so the bandwidth-limited,
constant radial error of a P loop is not counted as a glitch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cnc_interpolator.geometry import Arc

__all__ = ["CircleFigures", "circle_figures"]

_MM_TO_UM = 1000.0
_REVERSALS_DEG = (0.0, 90.0, 180.0, 270.0)


@dataclass(frozen=True)
class CircleFigures:
    """Radial figures of one circle, in µm.

    Attributes:
        radial_um: Radial deviation e_r per sample on the arc.
        angle_deg: Polar angle of each sample, 0..360 deg from +X (counter-clockwise).
        circular_deviation_um: max e_r - min e_r.
        mean_radial_um: Median e_r (the baseline of the glitch heights).
        glitch_um: Glitch height after each reversal angle (0, 90, 180, 270 deg).
    """

    radial_um: np.ndarray
    angle_deg: np.ndarray
    circular_deviation_um: float
    mean_radial_um: float
    glitch_um: dict[float, float]

    @property
    def max_glitch_um(self) -> float:
        """The largest glitch height."""
        return max(self.glitch_um.values(), default=math.nan)


def _angles(points: np.ndarray, centre: tuple[float, float]) -> np.ndarray:
    d = points - np.asarray(centre)
    return np.asarray(np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 360.0)


def circle_figures(arc: Arc, points: np.ndarray, *, window_deg: float = 20.0) -> CircleFigures:
    """Return the radial figures of measured ``points`` (N, 2) in mm traced along ``arc``.

    Only reversals inside the arc's sweep count; a glitch window follows the direction of
    motion (CCW: increasing angle).
    """
    radius = arc.radius
    d = points - np.asarray(arc.center)
    radial = (np.hypot(d[:, 0], d[:, 1]) - radius) * _MM_TO_UM
    angle = _angles(points, arc.center)
    base = float(np.median(radial)) if radial.size else math.nan
    sign = -1.0 if arc.clockwise else 1.0
    start = math.degrees(arc.start_angle) % 360.0
    sweep = abs(math.degrees(arc.sweep))
    glitches = {}
    for reversal in _REVERSALS_DEG:
        travelled = (sign * (reversal - start)) % 360.0
        if travelled > sweep - window_deg or travelled < 1.0:
            continue  # not crossed inside the arc (or it is where the arc starts from rest)
        after = (sign * (angle - reversal)) % 360.0
        inside = after < window_deg
        if inside.any():
            glitches[reversal] = float(np.max(np.abs(radial[inside] - base)))
    spread = float(radial.max() - radial.min()) if radial.size else math.nan
    return CircleFigures(radial, angle, spread, base, glitches)
