"""The view's pure core: decimation, frames of one sample, the magnified XY path, law switches.

The graph runs at the sample rate (1 kHz); a display needs about 50 frames per second. The view
keeps only the samples it will show: those with ``k % every == 0`` (:class:`Decimator`). A
:class:`FrameAssembler` collects, for each such sample, what the graph carried at that sample:
the measured positions (``/cnc/joint_states``, or the echo of them that every axis's command
carries), the reference (``/cnc/reference`` chunks) and every axis's command (the axis nodes
publish those of the displayed samples on ``/cnc/<axis>/display``, by the same rule,
:func:`cnc_common.interface.display_every`). A frame is complete once all are in; the
following error is ``reference - measured`` (mm, shown in µm).

The XY path with the deviation magnified (as the report draws it, ISO 230-4 style): each measured
point p moves to ``q + M (p - q)``, q its nearest point on the programmed path (exact, from the
segments' geometry) and M the magnification. ``|p - q|`` is the exact contour error, the same
figure :func:`cnc_interpolator.contour.contour_error` gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cnc_common.errors import ConfigError
from cnc_common.interface import display_every
from cnc_interpolator.contour import bounding_boxes
from cnc_interpolator.geometry import Arc

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from cnc_interpolator.geometry import Segment

__all__ = [
    "MM_TO_UM",
    "Decimator",
    "Frame",
    "FrameAssembler",
    "LawTracker",
    "PathMagnifier",
    "frame_payloads",
]

MM_TO_UM = 1000.0
KEEP_SAMPLES = 5000  # incomplete frames older than this many samples behind the newest are dropped


@dataclass(frozen=True)
class Decimator:
    """Which samples a display of ``rate_hz`` shows at sample time ``ts``.

    Attributes:
        ts: Sample time, s.
        rate_hz: Display rate, Hz (about 50).
    """

    ts: float
    rate_hz: float

    def __post_init__(self) -> None:
        """Check the rate lies between 1 Hz and the sample rate."""
        if not math.isfinite(self.ts) or self.ts <= 0.0:
            raise ConfigError(f"view: sample time ts={self.ts!r} s must be positive")
        if not 1.0 <= self.rate_hz <= 1.0 / self.ts:
            raise ConfigError(f"view: display rate {self.rate_hz!r} Hz must be within 1 Hz and "
                              f"the sample rate {1.0 / self.ts:g} Hz")

    @property
    def every(self) -> int:
        """Samples per frame (at least 1)."""
        return display_every(self.ts, self.rate_hz)

    def wants(self, k: int) -> bool:
        """True when sample ``k`` is shown."""
        return k % self.every == 0


@dataclass
class Frame:
    """What the graph carried at sample ``k``.

    Attributes:
        k: Sample index.
        measured: Measured position per axis, mm.
        reference: Reference position per axis, mm (None until its chunk arrived).
        command: Command per axis, V.
        echo: The measured position each axis's command says it was computed from, mm.
    """

    k: int
    measured: tuple[float, ...] | None = None
    reference: tuple[float, ...] | None = None
    command: dict[str, float] = field(default_factory=dict)
    echo: dict[str, float] = field(default_factory=dict)

    def complete(self, axes: Sequence[str]) -> bool:
        """True when measurement, reference and every axis's command are in."""
        return (self.measured is not None and self.reference is not None
                and len(self.command) == len(axes))


class FrameAssembler:
    """Collects the parts of the shown samples and hands out complete frames in order."""

    def __init__(self, axes: Sequence[str], decimator: Decimator) -> None:
        """Show ``axes`` (names, in the joint order of the frames) every ``decimator.every``."""
        self.axes = tuple(axes)
        self.decimator = decimator
        self._frames: dict[int, Frame] = {}
        self._last_emitted = -1

    def _frame(self, k: int) -> Frame | None:
        if not self.decimator.wants(k) or k <= self._last_emitted:
            return None
        return self._frames.setdefault(k, Frame(k))

    def add_state(self, k: int, positions: Sequence[float]) -> None:
        """Record the measured positions (mm, axis order) of sample ``k``."""
        frame = self._frame(k)
        if frame is not None:
            frame.measured = tuple(float(p) for p in positions)

    def add_command(self, axis: str, k: int, command: float,
                    measured: float | None = None) -> None:
        """Record ``axis``'s command (V) for sample ``k`` and the measurement (mm) it echoes.

        Once every axis's echo of sample ``k`` is in, they are the frame's measured positions
        (the same values /cnc/joint_states carried).
        """
        frame = self._frame(k)
        if frame is None or axis not in self.axes:
            return
        frame.command[axis] = float(command)
        if measured is not None:
            frame.echo[axis] = float(measured)
            if frame.measured is None and len(frame.echo) == len(self.axes):
                frame.measured = tuple(frame.echo[a] for a in self.axes)

    def add_reference(self, start: int, positions: np.ndarray) -> None:
        """Record a reference chunk: ``positions[i]`` (mm, axis order) is sample ``start + i``."""
        every = self.decimator.every
        first = start + (-start) % every
        for k in range(first, start + positions.shape[0], every):
            frame = self._frame(k)
            if frame is not None:
                frame.reference = tuple(float(p) for p in positions[k - start])

    def take_complete(self) -> list[Frame]:
        """Return the complete frames, oldest first, and forget them (and stale partial ones)."""
        done = sorted(k for k, f in self._frames.items() if f.complete(self.axes))
        frames = [self._frames.pop(k) for k in done]
        if frames:
            self._last_emitted = frames[-1].k
        newest = max(self._frames, default=self._last_emitted)
        for k in [k for k in self._frames if k <= self._last_emitted or
                  k < newest - KEEP_SAMPLES]:
            del self._frames[k]
        return frames


