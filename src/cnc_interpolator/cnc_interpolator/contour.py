"""Geometric contour error and axis following errors.

The contour error of a measured point is its shortest Euclidean distance to the programmed
path geometry (the minimum over all segments), independent of time: a point that lags behind
the reference but lies on the path has zero contour error. The following error of an axis is
reference minus measured position at the same sample.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ._validation import FloatArray, as_points
from .errors import ParameterError
from .geometry import Arc, Segment

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["INDEXED_ABOVE", "bounding_boxes", "contour_error", "signed_axis_errors"]


INDEXED_ABOVE = 32
"""Paths of more segments are searched through segment bounding boxes (same result)."""
_CHUNK = 256
_MARGIN_MM = 1.0


def contour_error(segments: Sequence[Segment], points: npt.ArrayLike) -> FloatArray:
    """Return the exact geometric contour error of each point in mm.

    For long paths (more than :data:`INDEXED_ABOVE` segments) the points are taken in chunks
    of consecutive samples, and each chunk is measured against the segments whose bounding
    boxes lie within 1 mm of the chunk's; points farther than that from every such segment
    are measured against all of them. Every segment that could be nearest is measured, so
    the result equals the plain minimum over all segments.

    Args:
        segments: The path geometry (at least one valid segment), e.g. ``program.segments``.
        points: Measured positions in mm, shape (N, 2), finite.

    Returns:
        Shortest distance from each point to the path in mm, shape (N,).

    Raises:
        ParameterError: If there are no segments or ``points`` is not a finite (N, 2) array.
    """
    if len(segments) == 0:
        raise ParameterError("contour_error needs at least 1 segment, got 0")
    pts = as_points(points, name="points")
    if len(segments) <= INDEXED_ABOVE:
        return _nearest(segments, pts)
    boxes = bounding_boxes(segments)
    error = np.empty(pts.shape[0])
    for start in range(0, pts.shape[0], _CHUNK):
        chunk = pts[start:start + _CHUNK]
        low, high = chunk.min(axis=0) - _MARGIN_MM, chunk.max(axis=0) + _MARGIN_MM
        near = np.flatnonzero((boxes[:, 0] <= high[0]) & (boxes[:, 2] >= low[0])
                              & (boxes[:, 1] <= high[1]) & (boxes[:, 3] >= low[1]))
        part = (_nearest([segments[int(i)] for i in near], chunk) if near.size
                else np.full(chunk.shape[0], np.inf))
        far = part > _MARGIN_MM
        if far.any():
            part[far] = _nearest(segments, chunk[far])
        error[start:start + _CHUNK] = part
    return error


def _nearest(segments: Sequence[Segment], pts: FloatArray) -> FloatArray:
    """Return the minimum distance (mm) of each point over ``segments``."""
    error = segments[0].distance(pts)
    for segment in segments[1:]:
        np.minimum(error, segment.distance(pts), out=error)
    return error


def bounding_boxes(segments: Sequence[Segment]) -> FloatArray:
    """Return (x_min, y_min, x_max, y_max) per segment in mm (whole circle for arcs)."""
    boxes = np.empty((len(segments), 4))
    for i, seg in enumerate(segments):
        if isinstance(seg, Arc):
            r = max(seg.start_radius, seg.end_radius)
            cx, cy = seg.center
            boxes[i] = (cx - r, cy - r, cx + r, cy + r)
        else:
            boxes[i] = (min(seg.start[0], seg.end[0]), min(seg.start[1], seg.end[1]),
                        max(seg.start[0], seg.end[0]), max(seg.start[1], seg.end[1]))
    return boxes


def signed_axis_errors(reference: npt.ArrayLike, measured: npt.ArrayLike) -> FloatArray:
    """Return the per-axis following errors ``reference - measured`` in mm.

    Args:
        reference: Reference positions in mm, shape (N, 2).
        measured: Measured positions in mm, shape (N, 2).

    Returns:
        Following errors (X, Y) in mm, shape (N, 2).

    Raises:
        ParameterError: If the arrays are not finite (N, 2) arrays of the same shape.
    """
    ref = as_points(reference, name="reference")
    meas = as_points(measured, name="measured")
    if ref.shape != meas.shape:
        raise ParameterError(
            f"reference has shape {ref.shape} but measured has shape {meas.shape}; they must match"
        )
    return ref - meas
