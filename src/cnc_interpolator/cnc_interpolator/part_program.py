"""A G-code part program from blocks to the sampled reference: blend, plan, sample.

:func:`stream_reference` is the bounded-memory pipeline (blocks in, reference blocks out);
:func:`plan_part` runs it to the end and keeps the whole reference, the commanded path (with
its blend arcs, as a :class:`~cnc_interpolator.geometry.Program` for the contour monitor) and
the largest blend deviation from the programmed path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .blending import CommandedPiece, blend_moves
from .gcode.blocks import Block, Move
from .geometry import DEFAULT_SETTLE_TIME_S, Program, Segment
from .limits import MachineLimits
from .planner import DEFAULT_WINDOW, FeedPlanner
from .stream import ReferenceBlock, sample_spans

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

__all__ = ["PlannedPart", "plan_part", "stream_reference"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def stream_reference(pieces: Iterable[CommandedPiece], *, ts: float, limits: MachineLimits,
                     settle_time: float = DEFAULT_SETTLE_TIME_S,
                     window: int = DEFAULT_WINDOW) -> Iterator[ReferenceBlock]:
    """Plan and sample commanded pieces lazily; see :mod:`.planner` and :mod:`.stream`."""
    planner = FeedPlanner(limits, ts=ts, window=window)
    yield from sample_spans(planner.plan(pieces), ts=ts, settle_time=settle_time)


@dataclass(frozen=True)
class PlannedPart:
    """A whole planned part program.

    Attributes:
        ts: Sample time in s.
        position: Reference positions in mm, shape (N, 2).
        velocity: Reference velocities in mm/s, shape (N, 2).
        acceleration: Reference accelerations in mm/s^2, shape (N, 2).
        line: G-code line number per sample (0 during the final hold), shape (N,).
        commanded: The commanded path (programmed moves with blend arcs) as a program.
        programmed: The programmed segments, in order.
        blend_deviation_mm: Largest distance of a blend arc from the programmed path, mm.
    """

    ts: float
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    line: IntArray
    commanded: Program
    programmed: tuple[Segment, ...]
    blend_deviation_mm: float

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.position.shape[0])


def plan_part(blocks: Iterable[Block], *, ts: float, limits: MachineLimits | None = None,
              settle_time: float = DEFAULT_SETTLE_TIME_S,
              window: int = DEFAULT_WINDOW) -> PlannedPart:
    """Blend, plan and sample a whole program.

    Args:
        blocks: Moves and dwells (e.g. from :func:`~cnc_interpolator.gcode.load_gcode`).
        ts: Sample time in s.
        limits: Machine limits (default :class:`MachineLimits`).
        settle_time: Hold at the end point in s.
        window: Look-ahead window in spans.

    Returns:
        The sampled reference with its commanded and programmed geometry.

    Raises:
        ValueError: If the program has no moves.
    """
    machine = limits or MachineLimits()
    block_list = list(blocks)
    programmed = tuple(b.segment for b in block_list if isinstance(b, Move))
    if not programmed:
        raise ValueError("the program has no moves")
    pieces = list(blend_moves(block_list))
    chunks = list(stream_reference(pieces, ts=ts, limits=machine, settle_time=settle_time,
                                   window=window))
    feeds = [p.segment.feedrate for p in pieces if p.segment.feedrate is not None]
    commanded = Program(segments=tuple(p.segment for p in pieces),
                        feedrate=feeds[0] if feeds else machine.rapid_feed,
                        acceleration=machine.isotropic[1], settle_time=settle_time)
    return PlannedPart(
        ts=ts,
        position=np.concatenate([c.position for c in chunks]),
        velocity=np.concatenate([c.velocity for c in chunks]),
        acceleration=np.concatenate([c.acceleration for c in chunks]),
        line=np.concatenate([c.line for c in chunks]),
        commanded=commanded,
        programmed=programmed,
        blend_deviation_mm=max((p.blend_deviation for p in pieces), default=0.0),
    )
