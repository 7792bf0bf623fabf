"""Ballbar-style circular-test figures after ISO 230-4 (numpy and scipy only, no ROS).

A measured arc (samples p(k) in time order, mm) is judged as a ballbar test judges it:

1. **Approach left out.** An arc of a contour program starts from the exact stop that ends the
   segment before it; the samples just after that stop still carry the previous segment's
   settling (on the standard test part the first sample of the circle lies 40 µm outside it,
   back within the noise band 1° later). ISO 230-4 records a circle after a feed-in arc, so
   the samples until the machine has travelled ``approach_deg`` (default
   :data:`APPROACH_DEG`, 10°) along the arc from its programmed start are left out of every
   figure and of the polar plot; their number is reported. (The main job's circle, matched P:
   G is 42.5 µm with nothing left out, 2.33 µm leaving out 1°, 2.34 µm at 10° and at 45°.)
2. **Centre.** On the remaining samples the least-squares (Gauss) circle is fitted: the centre
   c and radius ρ that minimise Σ(|p(k) - c| - ρ)² (:func:`fit_circle`). ISO 230-4 defines G
   as the minimum radial separation of two concentric circles enclosing the path and lets
   their centre be found by a least-squares fit or as the minimum-zone centre; the
   least-squares centre is used because it is what ballbar software reports
   circularity about, it is unique and smooth in the data (the minimum-zone centre is a minimax
   solution that a single reversal spike can move), and it separates a centre offset (reported
   as ``centre_offset_um``) from the shape. The minimum-zone G is never larger than this one.
   An arc whose remaining sweep is shorter than :data:`MIN_FIT_SWEEP_DEG` (180°) does not fix a
   centre well; it is evaluated about its programmed centre instead (``centre = "programmed"``).
3. **Figures (µm)**, with the radial deviation F(k) = |p(k) - c| - R about that centre and the
   programmed (nominal) radius R, positive outside the nominal circle:

       F_max = max F(k),  F_min = min F(k)      radial deviation (ISO 230-4 F, per direction)
       G     = F_max - F_min                    circular deviation (ISO 230-4 G): the radial
                                                separation of the two circles about c that
                                                enclose the path

4. **Reversal spikes.** An axis reverses where its velocity changes sign: X at 0° and 180°
   (the circle's X extremes), Y at 90° and 270°. The smooth part of F, its harmonics of order
   0 to 2 (radius error, residual centre offset, the ellipse of unequal loop gains or
   squareness), is fitted by least squares and removed; the spike height at a reversal is the
   largest deviation of that residual, within ``window_deg`` after the reversal in the
   direction of motion, from the residual's median over ``window_deg`` before it (signed, > 0
   outward). A reversal counts when both windows lie in the evaluated samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import least_squares

if TYPE_CHECKING:
    from cnc_interpolator.geometry import Arc

__all__ = ["APPROACH_DEG", "MIN_FIT_SWEEP_DEG", "SPIKE_WINDOW_DEG", "BallbarError",
           "BallbarFigures", "Reversal", "ballbar_figures", "check_settings", "fit_circle",
           "travelled_deg"]

#: Default travel along the arc after its programmed start that is left out (deg).
APPROACH_DEG = 10.0
#: Default width of the windows after and before an axis reversal for its spike (deg).
SPIKE_WINDOW_DEG = 20.0
#: Shortest evaluated sweep for which the least-squares centre is fitted (deg).
MIN_FIT_SWEEP_DEG = 180.0

_MM_TO_UM = 1000.0
_REVERSALS = ((0.0, "X"), (90.0, "Y"), (180.0, "X"), (270.0, "Y"))
_HARMONICS = 2  # orders 0..2 form the smooth part removed before spikes are measured
_FIT_TOL = 1e-15  # least_squares tolerances (relative; the fit is far below 1e-9 µm)


class BallbarError(ValueError):
    """A circular test that cannot be evaluated (bad window, too few samples)."""


@dataclass(frozen=True)
class Reversal:
    """The spike at one axis reversal.

    Attributes:
        angle_deg: Where the axis reverses (0, 90, 180 or 270 deg from +X).
        axis: The reversing axis, "X" or "Y".
        height_um: Spike height (signed, > 0 outward), µm.
        peak_angle_deg: Polar angle of the spike's peak sample, deg.
        peak_deviation_um: Radial deviation F at that sample, µm.
    """

    angle_deg: float
    axis: str
    height_um: float
    peak_angle_deg: float
    peak_deviation_um: float


@dataclass(frozen=True)
class BallbarFigures:
    """Circular-test figures of one arc (ISO 230-4), µm unless stated.

    Attributes:
        angle_deg: Polar angle about the evaluation centre per evaluated sample (time order).
        deviation_um: Radial deviation F per evaluated sample about that centre and the
            nominal radius.
        centre: "least_squares" (fitted) or "programmed" (short arcs).
        centre_offset_um: Evaluation centre minus programmed centre (x, y).
        radius_error_um: Fitted radius minus nominal (programmed centre: mean F).
        circular_deviation_um: G = F_max - F_min.
        radial_max_um: F_max.
        radial_min_um: F_min.
        radial_median_um: Median F.
        reversals: The spikes at the axis reversals crossed, in the order crossed.
        approach_deg: Travel after the programmed start that was left out, deg.
        approach_samples: Number of samples left out.
        sweep_deg: Evaluated sweep, deg.
    """

    angle_deg: np.ndarray
    deviation_um: np.ndarray
    centre: str
    centre_offset_um: tuple[float, float]
    radius_error_um: float
    circular_deviation_um: float
    radial_max_um: float
    radial_min_um: float
    radial_median_um: float
    reversals: tuple[Reversal, ...]
    approach_deg: float
    approach_samples: int
    sweep_deg: float

    @property
    def max_spike_um(self) -> float:
        """The largest |spike height| (NaN when no reversal was crossed)."""
        return max((abs(r.height_um) for r in self.reversals), default=math.nan)


def travelled_deg(arc: Arc, points: np.ndarray) -> np.ndarray:
    """Return the travel along ``arc`` from its programmed start of each point (time order), deg.

    The polar angle about the programmed centre is unwrapped in time order, so a full circle
    ends near 360 deg; a sample lagging behind the start is slightly negative.
    """
    d = points - np.asarray(arc.center)
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    start = arc.start_angle
    start += 2.0 * math.pi * round((theta[0] - start) / (2.0 * math.pi)) if theta.size else 0.0
    sign = -1.0 if arc.clockwise else 1.0
    return np.asarray(np.degrees(sign * (theta - start)))


def fit_circle(points: np.ndarray, centre: tuple[float, float],
               radius: float) -> tuple[tuple[float, float], float]:
    """Return the least-squares circle (centre mm, radius mm) of ``points`` (N, 2) in mm.

    Minimises Σ(|p - c| - ρ)² (the geometric, Gauss fit of ISO 230-4) with Levenberg-Marquardt
    from the programmed ``centre`` and ``radius``, in coordinates relative to that centre.
    """
    q = points - np.asarray(centre)

    def residual(x: np.ndarray) -> np.ndarray:
        return np.asarray(np.hypot(q[:, 0] - x[0], q[:, 1] - x[1]) - x[2])

    def jacobian(x: np.ndarray) -> np.ndarray:
        d = q - x[:2]
        r = np.hypot(d[:, 0], d[:, 1])
        return np.column_stack([-d[:, 0] / r, -d[:, 1] / r, -np.ones_like(r)])

    fit = least_squares(residual, np.array([0.0, 0.0, radius]), jac=jacobian, method="lm",
                        ftol=_FIT_TOL, xtol=_FIT_TOL, gtol=_FIT_TOL)
    return (centre[0] + float(fit.x[0]), centre[1] + float(fit.x[1])), float(fit.x[2])


def _smooth_part(angle_deg: np.ndarray, deviation_um: np.ndarray, orders: int) -> np.ndarray:
    """The least-squares fit of harmonics 0..orders of F against the polar angle."""
    theta = np.radians(angle_deg)
    columns = [np.ones_like(theta)]
    for m in range(1, orders + 1):
        columns += [np.cos(m * theta), np.sin(m * theta)]
    basis = np.column_stack(columns)
    coefficients, *_ = np.linalg.lstsq(basis, deviation_um, rcond=None)
    return np.asarray(basis @ coefficients)


def _spikes(arc: Arc, travelled: np.ndarray, *, angle_deg: np.ndarray, deviation_um: np.ndarray,
            residual: np.ndarray, window_deg: float) -> tuple[Reversal, ...]:
    sign = -1.0 if arc.clockwise else 1.0
    start = math.degrees(arc.start_angle)
    first, last = float(travelled[0]), float(travelled[-1])
    found = []
    crossings = sorted(((sign * (reversal - start)) % 360.0, reversal, axis)
                       for reversal, axis in _REVERSALS)  # (travel where crossed, ...)
    for at, reversal, axis in crossings:
        if at - window_deg < first or at + window_deg > last:
            continue
        before = (travelled >= at - window_deg) & (travelled < at)
        after = (travelled > at) & (travelled <= at + window_deg)
        if not (before.any() and after.any()):
            continue
        rise = residual[after] - float(np.median(residual[before]))
        k = int(np.argmax(np.abs(rise)))
        index = np.flatnonzero(after)[k]
        found.append(Reversal(reversal, axis, float(rise[k]), float(angle_deg[index]),
                              float(deviation_um[index])))
    return tuple(found)


def check_settings(approach_deg: float, window_deg: float, *, sweep_deg: float = 360.0) -> None:
    """Check the evaluation windows against their ranges (and an arc's sweep, deg).

    Raises:
        BallbarError: naming the setting, its value and the range.
    """
    if not 0.0 <= approach_deg < sweep_deg:
        msg = (f"approach_deg={approach_deg:g} deg is outside 0 <= approach_deg < "
               f"{sweep_deg:g} deg" + (" (the arc's sweep)" if sweep_deg < 360.0 else ""))
        raise BallbarError(msg)
    if not 0.0 < window_deg <= 90.0:
        msg = f"window_deg={window_deg:g} deg is outside 0 < window_deg <= 90 deg"
        raise BallbarError(msg)


def ballbar_figures(arc: Arc, points: np.ndarray, *, approach_deg: float = APPROACH_DEG,
                    window_deg: float = SPIKE_WINDOW_DEG) -> BallbarFigures:
    """Return the ISO 230-4 figures of ``points`` (N, 2) in mm measured along ``arc``.

    Args:
        arc: The programmed arc (centre, nominal radius, start, direction).
        points: Measured positions in time order, mm.
        approach_deg: Travel after the programmed start left out (deg, 0 <= value < sweep).
        window_deg: Width of the spike windows after and before a reversal (deg, 0..90].

    Raises:
        BallbarError: a window is out of range, or fewer than 3 samples remain.
    """
    check_settings(approach_deg, window_deg, sweep_deg=abs(math.degrees(arc.sweep)))
    travelled = travelled_deg(arc, points)
    reached = np.flatnonzero(travelled >= approach_deg)
    skip = int(reached[0]) if reached.size else points.shape[0]
    kept, travelled = points[skip:], travelled[skip:]
    if kept.shape[0] < 3:
        msg = (f"arc leaves {kept.shape[0]} samples after approach_deg={approach_deg:g} deg "
               "(at least 3 are needed)")
        raise BallbarError(msg)
    sweep = float(travelled[-1] - travelled[0])
    fitted = sweep >= MIN_FIT_SWEEP_DEG
    centre, rho = fit_circle(kept, arc.center, arc.radius) if fitted else (arc.center, math.nan)
    d = kept - np.asarray(centre)
    deviation = (np.hypot(d[:, 0], d[:, 1]) - arc.radius) * _MM_TO_UM
    angle = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 360.0
    smooth = _smooth_part(angle, deviation, _HARMONICS if fitted else 0)
    spikes = _spikes(arc, travelled, angle_deg=angle, deviation_um=deviation,
                     residual=deviation - smooth, window_deg=window_deg)
    offset = ((centre[0] - arc.center[0]) * _MM_TO_UM, (centre[1] - arc.center[1]) * _MM_TO_UM)
    radius_error = (rho - arc.radius) * _MM_TO_UM if fitted else float(np.mean(deviation))
    high, low = float(deviation.max()), float(deviation.min())
    return BallbarFigures(angle, deviation, "least_squares" if fitted else "programmed", offset,
                          radius_error, high - low, high, low, float(np.median(deviation)),
                          spikes, approach_deg, skip, sweep)
