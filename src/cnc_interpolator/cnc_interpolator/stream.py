"""Sampling planned spans at Ts into reference blocks, lazily (bounded memory).

Sample ``k`` lies at ``t_k = k Ts``; a span that starts at ``t0`` and lasts ``T`` (its profile
plus its dwell) owns the samples with ``t0 <= t_k < t0 + T``; during the dwell the profile's
end holds the end point at rest. For the path position ``s``, speed ``s'`` and acceleration
``s''`` of the span's profile the reference is ``p = P(s)``, ``v = T(s) s'`` and
``a = T(s) s'' + k N(s) s'^2`` with the piece's unit tangent ``T`` and curvature vector
``k N``. After the last span the end point is held for ``settle_time``; the last sample is the
end point at rest. Spans are evaluated in batches of about ``batch`` samples, all at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .geometry import Arc
from .scurve import evaluate_profiles

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

    from .planner import PlannedSpan

__all__ = ["ReferenceBlock", "sample_spans"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

_PIECE_FIELDS = ("arc", "px", "py", "ux", "uy", "r", "theta0", "sigma", "line")
_SPAN_FIELDS = ("t0", "length", "v0", "vp", "v1", "a", "j")


@dataclass(frozen=True)
class ReferenceBlock:
    """Consecutive reference samples.

    Attributes:
        start: Index ``k`` of the first sample.
        position: Positions in mm, shape (n, 2).
        velocity: Velocities in mm/s, shape (n, 2).
        acceleration: Accelerations in mm/s^2, shape (n, 2).
        line: G-code line number of the active block per sample (0 during the final hold).
    """

    start: int
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    line: IntArray

    @property
    def count(self) -> int:
        """Number of samples n."""
        return int(self.position.shape[0])


def _piece_row(piece_segment: object, line: int) -> tuple[float, ...]:
    """Return the evaluation parameters of one piece (see :data:`_PIECE_FIELDS`)."""
    if isinstance(piece_segment, Arc):
        return (1.0, piece_segment.center[0], piece_segment.center[1], 0.0, 0.0,
                piece_segment.radius, piece_segment.start_angle,
                -1.0 if piece_segment.clockwise else 1.0, float(line))
    start, end = piece_segment.start, piece_segment.end  # type: ignore[attr-defined]
    length = math.hypot(end[0] - start[0], end[1] - start[1])
    return (0.0, start[0], start[1], (end[0] - start[0]) / length,
            (end[1] - start[1]) / length, 1.0, 0.0, 0.0, float(line))


class _Batch:
    """Spans collected for one vectorized evaluation."""

    def __init__(self) -> None:
        self.spans: list[tuple[float, ...]] = []
        self.pieces: list[tuple[float, ...]] = []
        self.piece_s0: list[float] = []  # start of each piece, in batch path coordinates
        self.span_offset: list[float] = []  # batch path coordinate of each span's start
        self.first_piece: list[int] = []
        self.path = 0.0

    def add(self, planned: PlannedSpan, t0: float) -> None:
        """Append a span that starts at time ``t0`` (s)."""
        curve = planned.curve
        self.spans.append((t0, curve.length, curve.v0, curve.vp, curve.v1, curve.a_max,
                           curve.j_max))
        self.span_offset.append(self.path)
        self.first_piece.append(len(self.pieces))
        for piece, start in zip(planned.span.pieces, planned.span.starts, strict=True):
            self.pieces.append(_piece_row(piece.segment, piece.line))
            self.piece_s0.append(self.path + start)
        self.path += curve.length

    def evaluate(self, k0: int, k1: int, ts: float, batch: int) -> Iterator[ReferenceBlock]:
        """Yield samples ``k0..k1-1`` (all in this batch's spans), ``batch`` at a time."""
        span = {n: np.array(c) for n, c in zip(_SPAN_FIELDS, zip(*self.spans, strict=True),
                                               strict=True)}
        piece = {n: np.array(c) for n, c in zip(_PIECE_FIELDS, zip(*self.pieces, strict=True),
                                                strict=True)}
        for start in range(k0, k1, batch):
            yield self._evaluate(start, min(k1, start + batch), ts, span, piece)

    def _evaluate(self, k0: int, k1: int, ts: float, span: dict[str, FloatArray],
                  piece: dict[str, FloatArray]) -> ReferenceBlock:
        """Return samples ``k0..k1-1``."""
        time = np.arange(k0, k1, dtype=np.float64) * ts
        which = np.clip(np.searchsorted(span["t0"], time, side="right") - 1, 0,
                        len(self.spans) - 1)
        s, sd, sdd = evaluate_profiles(
            time - span["t0"][which], length=span["length"][which], v0=span["v0"][which],
            vp=span["vp"][which], v1=span["v1"][which], a_max=span["a"][which],
            j_max=span["j"][which])
        first = np.array(self.first_piece)
        last = np.append(first[1:], len(self.pieces)) - 1
        s_global = np.array(self.span_offset)[which] + s
        idx = np.clip(np.searchsorted(np.array(self.piece_s0), s_global, side="right") - 1,
                      first[which], last[which])
        return _geometry(k0, s_global - np.array(self.piece_s0)[idx], sd, sdd,
                         {n: v[idx] for n, v in piece.items()})


def _geometry(k0: int, ds: FloatArray, sd: FloatArray, sdd: FloatArray,
              p: dict[str, FloatArray]) -> ReferenceBlock:
    """Map path positions ``ds`` within their pieces to Cartesian samples."""
    arc = p["arc"] > 0.5
    theta = p["theta0"] + p["sigma"] * ds / p["r"]
    cos, sin = np.cos(theta), np.sin(theta)
    px = np.where(arc, p["px"] + p["r"] * cos, p["px"] + p["ux"] * ds)
    py = np.where(arc, p["py"] + p["r"] * sin, p["py"] + p["uy"] * ds)
    tx = np.where(arc, -p["sigma"] * sin, p["ux"])
    ty = np.where(arc, p["sigma"] * cos, p["uy"])
    kx = np.where(arc, -cos / p["r"], 0.0)
    ky = np.where(arc, -sin / p["r"], 0.0)
    sd2 = sd * sd
    return ReferenceBlock(
        k0, np.column_stack((px, py)), np.column_stack((tx * sd, ty * sd)),
        np.column_stack((tx * sdd + kx * sd2, ty * sdd + ky * sd2)),
        p["line"].astype(np.int64))


def _first_sample(t: float, ts: float) -> int:
    """Return the first sample index ``k`` with ``k ts >= t`` (to 1e-9 of a sample)."""
    return math.ceil(t / ts - 1e-9)


def sample_spans(spans: Iterable[PlannedSpan], *, ts: float, settle_time: float,
                 batch: int = 4096) -> Iterator[ReferenceBlock]:
    """Sample planned spans at ``ts`` and yield the reference in blocks of samples.

    Args:
        spans: Planned spans in order (e.g. from :meth:`FeedPlanner.plan`).
        ts: Sample time in s.
        settle_time: Hold at the end point after the last span, in s.
        batch: Samples evaluated at once (bounds memory).

    Yields:
        Blocks of consecutive samples, starting at k = 0, without gaps.
    """
    t0, k = 0.0, 0
    pending = _Batch()
    end = np.zeros(2)
    for planned in spans:
        pending.add(planned, t0)
        t0 += planned.duration
        end = np.asarray(planned.span.pieces[-1].segment.end, dtype=np.float64)
        k_end = _first_sample(t0, ts)
        if k_end - k >= batch:
            yield from pending.evaluate(k, k_end, ts, batch)
            k, pending = k_end, _Batch()
    k_end = _first_sample(t0, ts)
    if k_end > k:
        yield from pending.evaluate(k, k_end, ts, batch)
        k = k_end
    stop = max(k + 1, _first_sample(t0 + settle_time, ts) + 1)
    while k < stop:
        n = min(stop - k, batch)
        yield ReferenceBlock(k, np.tile(end, (n, 1)), np.zeros((n, 2)), np.zeros((n, 2)),
                             np.zeros(n, dtype=np.int64))
        k += n
