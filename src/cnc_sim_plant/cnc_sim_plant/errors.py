"""Errors of the machine package; every message names the quantity, the value and the limit."""

from __future__ import annotations

from cnc_common.errors import CncError

__all__ = ["PhysicalParameterError", "PlantError"]


class PlantError(CncError):
    """A plant model, its state or its drive is invalid or faulted."""


class PhysicalParameterError(PlantError):
    """A parameter of the physical drive model is outside its admissible range."""
