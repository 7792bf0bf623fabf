"""The view's pure core: decimation, frames of one sample, the magnified XY path, law switches.

The graph runs at the sample rate (1 kHz); a display needs about 50 frames per second. The view
keeps only the samples it will show: those with ``k % every == 0`` (:class:`Decimator`). A
:class:`FrameAssembler` collects, for each such sample, what the graph carried at that sample:
the measured positions (``/cnc/joint_states``, or the echo of them that every axis's command
carries), the reference (``/cnc/reference`` chunks) and every axis's command
(``/cnc/<axis>/command``). A frame is complete once all are in; the following error is
``reference - measured`` (mm, shown in µm).

The XY path with the deviation magnified (as the report draws it, ISO 230-4 style): each measured
point p moves to ``q + M (p - q)``, q its nearest point on the programmed path and M the
magnification. ``|p - q|`` is the exact contour error; its direction comes from the nearest
point of a dense polyline of the path (5 µm between vertices by default, so the direction is
off by less than a milliradian on arcs of 1 mm radius and up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from cnc_common.errors import ConfigError
from cnc_interpolator.contour import contour_error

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
        return max(1, round(1.0 / (self.ts * self.rate_hz)))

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
    """The measured path with its deviation from the programmed path magnified."""

    def __init__(self, segments: Sequence[Segment], magnification: float,
                 points_per_mm: float = 200.0) -> None:
        """Sample the path densely (``points_per_mm``) once; magnify deviations ``magnification``x.

        Raises:
            ConfigError: the magnification is not positive or there is no segment.
        """
        if not math.isfinite(magnification) or magnification <= 0.0:
            raise ConfigError(f"view: magnification={magnification!r} must be positive")
        if not segments:
            raise ConfigError("view: the program has no segment to draw")
        pieces = []
        for segment in segments:
            length = segment.length()
            n = max(2, math.ceil(length * points_per_mm) + 1)
            pieces.append(np.asarray(segment.point_at(np.linspace(0.0, length, n))))
        path = np.vstack(pieces)
        # One vertex where segments join: a zero-length edge would hide the next segment's edge
        # from the nearest-vertex search below.
        keep = np.ones(path.shape[0], dtype=bool)
        keep[1:] = np.any(np.diff(path, axis=0) != 0.0, axis=1)
        self.segments = segments
        self.magnification = magnification
        self.path = path[keep]
        self._tree = cKDTree(self.path)

    def nearest(self, point: Sequence[float] | np.ndarray) -> np.ndarray:
        """Return the nearest point (mm) of the dense polyline to ``point`` (mm)."""
        p = np.asarray(point, dtype=float)
        _, i = self._tree.query(p)
        best, best_d = self.path[i], float(np.hypot(*(p - self.path[i])))
        for j in (i - 1, i + 1):  # the two polyline edges at the nearest vertex
            if not 0 <= j < self.path.shape[0]:
                continue
            a, b = self.path[min(i, j)], self.path[max(i, j)]
            ab = b - a
            length2 = float(ab @ ab)
            t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / length2))
            q = a + t * ab
            d = float(np.hypot(*(p - q)))
            if d < best_d:
                best, best_d = q, d
        return np.asarray(best)

    def magnified(self, point: Sequence[float] | np.ndarray,
                  error_um: float | None = None) -> tuple[float, float]:
        """Return ``q + M (p - q)`` for the measured point p (mm).

        The deviation's length is the exact contour error e (:func:`contour_error`, or
        ``error_um`` when the caller has it already), its direction that from the polyline's
        nearest point: ``p + (M - 1) e u``.
        """
        p = np.asarray(point, dtype=float)
        offset = p - self.nearest(p)
        length = float(np.hypot(*offset))
        if length < 1e-12:  # on the path: nothing to magnify
            return float(p[0]), float(p[1])
        e = (self.contour_error_um(p) if error_um is None else error_um) / MM_TO_UM
        m = p + (self.magnification - 1.0) * e * offset / length
        return float(m[0]), float(m[1])

    def contour_error_um(self, point: Sequence[float] | np.ndarray) -> float:
        """Return the exact geometric contour error of ``point`` in µm."""
        return float(contour_error(self.segments, np.asarray([point], dtype=float))[0]) * MM_TO_UM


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
        error = magnifier.contour_error_um(point)
        mx, my = magnifier.magnified(point, error)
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
