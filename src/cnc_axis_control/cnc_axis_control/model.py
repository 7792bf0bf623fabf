"""The open-loop axis model the model-based laws use: y/u = q^-d B(q^-1)/A(q^-1).

u is the analog velocity command in V and y the position in mm. The model is a
:class:`cnc_common.transfer_function.TransferFunction` (monic A, finite coefficients, Ts > 0)
plus what the axis laws need beyond it: no direct feedthrough (d >= 1, a law predicts y(k+1)
from u(k)) and a nonzero static gain B(1) (the gain check and the feedforward laws divide by
it). For a feed drive A contains the integrator, A = A1 (1 - q^-1), and the velocity gain is

    Kv = B(1) / (A1(1) * Ts)   [mm/s/V],

which for Table A.2 gives about 25.5 mm/s/V (X) and 23.4 mm/s/V (Y).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cnc_axis_control.errors import ModelError
from cnc_common.errors import TransferFunctionError
from cnc_common.transfer_function import (
    TransferFunction,
    causality_problem,
    static_gain_problem,
)

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    import numpy as np

__all__ = ["AxisModel"]


@dataclass(frozen=True)
class AxisModel:
    """A discrete axis model usable by the axis laws.

    Attributes:
        b: B coefficients of q^0..q^-nb after the delay, mm/V.
        a: Monic A coefficients of q^0..q^-na.
        delay: Input delay d in samples (>= 1).
        ts: Sample time in s.
        tf: The validated transfer function all the math is delegated to.

    Raises:
        ModelError: the transfer function is malformed, d < 1 or B(1) = 0.
    """

    b: tuple[float, ...]
    a: tuple[float, ...]
    delay: int
    ts: float
    tf: TransferFunction = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Validate through the transfer-function type, then the laws' own rules."""
        try:
            tf = TransferFunction(self.b, self.a, self.delay, self.ts)
        except TransferFunctionError as error:
            raise ModelError(str(error)) from error
        problem = causality_problem(tf) or static_gain_problem(tf)
        if problem is not None:
            raise ModelError(problem)
        object.__setattr__(self, "tf", tf)
        for name in ("b", "a", "delay", "ts"):
            object.__setattr__(self, name, getattr(tf, name))

    @classmethod
    def from_lists(
        cls, b: Sequence[float], a: Sequence[float], delay: int, ts: float
    ) -> AxisModel:
        """Build a model from plain sequences (e.g. parameter values)."""
        return cls(tuple(float(c) for c in b), tuple(float(c) for c in a), int(delay), ts)

    @classmethod
    def from_transfer_function(cls, tf: TransferFunction) -> AxisModel:
        """Build a model from a transfer function (checking d >= 1 and B(1) != 0)."""
        return cls(tf.b, tf.a, tf.delay, tf.ts)

    @classmethod
    def from_parameters(cls, values: Mapping[str, object], ts: float) -> AxisModel:
        """Build a model from the ``model.b``, ``model.a``, ``model.delay`` parameter values.

        Raises:
            ModelError: a parameter is missing or the model is malformed.
        """
        try:
            tf = TransferFunction.from_parameters(values, ts=ts)
        except TransferFunctionError as error:
            raise ModelError(str(error)) from error
        return cls.from_transfer_function(tf)

    @property
    def has_integrator(self) -> bool:
        """True when A(1) = 0, i.e. the model integrates velocity to position."""
        return self.tf.has_integrator

    @property
    def a1(self) -> np.ndarray:
        """A1 = A / (1 - q^-1), the model without its integrator.

        Raises:
            ModelError: the model has no integrator.
        """
        try:
            return self.tf.a1
        except TransferFunctionError as error:
            raise ModelError(str(error)) from error

    @property
    def velocity_gain(self) -> float:
        """Kv = B(1)/(A1(1) Ts) in mm/s/V."""
        try:
            return self.tf.velocity_gain
        except TransferFunctionError as error:
            raise ModelError(str(error)) from error

    def frequency_response(self, freqs_hz: np.ndarray) -> np.ndarray:
        """Return G(e^{jwTs}) = e^{-jwdTs} B/A at ``freqs_hz`` (mm/V)."""
        return self.tf.frequency_response(freqs_hz)

    def closed_loop_poles(self, kp: float) -> np.ndarray:
        """Return the poles of the P loop u = kp (r - y): roots of A + kp q^-d B in z."""
        return self.tf.closed_loop_poles(r=(kp,))
