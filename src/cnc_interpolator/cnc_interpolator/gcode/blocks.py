"""What the G-code reader produces: moves and dwells, each tagged with its source line.

A :class:`Move` holds one programmed segment in mm (its ``feedrate`` is the programmed feed in
mm/min, ``None`` for a rapid, which runs at the machine's rapid feed) and the path-control
mode in force: G61 exact stop, or G64 blending with a tolerance P in mm (``None``: G64 without
P, LinuxCNC's "best possible speed", limited only by the geometry).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..geometry import Segment

__all__ = ["Block", "Dwell", "Move"]


@dataclass(frozen=True)
class Move:
    """One programmed motion.

    Attributes:
        segment: The segment in mm; ``segment.feedrate`` is F in mm/min (``None`` for G0).
        rapid: ``True`` for G0.
        line: 1-based source line number.
        exact_stop: ``True`` under G61 (stop at the end of this block).
        tolerance: G64 P tolerance in mm, ``None`` for G64 without P (ignored under G61).
    """

    segment: Segment
    rapid: bool
    line: int
    exact_stop: bool
    tolerance: float | None

    def same_motion(self, other: Move) -> bool:
        """Return ``True`` if both moves are the same motion (the line number aside)."""
        return (self.segment, self.rapid, self.exact_stop, self.tolerance) == (
            other.segment, other.rapid, other.exact_stop, other.tolerance)


@dataclass(frozen=True)
class Dwell:
    """G4: stand still for ``seconds`` (s) at ``line`` (1-based)."""

    seconds: float
    line: int


Block = Move | Dwell
"""A block of the program that does something."""
