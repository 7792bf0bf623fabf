"""Tokenizer of one RS274NGC line: comments, block delete, words and numbers.

LinuxCNC's rules (RS274NGC, "G-code overview"): letters are case-insensitive; spaces and tabs
outside comments are ignored everywhere, also inside numbers (``X 1 0 . 5`` is ``X10.5``); a
``(...)`` comment ends at the first ``)`` and may not nest; ``;`` starts a comment to the end
of the line; a number is an optional sign, digits and at most one decimal point (no exponent).
A line that is only ``%`` delimits the program.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from .errors import GcodeError

__all__ = ["Word", "is_percent_line", "tokenize"]

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)")
_SPACES = re.compile(r"[ \t\r]")
_PLAIN_LINE = re.compile(r"(?:[A-Za-z][+-]?(?:\d+\.?\d*|\.\d+))*")
_WORD = re.compile(r"([A-Za-z])([+-]?(?:\d+\.?\d*|\.\d+))")


@dataclass(frozen=True)
class Word:
    """One word of a block: a letter and its number.

    Attributes:
        letter: Upper-case letter, e.g. ``"G"``.
        value: The number as a float (finite).
        text: The word as written without spaces (for messages), e.g. ``"G1"``.
    """

    letter: str
    value: float
    text: str


def is_percent_line(text: str) -> bool:
    """Return ``True`` if the line is a ``%`` program delimiter (spaces and comments allowed)."""
    stripped = text.strip()
    return stripped.startswith("%") and re.fullmatch(r"%\s*(\([^()]*\)\s*)*(;.*)?",
                                                      stripped) is not None


def _shown(body: str, position: int) -> str:
    """Return the text from ``position`` up to the next upper-case letter (for messages)."""
    end = position + 1
    while end < len(body) and not body[end].isupper():
        end += 1
    return body[position:end]


def _strip_comments(text: str, *, line: int, source: str) -> str:
    """Remove ``(...)`` and ``;`` comments; refuse nested or unclosed parentheses."""
    out: list[str] = []
    depth_start = -1
    for index, char in enumerate(text):
        if depth_start >= 0:
            if char == "(":
                raise GcodeError(line=line, word="(", reason="nested comment: '(' inside a "
                                 "comment that opened at column " + str(depth_start + 1),
                                 source=source)
            if char == ")":
                depth_start = -1
            continue
        if char == "(":
            depth_start = index
        elif char == ";":
            break
        else:
            out.append(char)
    if depth_start >= 0:
        raise GcodeError(line=line, word="(", reason="comment is not closed on this line",
                         source=source)
    return "".join(out)


def tokenize(text: str, *, line: int, source: str = "<string>") -> list[Word]:
    """Split one line into words.

    Args:
        text: The line as read from the file (without the newline).
        line: Its 1-based line number (for messages).
        source: File name for messages.

    Returns:
        The words in order of appearance; empty for blank and comment-only lines.

    Raises:
        GcodeError: On a character that is not a letter, a letter without a number, a number
            without a letter, block delete ``/``, or a number that overflows to inf.
    """
    plain = "(" not in text and ";" not in text
    body = _SPACES.sub("", text if plain else _strip_comments(text, line=line, source=source))
    if _PLAIN_LINE.fullmatch(body) and body[:1] not in ("o", "O"):
        fast = [Word(letter.upper(), float(number), letter.upper() + number)
                for letter, number in _WORD.findall(body)]
        if all(math.isfinite(w.value) for w in fast):
            return fast
    if re.match(r"[oO]\d", body):
        raise GcodeError(line=line, word=_shown(body, 0), reason="O-word subroutines and "
                         "control flow are not supported", source=source)
    words: list[Word] = []
    position = 0
    while position < len(body):
        letter = body[position].upper()
        if letter == "/" and position == 0:
            raise GcodeError(line=line, word="/", reason="block delete is not supported",
                             source=source)
        if not ("A" <= letter <= "Z"):
            raise GcodeError(line=line, word=_shown(body, position),
                             reason="expected a word letter A-Z here (expressions, parameters "
                             "and operators are not supported)", source=source)
        match = _NUMBER.match(body, position + 1)
        if match is None:
            raise GcodeError(line=line, word=_shown(body, position),
                             reason=f"letter {letter} has no number "
                             "(a number is digits with an optional sign and decimal point; "
                             "NaN, inf, exponents, #parameters and [expressions] are refused)",
                             source=source)
        number = float(match.group())
        word_text = letter + match.group()
        if not math.isfinite(number):
            raise GcodeError(line=line, word=word_text, reason="number overflows to infinity",
                             source=source)
        words.append(Word(letter, number, word_text))
        position = match.end()
    return words