class PathMagnifier:
    """The measured path with its deviation from the programmed path magnified.

    A frame needs one point's exact contour error and its nearest path point; both come from the
    segments' own geometry, in scalar arithmetic (a few microseconds per segment: the numpy
    routines of :func:`cnc_interpolator.contour.contour_error` cost tens of microseconds per
    call for a single point). Only segments whose bounding box lies within the nearest distance
    found so far are measured, starting from the segment nearest to the previous frame, so long
    programs cost little and the result is still the minimum over all segments.
    """

    def __init__(self, segments: Sequence[Segment], magnification: float) -> None:
        """Magnify deviations from ``segments`` ``magnification`` times.

        Raises:
            ConfigError: the magnification is not positive or there is no segment.
        """
        if not math.isfinite(magnification) or magnification <= 0.0:
            raise ConfigError(f"view: magnification={magnification!r} must be positive")
        if not segments:
            raise ConfigError("view: the program has no segment to draw")
        self.segments = segments
        self.magnification = magnification
        self._shapes = [_shape(segment) for segment in segments]
        self._boxes = bounding_boxes(segments)
        self._hint = 0

    def nearest(self, point: Sequence[float] | np.ndarray) -> tuple[tuple[float, float], float]:
        """Return the nearest path point (mm) to ``point`` (mm) and its distance (mm)."""
        x, y = float(point[0]), float(point[1])
        best_q, best_d = _nearest_on(self._shapes[self._hint], x, y)
        best_i = self._hint
        low_x, low_y, high_x, high_y = self._boxes.T
        near = np.flatnonzero((low_x <= x + best_d) & (high_x >= x - best_d)
                              & (low_y <= y + best_d) & (high_y >= y - best_d))
        for i in near.tolist():
            q, d = _nearest_on(self._shapes[i], x, y)
            if d < best_d:
                best_q, best_d, best_i = q, d, i
        self._hint = best_i
        return best_q, best_d

    def deviation(self, point: Sequence[float] | np.ndarray) -> tuple[float, tuple[float, float]]:
        """Return the contour error (µm) of the measured point p (mm) and ``q + M (p - q)``."""
        (qx, qy), distance = self.nearest(point)
        m = self.magnification
        return distance * MM_TO_UM, (qx + m * (float(point[0]) - qx),
                                     qy + m * (float(point[1]) - qy))

    def magnified(self, point: Sequence[float] | np.ndarray) -> tuple[float, float]:
        """Return ``q + M (p - q)`` for the measured point p (mm), q its nearest path point."""
        return self.deviation(point)[1]

    def contour_error_um(self, point: Sequence[float] | np.ndarray) -> float:
        """Return the exact geometric contour error of ``point`` in µm."""
        return self.nearest(point)[1] * MM_TO_UM


@dataclass(frozen=True)
class _LineShape:
    """A line from (x0, y0) along (dx, dy), in mm."""

    x0: float
    y0: float
    dx: float
    dy: float


@dataclass(frozen=True)
class _ArcShape:
    """An arc about (cx, cy) of radius r (mm) from angle a0 over ``sweep`` (rad; 0: full)."""

    cx: float
    cy: float
    r: float
    a0: float
    sweep: float
    start: tuple[float, float]
    end: tuple[float, float]


def _shape(segment: Segment) -> _LineShape | _ArcShape:
    """The scalars of ``segment`` that :func:`_nearest_on` needs."""
    if isinstance(segment, Arc):
        sweep = 0.0 if segment.is_full_circle else segment.sweep
        return _ArcShape(float(segment.center[0]), float(segment.center[1]), segment.radius,
                         segment.start_angle, sweep, (float(segment.start[0]),
                                                      float(segment.start[1])),
                         (float(segment.end[0]), float(segment.end[1])))
    x0, y0 = float(segment.start[0]), float(segment.start[1])
    return _LineShape(x0, y0, float(segment.end[0]) - x0, float(segment.end[1]) - y0)


