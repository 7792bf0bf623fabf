"""Write moves and dwells back as G-code that :func:`parse_lines` reads to the same blocks.

The output is metric and absolute, with absolute arc centres (``G21 G90 G90.1 G17 G94``), so
every coordinate is written once and read back bit for bit: numbers are the shortest decimal
strings that round-trip the float (no exponent, as RS274NGC has none). Path control and F are
written only when they change; every block gets a sequential N word.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..geometry import Arc
from .blocks import Block, Dwell, Move

if TYPE_CHECKING:
    from collections.abc import Iterable

__all__ = ["format_number", "write_gcode"]

_HEADER = "G21 G90 G90.1 G17 G94 G64"


def format_number(value: float) -> str:
    """Return the shortest positional decimal that reads back as exactly ``value``."""
    text = np.format_float_positional(float(value), unique=True, trim="-")
    return "0" if text in ("-0", "0") else text


def _path_control(move: Move) -> str:
    """Return the G61/G64 word(s) of a move's mode."""
    if move.exact_stop:
        return "G61"
    if move.tolerance is None:
        return "G64"
    return f"G64 P{format_number(move.tolerance)}"


def _motion_words(move: Move) -> str:
    """Return the G0-G3 motion words of a move (absolute end point, absolute centre)."""
    segment = move.segment
    end = f"X{format_number(segment.end[0])} Y{format_number(segment.end[1])}"
    if isinstance(segment, Arc):
        code = "G2" if segment.clockwise else "G3"
        centre = f"I{format_number(segment.center[0])} J{format_number(segment.center[1])}"
        return f"{code} {end} {centre}"
    return f"{'G0' if move.rapid else 'G1'} {end}"


def write_gcode(blocks: Iterable[Block], *, start: tuple[float, float] = (0.0, 0.0)) -> str:
    """Return the G-code text of ``blocks``.

    Args:
        blocks: Moves and dwells in program order (e.g. from :func:`parse_lines`).
        start: The position before the first block in mm; a rapid there is written first if
            it is not the origin.

    Returns:
        The program, ``%``-delimited and ending in M2.
    """
    lines = ["%", f"N1 {_HEADER}"]
    mode, feed = "G64", None
    if start != (0.0, 0.0):
        lines.append(f"G0 X{format_number(start[0])} Y{format_number(start[1])}")
    for block in blocks:
        words: list[str] = []
        if isinstance(block, Dwell):
            words.append(f"G4 P{format_number(block.seconds)}")
        else:
            control = _path_control(block)
            if control != mode:  # on its own line: G64 P and G2/G3 P must not share a line
                lines.append(f"N{len(lines)} {control}")
                mode = control
            words.append(_motion_words(block))
            rate = block.segment.feedrate
            if not block.rapid and rate is not None and rate != feed:
                words.append(f"F{format_number(rate)}")
                feed = rate
        lines.append(f"N{len(lines)} " + " ".join(words))
    lines.extend([f"N{len(lines)} M2", "%"])
    return "\n".join(lines) + "\n"
