"""Signal processing over the reference preview r(k..k+P) shared by the laws.

The zero-phase Gaussian FIR low-pass filter applied over the preview (thesis §6.5.3), the
slope-limited jerk of the reference acceleration, and the past reference extrapolated at a
start or switch.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from cnc_axis_control.errors import ControllerError

__all__ = ["ReferenceHistory", "gaussian_taps", "limited_jerk", "starting_jerk"]


def gaussian_taps(cutoff_hz: float, ts: float) -> np.ndarray:
    """Return the taps h_-M..h_M of a zero-phase Gaussian low-pass with -3 dB at ``cutoff_hz``.

    H(f) = exp(-2 pi^2 sigma^2 (f Ts)^2) is 1/sqrt(2) at f = fc for
    sigma = sqrt(ln 2) / (2 pi fc Ts) samples; the taps are sampled over M = ceil(3 sigma) and
    normalised to unit DC gain. A cutoff at or above Nyquist gives the identity [1].

    Raises:
        ControllerError: the cutoff is not positive.
    """
    if not math.isfinite(cutoff_hz) or cutoff_hz <= 0.0:
        raise ControllerError(f"filter cutoff {cutoff_hz} Hz must be positive")
    if cutoff_hz >= 0.5 / ts:
        return np.ones(1)
    sigma = math.sqrt(math.log(2.0)) / (2.0 * math.pi * cutoff_hz * ts)
    half = math.ceil(3.0 * sigma)
    j = np.arange(-half, half + 1, dtype=float)
    taps = np.exp(-0.5 * (j / sigma) ** 2)
    return np.asarray(taps / taps.sum())


def limited_jerk(acceleration: npt.ArrayLike, ts: float) -> np.ndarray:
    """Return the jerk at the inner samples of ``acceleration`` (mm/s^3), slope-limited.

    j_i = minmod(a_i - a_{i-1}, a_{i+1} - a_i) / T: the smaller of the two differences when
    they agree in sign, else 0 (the minmod limiter of TVD schemes, e.g. LeVeque, *Finite Volume
    Methods for Hyperbolic Problems*, 2002, ch. 6). On smooth paths (a circle) it is the jerk
    to O(T); at a corner of a trapezoidal profile, where one difference is a step, it is 0, so
    an extrapolation with it stays exact for the piecewise-constant acceleration.
    """
    d = np.diff(np.asarray(acceleration, dtype=float))
    agree = np.sign(d[:-1]) == np.sign(d[1:])
    return np.asarray(np.where(agree, np.sign(d[1:]) * np.minimum(abs(d[:-1]), abs(d[1:])), 0.0)
                      / ts)


def starting_jerk(acceleration: npt.ArrayLike, ts: float) -> float:
    """Return the slope-limited jerk at the first sample of a preview (0 with fewer than 3)."""
    a = np.asarray(acceleration, dtype=float)
    return float(limited_jerk(a[:3], ts)[0]) if len(a) >= 3 else 0.0


class ReferenceHistory:
    """Past reference positions r(k-1), r(k-2), ... of one axis (most recent first).

    On the first sample (start or switch) the past is extrapolated from r(k), v(k), a(k) and
    the jerk j: r(k-i) = r - v t + a t^2 / 2 - j t^3 / 6 with t = i T, which is exact at rest,
    on ramps and parabolas, and on a circle to O(t^4).
    """

    def __init__(self, length: int, ts: float) -> None:
        """Keep ``length`` past samples at sample time ``ts`` (s)."""
        self.length = length
        self.ts = ts
        self.values = np.zeros(length)
        self.ready = False

    def fill(self, position: float, velocity: float, acceleration: float,
             jerk: float = 0.0) -> None:
        """Extrapolate the past from the current reference (mm, mm/s, mm/s^2, mm/s^3)."""
        t = np.arange(1, self.length + 1) * self.ts
        self.values = position - velocity * t + 0.5 * acceleration * t**2 - jerk * t**3 / 6.0
        self.ready = True

    def push(self, position: float) -> None:
        """Record r(k) once sample k is done."""
        if self.length:
            self.values = np.concatenate(([position], self.values[:-1]))
