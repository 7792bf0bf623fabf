"""G-code (RS274NGC subset of LinuxCNC) in and out, free of ROS.

:func:`parse_lines` reads a program lazily into :class:`Move` and :class:`Dwell` blocks,
:func:`write_gcode` writes blocks back, :func:`load_gcode` reads a file.
"""

from __future__ import annotations

from .blocks import Block, Dwell, Move
from .errors import GcodeError
from .files import GCODE_SUFFIXES, is_gcode_path, iter_gcode_file, load_gcode
from .interpreter import GcodeOptions, parse_gcode, parse_lines
from .writer import write_gcode

__all__ = [
    "GCODE_SUFFIXES",
    "Block",
    "Dwell",
    "GcodeError",
    "GcodeOptions",
    "Move",
    "is_gcode_path",
    "iter_gcode_file",
    "load_gcode",
    "parse_gcode",
    "parse_lines",
    "write_gcode",
]