def _nearest_on(shape: _LineShape | _ArcShape, x: float, y: float
                ) -> tuple[tuple[float, float], float]:
    """The nearest point of one segment to (x, y) and its distance (mm).

    The same rules as the segments' ``distance`` methods: a line's foot of the perpendicular is
    clamped to its end points; a point whose polar angle lies within an arc's sweep is nearest
    to the arc's radius on its own ray, any other to the nearer end point.
    """
    if isinstance(shape, _LineShape):
        rx, ry = x - shape.x0, y - shape.y0
        t = (rx * shape.dx + ry * shape.dy) / (shape.dx * shape.dx + shape.dy * shape.dy)
        t = min(1.0, max(0.0, t))
        qx, qy = shape.x0 + t * shape.dx, shape.y0 + t * shape.dy
        return (qx, qy), math.hypot(x - qx, y - qy)
    rx, ry = x - shape.cx, y - shape.cy
    rho = math.hypot(rx, ry)
    on_sweep = shape.sweep == 0.0 or (math.copysign(1.0, shape.sweep) * (
        math.atan2(ry, rx) - shape.a0)) % (2.0 * math.pi) <= abs(shape.sweep)
    if on_sweep:
        if rho == 0.0:  # the centre: every point of the circle is nearest
            return (shape.cx + shape.r, shape.cy), shape.r
        scale = shape.r / rho
        return (shape.cx + scale * rx, shape.cy + scale * ry), abs(rho - shape.r)
    d_start = math.hypot(x - shape.start[0], y - shape.start[1])
    d_end = math.hypot(x - shape.end[0], y - shape.end[1])
    return (shape.start, d_start) if d_start <= d_end else (shape.end, d_end)


@dataclass
class LawTracker:
    """The control law of each axis and its switches (from parameter changes).

    Attributes:
        laws: Axis name to the law in use.
        switches: Every switch seen: sample (the newest the view had seen), axis, from, to.
    """

    laws: dict[str, str] = field(default_factory=dict)
    switches: list[dict[str, object]] = field(default_factory=list)

    def set(self, axis: str, law: str, k: int) -> bool:
        """Record that ``axis`` runs ``law`` as of sample ``k``; return True when it changed."""
        previous = self.laws.get(axis)
        if previous == law:
            return False
        self.laws[axis] = law
        if previous is not None:
            self.switches.append({"k": k, "axis": axis, "from": previous, "to": law})
        return True

    def payload(self, k: int) -> dict[str, object]:
        """The law channel's message at sample ``k``."""
        return {"k": k, "laws": dict(self.laws), "switches": list(self.switches)}


def frame_payloads(frame: Frame, axes: Sequence[str], ts: float,
                   magnifier: PathMagnifier | None, max_error_um: float
                   ) -> dict[str, dict[str, object]]:
    """Return the JSON messages of one complete frame, by channel suffix.

    Channels: ``axis/<name>`` (position, reference, following error, command), ``contour``
    (contour error and its running maximum) and ``xy`` (measured, reference, magnified).
    """
    assert frame.measured is not None
    assert frame.reference is not None
    t = frame.k * ts
    out: dict[str, dict[str, object]] = {}
    for i, axis in enumerate(axes):
        out[f"axis/{axis}"] = {
            "k": frame.k, "time_s": t,
            "position_mm": frame.measured[i], "reference_mm": frame.reference[i],
            "following_error_um": (frame.reference[i] - frame.measured[i]) * MM_TO_UM,
            "command_v": frame.command[axis],
        }
    if magnifier is not None and len(axes) >= 2:
        point = frame.measured[:2]
        error, (mx, my) = magnifier.deviation(point)
        out["contour"] = {"k": frame.k, "time_s": t, "contour_error_um": error,
                          "max_contour_error_um": max(max_error_um, error)}
        out["xy"] = {"k": frame.k, "time_s": t,
                     "measured_mm": {"x": point[0], "y": point[1]},
                     "reference_mm": {"x": frame.reference[0], "y": frame.reference[1]},
                     "magnified_mm": {"x": mx, "y": my},
                     "magnification": magnifier.magnification}
    return out


def diagnostics_payload(k: int, statuses: Sequence[Mapping[str, object]]) -> dict[str, object]:
    """The diagnostics channel's message: the graph's /diagnostics statuses at sample ``k``."""
    return {"k": k, "status": list(statuses)}
