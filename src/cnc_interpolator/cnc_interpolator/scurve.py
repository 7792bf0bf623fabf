"""Jerk-limited ("double S") 1-D feed profiles between junction speeds, zero end accelerations.

A span of path length ``L`` (mm) starts at speed ``v0`` and ends at ``v1`` (mm/s) with zero
path acceleration at both ends; it ramps to a peak speed ``vp >= max(v0, v1)``, cruises, and
ramps down. Each ramp changes the speed by ``D`` with jerk ``+-J`` (mm/s^3) and acceleration
at most ``A`` (mm/s^2) (Biagiotti & Melchiorri, "Trajectory Planning for Automatic Machines
and Robots", 2008, sec. 3.4, the double S with null end accelerations):

* ``D >= A^2 / J``: jerk phases of ``A / J`` and a constant-acceleration phase, duration
  ``T = D / A + A / J``;
* ``D <  A^2 / J``: two jerk phases of ``sqrt(D / J)``, peak acceleration ``sqrt(D J)``,
  ``T = 2 sqrt(D / J)``.

The speed is symmetric about the ramp's midpoint, so the ramp covers ``(v_a + v_b) T / 2``.
Zero acceleration at the junctions is what lets consecutive spans join without an acceleration
step; the look-ahead planner merges segments into long spans so that this costs little time.
This closed form (instead of ruckig's general time-optimal solver) gives the distance needed
for a speed change and its inverse in O(1), which the backward/forward passes need for every
junction, and a vectorized evaluation over many spans at once; between two speeds with zero
end accelerations the time-optimal jerk-limited ramp is this double S.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "SCurve",
    "evaluate_profiles",
    "peak_speed",
    "peak_speeds",
    "ramp_distance",
    "ramp_time",
    "reachable_speed",
]


def ramp_time(delta_v: float, a_max: float, j_max: float) -> float:
    """Return the duration (s) of a ramp changing the speed by ``|delta_v|`` (mm/s)."""
    d = abs(delta_v)
    if d * j_max >= a_max * a_max:
        return d / a_max + a_max / j_max
    return 2.0 * math.sqrt(d / j_max)


def ramp_distance(v_a: float, v_b: float, a_max: float, j_max: float) -> float:
    """Return the path length (mm) of a ramp from ``v_a`` to ``v_b`` (mm/s)."""
    return 0.5 * (v_a + v_b) * ramp_time(v_b - v_a, a_max, j_max)


def reachable_speed(v_b: float, length: float, a_max: float, j_max: float) -> float:
    """Return the highest speed ``v >= v_b`` (mm/s) a ramp turns into ``v_b`` within ``length``.

    Solves ``ramp_distance(v, v_b) = length``: a quadratic in ``D = v - v_b`` with a constant
    acceleration phase, else the cubic ``J u^3 + 2 v_b u - L = 0`` with ``u = sqrt(D / J)``.
    The same value is the highest speed reachable from ``v_b`` by accelerating over ``length``.
    """
    if length <= 0.0:
        return v_b
    # Constant-acceleration case: D^2/(2A) + D (v_b/A + A/(2J)) + (v_b A/J - L) = 0.
    b = v_b / a_max + a_max / (2.0 * j_max)
    c = v_b * a_max / j_max - length
    d = a_max * (-b + math.sqrt(b * b - 2.0 * c / a_max))
    if d * j_max >= a_max * a_max:
        return v_b + d
    u = (length / j_max) ** (1.0 / 3.0)  # root for v_b = 0, refined by Newton's method
    p = 2.0 * v_b / j_max
    q = length / j_max
    u = min(u, q / p) if p > 0.0 else u
    for _ in range(30):
        f = u * u * u + p * u - q
        step = f / (3.0 * u * u + p)
        u -= step
        if abs(step) <= 1e-15 * max(u, 1e-30):
            break
    return float(v_b + j_max * u * u)


def peak_speed(v0: float, v1: float, length: float, *, v_max: float, a_max: float,
               j_max: float) -> float:
    """Return the highest peak speed (mm/s) of a span: ramps to it and back fit in ``length``.

    Bisection on the monotonic ``ramp_distance(v0, vp) + ramp_distance(vp, v1)``; the result
    is at most ``v_max`` and at least ``max(v0, v1)``.
    """
    low = max(v0, v1)
    if ramp_distance(v0, v_max, a_max, j_max) + ramp_distance(v_max, v1, a_max, j_max) <= length:
        return v_max
    high = v_max
    for _ in range(60):
        mid = 0.5 * (low + high)
        if ramp_distance(v0, mid, a_max, j_max) + ramp_distance(mid, v1, a_max, j_max) <= length:
            low = mid
        else:
            high = mid
        if high - low <= 1e-12 * max(high, 1.0):
            break
    return low


def peak_speeds(v0: FloatArray, v1: FloatArray, length: FloatArray, *, v_max: FloatArray,
                a_max: FloatArray, j_max: FloatArray, iterations: int = 60) -> FloatArray:
    """Vectorized :func:`peak_speed`: bisection on many spans at once (same result)."""
    low = np.maximum(v0, v1)
    high = np.asarray(v_max, dtype=np.float64).copy()
    a_max, j_max = np.broadcast_arrays(a_max, j_max, low)[:2]
    done = _RampPair(v0, v1, a_max, j_max).fits(high, length)
    result = np.where(done, high, low)
    todo = np.flatnonzero(~done)
    if todo.size == 0:
        return result
    ramps = _RampPair(v0[todo], v1[todo], a_max[todo], j_max[todo])
    length, low, high = length[todo], low[todo], high[todo]
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        ok = ramps.fits(mid, length)
        low = np.where(ok, mid, low)
        high = np.where(ok, high, mid)
        if np.all(high - low <= 1e-12 * np.maximum(high, 1.0)):
            break
    result[todo] = low
    return result


class _RampPair:
    """The ramps ``v0 -> vp`` and ``vp -> v1`` of many spans, evaluated as one array.

    Both ramps of every span are stacked (first all the up ramps, then all the down ramps),
    so that each step of the bisection in :func:`peak_speeds` is one pass of
    :func:`_ramp_times`, with the limit-only terms computed once.
    """

    def __init__(self, v0: FloatArray, v1: FloatArray, a_max: FloatArray,
                 j_max: FloatArray) -> None:
        self.ends = np.concatenate((v0, v1))
        self.a_max = np.concatenate((a_max, a_max))
        self.j_max = np.concatenate((j_max, j_max))
        self.a_squared = self.a_max * self.a_max
        self.a_over_j = self.a_max / self.j_max

    def fits(self, vp: FloatArray, length: FloatArray) -> npt.NDArray[np.bool_]:
        """Return where the ramps to peak speeds ``vp`` (mm/s) and back fit in ``length``."""
        peak = np.concatenate((vp, vp))
        d = np.abs(peak - self.ends)
        times = np.where(d * self.j_max >= self.a_squared, d / self.a_max + self.a_over_j,
                         2.0 * np.sqrt(d / self.j_max))
        distance = 0.5 * (self.ends + peak) * times
        n = vp.shape[0]
        return np.asarray(distance[:n] + distance[n:] <= length)


def _ramp_eval(t: FloatArray, v_a: FloatArray, v_b: FloatArray, a_max: FloatArray,
               j_max: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return (s, v, a) of ramps from ``v_a`` to ``v_b`` at local times ``t`` in [0, T].

    All arguments are arrays of one shape (or broadcast to it): one ramp per element.
    """
    sign = np.where(v_b >= v_a, 1.0, -1.0)
    d = np.abs(v_b - v_a)
    long_ramp = d * j_max >= a_max * a_max
    t_j = np.where(long_ramp, a_max / j_max, np.sqrt(d / j_max))
    t_c = np.where(long_ramp, d / a_max - a_max / j_max, 0.0)
    a_p = np.where(long_ramp, a_max, j_max * t_j)
    total = 2.0 * t_j + t_c
    tau = np.clip(total - t, 0.0, t_j)
    t2 = np.clip(t - t_j, 0.0, t_c)
    t1 = np.clip(t, 0.0, t_j)
    u_end1 = 0.5 * j_max * t_j * t_j
    first = t < t_j
    third = t >= t_j + t_c
    u = np.where(first, 0.5 * j_max * t1 * t1, u_end1 + a_p * t2)
    big_u = np.where(first, j_max * t1**3 / 6.0,
                     j_max * t_j**3 / 6.0 + u_end1 * t2 + 0.5 * a_p * t2 * t2)
    acc = np.where(first, j_max * t1, a_p)
    u = np.where(third, d - 0.5 * j_max * tau * tau, u)
    big_u = np.where(third, 0.5 * d * total - (d * tau - j_max * tau**3 / 6.0), big_u)
    acc = np.where(third, j_max * tau, acc)
    return v_a * t + sign * big_u, v_a + sign * u, sign * acc


