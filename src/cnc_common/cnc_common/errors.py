"""Error base classes of the stack; every message names the quantity, the value and the limit."""

from __future__ import annotations

__all__ = ["CncError", "ConfigError"]


class CncError(ValueError):
    """Base of every domain error of the stack (a ValueError, so callers may catch that)."""


class ConfigError(CncError):
    """A configuration value (parameter, params file entry, message field) is invalid."""
