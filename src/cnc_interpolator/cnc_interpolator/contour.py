"""Geometric contour error and axis following errors.

The contour error of a measured point is its shortest Euclidean distance to the programmed
path geometry (the minimum over all segments), independent of time: a point that lags behind
the reference but lies on the path has zero contour error. The following error of an axis is
reference minus measured position at the same sample.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ._validation import FloatArray, as_points
from .errors import ParameterError
from .geometry import Segment

__all__ = ["contour_error", "signed_axis_errors"]


def contour_error(segments: Sequence[Segment], points: npt.ArrayLike) -> FloatArray:
    """Return the exact geometric contour error of each point in mm.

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
    error = segments[0].distance(pts)
    for segment in segments[1:]:
        np.minimum(error, segment.distance(pts), out=error)
    return error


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
