"""Error base classes of the stack; every message names the quantity, the value and the limit."""

from __future__ import annotations

__all__ = ["CncError", "ConfigError", "TransferFunctionError"]


class CncError(ValueError):
    """Base of every domain error of the stack (a ValueError, so callers may catch that)."""


class ConfigError(CncError):
    """A configuration value (parameter, params file entry, message field) is invalid."""


class TransferFunctionError(ConfigError):
    """A transfer function q^-d B/A breaks a rule of :mod:`cnc_common.transfer_function`.

    Attributes:
        quantity: The checked quantity ("delay d", "coefficient A[2]", ...).
        value: The value found.
        limit: The limit or property the value must meet (">= 0", "finite", ...).
        relation: The verb between value and limit ("must be", "must have").
    """

    def __init__(self, quantity: str, value: object, limit: str, *,
                 relation: str = "must be") -> None:
        """Build the message "model <quantity> = <value> <relation> <limit>"."""
        self.quantity = quantity
        self.value = value
        self.limit = limit
        self.relation = relation
        super().__init__(f"model {quantity} = {value} {relation} {limit}")
