"""Discrete transfer-function axis model y/u = q^-d B(q^-1)/A(q^-1).

The difference equation, with A = 1 + a1 q^-1 + ... + a_na q^-na and B = b0 + ... + b_nb q^-nb:

    y(k) = - sum_{i=1..na} a_i y(k-i) + sum_{j=0..nb} b_j u(k-d-j)

With d >= 1 the output y(k) depends only on u(0..k-1), which is what lets the plant publish y(k)
before it has the command u(k). The result equals ``scipy.signal.lfilter([0]*d + B, A, u)``.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

from cnc_common.errors import TransferFunctionError
from cnc_common.table_a2 import TABLE_A2_TS
from cnc_common.transfer_function import TransferFunction, causality_problem
from cnc_sim_plant.errors import PlantError

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["DiscreteAxis", "validate_transfer_function"]


def validate_transfer_function(
    b: Sequence[float], a: Sequence[float], delay: int, *, ts: float = TABLE_A2_TS
) -> TransferFunction:
    """Return the model y/u = q^-delay B/A if the plant can simulate it.

    The plant publishes y(k) before it receives u(k), so on top of the transfer-function
    rules (:class:`~cnc_common.transfer_function.TransferFunction`) it needs d >= 1.

    Raises:
        PlantError: empty or non-finite coefficients, a0 != 1, B = 0 or delay < 1.
    """
    try:
        model = TransferFunction(tuple(b), tuple(a), delay, ts)
    except TransferFunctionError as error:
        raise PlantError(str(error)) from error
    problem = causality_problem(model)
    if problem is not None:
        raise PlantError(problem)
    return model


class DiscreteAxis:
    """An axis simulated by its discrete transfer function (implements AxisDynamics)."""

    def __init__(
        self, b: Sequence[float], a: Sequence[float], delay: int, *, ts: float = TABLE_A2_TS
    ) -> None:
        """Create the model from B (q^0..q^-nb, after the delay), monic A and delay (samples).

        ``ts`` (s) labels the model; the difference equation itself runs per sample.
        """
        self.model = validate_transfer_function(b, a, delay, ts=ts)
        self._b = self.model.b
        self._a = self.model.a[1:]
        self._delay = self.model.delay
        # u_past[0] = u(k-1), u_past[1] = u(k-2), ...; y_past[0] = y(k), y_past[1] = y(k-1), ...
        self._u_past: deque[float] = deque(maxlen=self._delay + len(self._b))
        self._y_past: deque[float] = deque(maxlen=max(len(self._a), 1))
        self.reset()

    @classmethod
    def from_model(cls, model: TransferFunction) -> DiscreteAxis:
        """Simulate ``model`` (which must have d >= 1)."""
        return cls(model.b, model.a, model.delay, ts=model.ts)

    @property
    def position(self) -> float:
        """True position y(k) in mm."""
        return self._y_past[0]

    def reset(self, position: float = 0.0) -> None:
        """Rest at ``position`` mm: past outputs equal it and past commands are zero."""
        self._u_past.extend([0.0] * self._u_past.maxlen)  # type: ignore[operator]
        self._y_past.extend([position] * self._y_past.maxlen)  # type: ignore[operator]

    def advance(self, command: float) -> None:
        """Apply u(k) = ``command`` V and compute y(k+1)."""
        self._u_past.appendleft(command)
        u = self._u_past
        y = self._y_past
        acc = 0.0
        for j, bj in enumerate(self._b):
            acc += bj * u[self._delay - 1 + j]
        for i, ai in enumerate(self._a):
            acc -= ai * y[i]
        y.appendleft(acc)
