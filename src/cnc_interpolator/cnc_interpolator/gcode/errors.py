"""Errors of the G-code reader: every one names the line, the word and the reason."""

from __future__ import annotations

from ..errors import ProgramFormatError

__all__ = ["GcodeError"]


class GcodeError(ProgramFormatError):
    """A G-code program is malformed or uses a word this machine does not support.

    Attributes:
        line: 1-based line number in the file (0 when the problem is not tied to a line).
        word: The offending word as written (e.g. ``"G18"``, ``"Z5"``), or ``""``.
        reason: Why the word is refused, in a full sentence fragment.
        source: The file name or ``"<string>"``.
    """

    def __init__(self, *, line: int, word: str, reason: str, source: str = "<string>") -> None:
        """Build the message ``"<source>:<line>: <word>: <reason>"``."""
        self.line = line
        self.word = word
        self.reason = reason
        self.source = source
        where = f"{source}:{line}" if line else source
        super().__init__(f"{where}: {word}: {reason}" if word else f"{where}: {reason}")
