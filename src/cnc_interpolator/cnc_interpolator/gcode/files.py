"""Reading G-code files: suffixes, lazy iteration over blocks, whole-file loading."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .errors import GcodeError
from .interpreter import GcodeOptions, parse_lines

if TYPE_CHECKING:
    from collections.abc import Iterator

    from .blocks import Block

__all__ = ["GCODE_SUFFIXES", "is_gcode_path", "iter_gcode_file", "load_gcode"]

GCODE_SUFFIXES = (".ngc", ".nc", ".gcode", ".tap")
"""File suffixes read as G-code (case-insensitive); anything else is a YAML/JSON program."""


def is_gcode_path(path: str | Path) -> bool:
    """Return ``True`` if ``path`` has one of :data:`GCODE_SUFFIXES`."""
    return Path(path).suffix.lower() in GCODE_SUFFIXES


def iter_gcode_file(path: str | Path, *, ignore_axes: tuple[str, ...] = ()) -> Iterator[Block]:
    """Yield the blocks of a G-code file, reading it line by line (bounded memory).

    Raises:
        GcodeError: the file cannot be read, or holds a malformed or unsupported word.
    """
    options = GcodeOptions(ignore_axes=ignore_axes, source=str(path))
    try:
        with Path(path).open(encoding="utf-8") as handle:
            yield from parse_lines(handle, options)
    except (OSError, UnicodeDecodeError) as error:
        raise GcodeError(line=0, word="", reason=f"cannot read the file: {error}",
                         source=str(path)) from error


def load_gcode(path: str | Path, *, ignore_axes: tuple[str, ...] = ()) -> list[Block]:
    """Return all blocks of a G-code file (see :func:`iter_gcode_file`)."""
    return list(iter_gcode_file(path, ignore_axes=ignore_axes))