def _ramp_times(delta_v: FloatArray, a_max: FloatArray, j_max: FloatArray) -> FloatArray:
    """Vectorized :func:`ramp_time`."""
    d = np.abs(delta_v)
    return np.where(d * j_max >= a_max * a_max, d / a_max + a_max / j_max,
                    2.0 * np.sqrt(d / j_max))


def evaluate_profiles(t: FloatArray, *, length: FloatArray, v0: FloatArray, vp: FloatArray,
                      v1: FloatArray, a_max: FloatArray, j_max: FloatArray
                      ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Evaluate many span profiles at once: one (span, local time) pair per element.

    Args:
        t: Local times in s (clipped to each profile's duration).
        length: Span lengths in mm.
        v0: Start speeds in mm/s.
        vp: Peak speeds in mm/s.
        v1: End speeds in mm/s.
        a_max: Acceleration limits in mm/s^2.
        j_max: Jerk limits in mm/s^3.

    Returns:
        Path position (mm, clipped to ``[0, length]``), speed (mm/s), acceleration (mm/s^2).
    """
    t_up = _ramp_times(vp - v0, a_max, j_max)
    t_dn = _ramp_times(vp - v1, a_max, j_max)
    d_up = 0.5 * (v0 + vp) * t_up
    d_dn = 0.5 * (vp + v1) * t_dn
    safe_vp = np.where(vp > 0.0, vp, 1.0)
    t_cr = np.where(vp > 0.0, np.maximum(length - d_up - d_dn, 0.0) / safe_vp, 0.0)
    tt = np.clip(t, 0.0, t_up + t_cr + t_dn)
    s_up, v_up, a_up = _ramp_eval(np.minimum(tt, t_up), v0, vp, a_max, j_max)
    s_dn, v_dn, a_dn = _ramp_eval(np.maximum(tt - t_up - t_cr, 0.0), vp, v1, a_max, j_max)
    in_up = tt < t_up
    in_down = tt >= t_up + t_cr
    s = np.where(in_up, s_up, np.where(in_down, length - d_dn + s_dn, d_up + vp * (tt - t_up)))
    v = np.where(in_up, v_up, np.where(in_down, v_dn, vp))
    a = np.where(in_up, a_up, np.where(in_down, a_dn, 0.0))
    return np.clip(s, 0.0, length), v, a


class SCurve(NamedTuple):
    """The feed profile of one span: ramp ``v0 -> vp``, cruise at ``vp``, ramp ``vp -> v1``.

    A named tuple: the planner builds one per span.

    Attributes:
        length: Span length in mm.
        v0: Start speed in mm/s.
        vp: Peak (cruise) speed in mm/s.
        v1: End speed in mm/s.
        a_max: Acceleration limit in mm/s^2.
        j_max: Jerk limit in mm/s^3.
    """

    length: float
    v0: float
    vp: float
    v1: float
    a_max: float
    j_max: float

    @property
    def t_up(self) -> float:
        """Duration of the first ramp in s."""
        return ramp_time(self.vp - self.v0, self.a_max, self.j_max)

    @property
    def t_down(self) -> float:
        """Duration of the last ramp in s."""
        return ramp_time(self.vp - self.v1, self.a_max, self.j_max)

    @property
    def t_cruise(self) -> float:
        """Duration of the cruise in s (0 if the span is all ramps)."""
        ramps = (ramp_distance(self.v0, self.vp, self.a_max, self.j_max)
                 + ramp_distance(self.vp, self.v1, self.a_max, self.j_max))
        rest = max(self.length - ramps, 0.0)
        return rest / self.vp if self.vp > 0.0 else 0.0

    @property
    def duration(self) -> float:
        """Total duration in s."""
        return self.t_up + self.t_cruise + self.t_down

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return path position (mm), speed (mm/s) and acceleration (mm/s^2) at local ``t`` (s).

        ``t`` is clipped to ``[0, duration]``; ``s`` is clipped to ``[0, length]``.
        """
        tt = np.asarray(t, dtype=np.float64)
        full = np.full(tt.shape, 1.0)
        return evaluate_profiles(tt, length=self.length * full, v0=self.v0 * full,
                                 vp=self.vp * full, v1=self.v1 * full,
                                 a_max=self.a_max * full, j_max=self.j_max * full)
