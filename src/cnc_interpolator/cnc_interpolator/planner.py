"""Look-ahead, jerk-limited feed planner over the commanded path, in bounded memory.

Pipeline: G-code blocks -> :func:`~cnc_interpolator.blending.blend_moves` (commanded pieces)
-> pieces with path limits (:func:`~cnc_interpolator.limits.path_limits`) and junction limits
-> spans -> look-ahead passes -> :class:`PlannedSpan` with a
:class:`~cnc_interpolator.scurve.SCurve` each.

**Junction limits** (speed in mm/s where piece ``p`` meets piece ``q``):

* 0 after G61 blocks, before dwells, at the program start and end;
* a direction change ``phi`` that is not blended steps the velocity vector by
  ``2 v sin(phi / 2)`` within one sample Ts; the planner keeps that step's finite-difference
  jerk below ``STEP_JERK_SHARE J``: ``v <= STEP_JERK_SHARE J Ts^2 / (2 sin(phi / 2))`` (in
  practice a stop, as LinuxCNC's G61 at a sharp unblended corner);
* a curvature step ``dk`` (line to arc, arc to arc of another radius) steps the acceleration by
  ``v^2 |dk|`` within one sample: ``v <= sqrt(STEP_JERK_SHARE J Ts / |dk|)``.

**Spans.** Consecutive pieces whose junction limits do not bind and whose speed limits lie
within :data:`MERGE_BAND` of each other form one span; the span's profile is one double S
from its start speed to its end speed with zero acceleration at both ends. Merging is what
lets a circle of 720 short chords run at the programmed feed.

**Look-ahead.** The planner keeps a window of at most ``window`` spans. A backward pass from
the window's end, assuming a stop there, gives every junction the highest speed from which the
machine can still stop within the planned path; a forward pass from the committed speed gives
the speeds reachable by accelerating (ramp distances with zero end accelerations are not
monotonic in the end speed, so a span that a new pass would enter more slowly keeps the
previous pass's plan, which is feasible because it stops at the previous window's end). The
window is then committed but for its last
:data:`COMMIT_KEEP`-th, which is re-planned with the next spans, so the
machine can always stop within the path planned so far, and memory stays bounded by the
window whatever the program length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .blending import CommandedPiece
from .limits import STEP_JERK_SHARE, MachineLimits, PathLimits, path_limits_of
from .pieces import PieceGeometry, piece_geometry
from .scurve import SCurve, peak_speeds, ramp_distance, reachable_speed

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

__all__ = [
    "COMMIT_KEEP",
    "DEFAULT_WINDOW",
    "MERGE_BAND",
    "FeedPlanner",
    "PieceGeometry",
    "PlannedSpan",
    "Span",
    "junction_limit",
    "piece_geometry",
]

DEFAULT_WINDOW = 256
"""Spans held by the look-ahead window."""
COMMIT_KEEP = 8
"""A full window commits all but 1/COMMIT_KEEP of its spans (they are re-planned next time)."""
MERGE_BAND = 0.95
"""Pieces join a span while their speed limits stay within this ratio of each other."""

_MM_MIN_TO_MM_S = 1.0 / 60.0


@dataclass(slots=True)
class Span:
    """Consecutive pieces planned with one feed profile.

    Attributes:
        pieces: The commanded pieces, in order.
        starts: Path position (mm) of each piece's start within the span.
        length: Span length in mm.
        speed: Speed limit (mm/s): the smallest of the pieces'.
        accel: Tangential acceleration limit (mm/s^2): the smallest of the pieces'.
        jerk: Tangential jerk limit (mm/s^3): the smallest of the pieces'.
        entry_limit: Highest speed at the junction into the span (mm/s).
        dwell: Seconds to stand still at the end (G4).
        band_top: Highest piece speed limit in the span (mm/s), for merging.
        stop_speed: Highest speed from which the span can stop within its length (mm/s);
            -1 until the planner computes it.
    """

    pieces: list[CommandedPiece] = field(default_factory=list)
    starts: list[float] = field(default_factory=list)
    length: float = 0.0
    speed: float = math.inf
    accel: float = math.inf
    jerk: float = math.inf
    entry_limit: float = 0.0
    dwell: float = 0.0
    band_top: float = 0.0
    stop_speed: float = -1.0

    def add(self, piece: CommandedPiece, length: float, lim: PathLimits) -> None:
        """Add a piece of ``length`` mm and tighten the limits."""
        self.pieces.append(piece)
        self.starts.append(self.length)
        self.length += length
        self.speed = min(self.speed, lim.speed)
        self.band_top = max(self.band_top, lim.speed)
        self.accel = min(self.accel, lim.accel)
        self.jerk = min(self.jerk, lim.jerk)


class PlannedSpan(NamedTuple):
    """A span with its planned feed profile (a named tuple: one is built per span).

    Attributes:
        span: The geometry and limits.
        curve: The 1-D feed profile along the span (s from 0 to ``span.length``).
    """

    span: Span
    curve: SCurve

    @property
    def duration(self) -> float:
        """Time of the profile plus the dwell, in s."""
        return self.curve.duration + self.span.dwell


def junction_limit(before: PieceGeometry, after: PieceGeometry, *, ts: float,
                   jerk: float) -> float:
    """Return the highest speed (mm/s) where two pieces meet (see the module docstring).

    Stops for G61 and dwells are decided by the caller; this is the geometric limit.

    Args:
        before: The piece that ends at the junction.
        after: The piece that starts there.
        ts: Sample time of the reference in s.
        jerk: Isotropic jerk limit in mm/s^3.
    """
    t_in, k_in, t_out, k_out = before.t_end, before.k_end, after.t_start, after.k_start
    limit = math.inf
    chord = math.hypot(t_out[0] - t_in[0], t_out[1] - t_in[1])  # = 2 sin(phi / 2)
    if chord > 1e-12:
        limit = STEP_JERK_SHARE * jerk * ts * ts / chord
    step = math.hypot(k_out[0] - k_in[0], k_out[1] - k_in[1])
    if step > 1e-12:
        limit = min(limit, math.sqrt(STEP_JERK_SHARE * jerk * ts / step))
    return limit


def _exit_speed(v0: float, cap: float, span: Span) -> float:
    """Return a feasible end speed of ``span`` entered at ``v0``, as high as possible <= cap.

    Accelerating: ``min(cap, reachable)``. Slowing down: ``cap`` if the ramp fits, else the
    highest speed found by bisection between 0 (the stop, which the backward pass guarantees
    to fit) and ``cap``.
    """
    a_max, j_max = span.accel, span.jerk
    length = span.length * (1.0 + 1e-12)  # v0 may be exactly reachable_speed(cap)
    if v0 <= cap:
        return min(cap, reachable_speed(v0, length, a_max, j_max))
    if ramp_distance(v0, cap, a_max, j_max) <= length:
        return cap
    low, high = 0.0, cap
    for _ in range(50):
        mid = 0.5 * (low + high)
        if ramp_distance(v0, mid, a_max, j_max) <= length:
            low = mid
        else:
            high = mid
    return low


class FeedPlanner:
    """Plans a stream of commanded pieces into jerk-limited spans (bounded memory)."""

    def __init__(self, limits: MachineLimits, *, ts: float, window: int = DEFAULT_WINDOW) -> None:
        """Set the machine limits, the reference's sample time (s) and the window (spans)."""
        if window < 2:
            raise ValueError(f"look-ahead window={window} spans must be >= 2")
        self.limits = limits
        self.ts = float(ts)
        self.window = int(window)
        self._jerk = limits.isotropic[2]
        self._carried: list[float] = []  # planned end speeds of the uncommitted spans

    def spans(self, pieces: Iterable[CommandedPiece]) -> Iterator[Span]:
        """Group pieces into spans (see the module docstring)."""
        span: Span | None = None
        previous: CommandedPiece | None = None
        before: PieceGeometry | None = None
        limits, ts, jerk = self.limits, self.ts, self._jerk
        for piece in pieces:
            geometry = piece.geometry
            if geometry is None:
                geometry = piece_geometry(piece.segment)
            rate = piece.segment.feedrate  # mm/min; None (and every G0) at the rapid feed
            feed = (limits.rapid_feed if piece.rapid or rate is None else rate) * _MM_MIN_TO_MM_S
            lim = path_limits_of(geometry.direction, geometry.radius, feed, limits)
            if previous is None or before is None or previous.stop_after or previous.dwell:
                joint = 0.0
            else:
                joint = junction_limit(before, geometry, ts=ts, jerk=jerk)
            if span is None or span.dwell != 0.0 or not self._joins(span, lim.speed, joint):
                if span is not None:
                    yield span
                span = Span(entry_limit=joint)
            span.add(piece, geometry.length, lim)
            span.dwell = piece.dwell
            previous, before = piece, geometry
        if span is not None:
            yield span

    @staticmethod
    def _joins(span: Span, speed: float, joint: float) -> bool:
        """Return ``True`` if a piece of limit ``speed`` joins ``span`` across ``joint``."""
        low, high = min(span.speed, speed), max(span.band_top, speed)
        return joint >= low >= MERGE_BAND * high

    def plan(self, pieces: Iterable[CommandedPiece]) -> Iterator[PlannedSpan]:
        """Plan the pieces; yield each span with its profile as soon as it is committed."""
        window: list[Span] = []
        self._carried = []
        v_start = 0.0
        for span in self.spans(pieces):
            window.append(span)
            if len(window) >= self.window:
                keep = max(1, len(window) // COMMIT_KEEP)
                committed = self._commit(window, v_start, len(window) - keep, final=False)
                del window[: len(committed)]
                v_start = committed[-1].curve.v1
                yield from committed
        yield from self._commit(window, v_start, len(window), final=True)

    def _commit(self, spans: list[Span], v_start: float, count: int, *,
                final: bool) -> list[PlannedSpan]:
        """Run both passes over the window's ``spans``; return the first ``count`` planned."""
        del final  # the window's end is always planned as a stop
        n = len(spans)
        entry = [0.0] * (n + 1)  # highest speed at each junction, from the backward pass
        for i in range(n - 1, -1, -1):
            s = spans[i]
            limit = min(s.entry_limit, s.speed, spans[i - 1].speed if i else s.speed)
            # With zero end accelerations the distance of a short ramp is not monotonic in
            # its end speed (a small speed change still takes ~sqrt(dv/J)), so a span may be
            # entered at the speed from which it stops, or at the speed from which it slows
            # to the next junction's limit, whichever is higher; see _exit_speed.
            # Both candidates are at least entry[i + 1], the first at least the stop speed:
            # when either bound reaches the limit, the limit it is, with no ramp to solve.
            following = entry[i + 1]
            if following >= limit:
                entry[i] = limit
                continue
            if s.stop_speed < 0.0:
                s.stop_speed = reachable_speed(0.0, s.length, s.accel, s.jerk)
            if s.stop_speed >= limit:
                entry[i] = limit
                continue
            entry[i] = min(limit, max(s.stop_speed, reachable_speed(following, s.length,
                                                                    s.accel, s.jerk)))
        speeds = [v_start]
        for i in range(n):
            s = spans[i]
            if speeds[i] <= entry[i] * (1.0 + 1e-12) or i >= len(self._carried):
                speeds.append(_exit_speed(speeds[i], min(entry[i + 1], s.speed), s))
            else:
                # Entered faster than this pass allows: stay on the previous window's plan
                # (it stops at that window's end, so it is feasible) until back below.
                speeds.append(self._carried[i])
        self._carried = speeds[count + 1 :]
        committed = spans[:count]
        peaks = peak_speeds(np.array(speeds[:count]), np.array(speeds[1 : count + 1]),
                            np.array([s.length for s in committed]),
                            v_max=np.array([s.speed for s in committed]),
                            a_max=np.array([s.accel for s in committed]),
                            j_max=np.array([s.jerk for s in committed]))
        return [PlannedSpan(s, SCurve(s.length, speeds[i], peak, speeds[i + 1], s.accel, s.jerk))
                for i, (s, peak) in enumerate(zip(committed, peaks.tolist(), strict=True))]
