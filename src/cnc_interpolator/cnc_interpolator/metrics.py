"""Per-segment contour-error statistics of a measured run.

Samples are attributed to a segment by ``traj.segment`` (the final hold is its own entry with
index -1 and kind ``"hold"``), while the contour error of every sample is measured against the
whole path geometry. Steady-state figures use only samples at least ``settle_time`` into a
cruise phase (:func:`~cnc_interpolator.trajectory.steady_state_mask`). All errors are in µm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, overload

import numpy as np
import numpy.typing as npt

from ._validation import FloatArray, as_points
from .contour import contour_error, signed_axis_errors
from .errors import ParameterError
from .trajectory import SampledTrajectory, steady_state_mask

if TYPE_CHECKING:
    from collections.abc import Sequence

    from .geometry import Program

__all__ = ["HOLD_INDEX", "SegmentStats", "stats_to_dict", "summarize"]

HOLD_INDEX = -1
"""``SegmentStats.index`` (and ``SampledTrajectory.segment`` value) of the final hold."""

_MM_TO_UM = 1000.0
_NAN = float("nan")


@dataclass(frozen=True)
class SegmentStats:
    """Contour-error statistics of one segment (or the final hold).

    Attributes:
        index: Segment index, or -1 for the final hold.
        kind: ``"line"``, ``"arc"`` or ``"hold"``.
        samples: Number of samples attributed to the segment.
        max_um: Maximum contour error in µm (NaN if no samples).
        rms_um: RMS contour error in µm (NaN if no samples).
        mean_abs_um: Mean absolute contour error in µm (NaN if no samples).
        steady_max_um: Maximum contour error over the steady-state samples in µm (NaN if none).
        steady_following_um: Mean X and Y following error (reference - measured) over the
            steady-state samples in µm (NaN if none).
        steady_samples: Number of steady-state samples.
    """

    index: int
    kind: str
    samples: int
    max_um: float
    rms_um: float
    mean_abs_um: float
    steady_max_um: float
    steady_following_um: tuple[float, float]
    steady_samples: int


def _error_summary(error_um: FloatArray) -> tuple[float, float, float]:
    """Return (max, rms, mean absolute) of contour errors in µm, NaN for no samples."""
    if error_um.size == 0:
        return _NAN, _NAN, _NAN
    return (
        float(np.max(error_um)),
        float(np.sqrt(np.mean(error_um**2))),
        float(np.mean(np.abs(error_um))),
    )


def _segment_stats(
    index: int,
    kind: str,
    error_um: FloatArray,
    steady_error_um: FloatArray,
    steady_following_um: FloatArray,
) -> SegmentStats:
    """Build the statistics of one segment from the errors of its (steady-state) samples."""
    max_um, rms_um, mean_abs_um = _error_summary(error_um)
    if steady_error_um.size == 0:
        steady_max_um, following = _NAN, (_NAN, _NAN)
    else:
        mean_following = steady_following_um.mean(axis=0)
        steady_max_um = float(np.max(steady_error_um))
        following = (float(mean_following[0]), float(mean_following[1]))
    return SegmentStats(
        index=index,
        kind=kind,
        samples=int(error_um.size),
        max_um=max_um,
        rms_um=rms_um,
        mean_abs_um=mean_abs_um,
        steady_max_um=steady_max_um,
        steady_following_um=following,
        steady_samples=int(steady_error_um.size),
    )


def summarize(
    program: Program,
    traj: SampledTrajectory,
    measured: npt.ArrayLike,
    *,
    settle_time: float = 0.2,
) -> list[SegmentStats]:
    """Summarise the contour error of a measured run per segment.

    Args:
        program: The program that produced ``traj``.
        traj: The sampled reference trajectory.
        measured: Measured positions in mm at the trajectory's samples, shape (N, 2).
        settle_time: Time in s a cruise phase must have lasted before its samples count as
            steady state.

    Returns:
        One :class:`SegmentStats` per segment in program order, then one for the final hold.

    Raises:
        ParameterError: If ``measured`` does not match the trajectory or the trajectory refers
            to segments the program does not have.
    """
    meas = as_points(measured, name="measured")
    if meas.shape != traj.position.shape:
        raise ParameterError(
            f"measured has shape {meas.shape} but the trajectory has {traj.position.shape}"
        )
    segment_count = len(program.segments)
    if traj.n_samples and int(np.max(traj.segment)) >= segment_count:
        raise ParameterError(
            f"trajectory refers to segment {int(np.max(traj.segment))} but the program has "
            f"{segment_count} segment(s)"
        )
    error_um = contour_error(program.segments, meas) * _MM_TO_UM
    following_um = signed_axis_errors(traj.position, meas) * _MM_TO_UM
    steady = steady_state_mask(traj, settle_time=settle_time)
    entries: list[tuple[int, str]] = [
        (index, segment.kind) for index, segment in enumerate(program.segments)
    ]
    entries.append((HOLD_INDEX, "hold"))
    result = []
    for index, kind in entries:
        own = traj.segment == index
        own_steady = own & steady
        result.append(
            _segment_stats(
                index, kind, error_um[own], error_um[own_steady], following_um[own_steady]
            )
        )
    return result


def _json_number(value: float) -> float | None:
    """Return ``value`` as float, or ``None`` for NaN/inf (not representable in JSON)."""
    number = float(value)
    return number if math.isfinite(number) else None


def _stats_dict(stats: SegmentStats) -> dict[str, Any]:
    """Return the JSON-ready dictionary of one entry."""
    return {
        "index": int(stats.index),
        "kind": stats.kind,
        "samples": int(stats.samples),
        "max_um": _json_number(stats.max_um),
        "rms_um": _json_number(stats.rms_um),
        "mean_abs_um": _json_number(stats.mean_abs_um),
        "steady_max_um": _json_number(stats.steady_max_um),
        "steady_following_um": [_json_number(value) for value in stats.steady_following_um],
        "steady_samples": int(stats.steady_samples),
    }


@overload
def stats_to_dict(stats: SegmentStats) -> dict[str, Any]: ...


@overload
def stats_to_dict(stats: Sequence[SegmentStats]) -> list[dict[str, Any]]: ...


def stats_to_dict(
    stats: SegmentStats | Sequence[SegmentStats],
) -> dict[str, Any] | list[dict[str, Any]]:
    """Return the JSON-ready form of one entry or of a list of entries.

    NaN values (no samples) become ``None`` (JSON ``null``); the following-error pair becomes
    a two-element list. Field names and units (µm) are those of :class:`SegmentStats`.

    Args:
        stats: One :class:`SegmentStats` or a sequence of them (e.g. from :func:`summarize`).

    Returns:
        A dictionary for one entry, a list of dictionaries for a sequence.
    """
    if isinstance(stats, SegmentStats):
        return _stats_dict(stats)
    return [_stats_dict(entry) for entry in stats]
