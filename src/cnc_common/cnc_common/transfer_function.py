r"""The one discrete transfer-function type of the stack: y/u = q^-d B(q^-1)/A(q^-1).

Polynomials in the backward shift q^-1 are stored as coefficient tuples in *ascending* powers,
``(p0, p1, ..., pn)``, the order of Table A.2 and of :func:`scipy.signal.lfilter`:

    A(q^-1) y(k) = q^-d B(q^-1) u(k),
    A = 1 + a1 q^-1 + ... + a_nA q^-nA          (monic),
    B = b0 + b1 q^-1 + ... + b_nB q^-nB          [output unit per input unit, mm/V],

with d >= 0 the pure input delay in samples and Ts the sample time in s. For a feed drive A
contains the integrator, A = A1 (1 - q^-1), and the velocity gain is

    Kv = B(1) / (A1(1) Ts)   [mm/s/V].

Under a controller S u = T r - R y (an RST controller; a P loop is R = T = Kp, S = 1) the
closed-loop characteristic polynomial is (thesis eq. A-15)

    P(q^-1) = A(q^-1) S(q^-1) + q^-d B(q^-1) R(q^-1),

whose z-plane roots (``numpy.roots`` of the same ascending sequence) are the closed-loop poles.

Validation is split in two, after generate_parameter_library's idea:

* :class:`TransferFunction` enforces what *every* use needs and nothing more: A and B
  non-empty and finite, A exactly monic (the difference equation and the polynomial algebra
  divide by a0 = 1 implicitly, so an A with a0 = 1 + 1e-13 would simulate one model and
  analyse another), B not identically zero, an integer delay d >= 0 (d = 0 is a proper
  transfer function; the identification's delay search starts there) and a finite Ts > 0.
* Uses that need more ask for it by name: :func:`causality_problem` (d >= 1, no direct
  feedthrough, needed by the simulated axis and the axis laws, which publish or use y(k)
  before u(k) exists), :func:`static_gain_problem` (B(1) != 0, needed by any law that inverts
  the steady-state gain) and :func:`integrator_problem` (A(1) = 0, needed by A1 and Kv). Each
  returns the reason as a full sentence, or None.

Between packages the model travels as three ROS parameters, named once here
(:data:`PARAM_B`, :data:`PARAM_A`, :data:`PARAM_DELAY`); see :meth:`TransferFunction.to_parameters`
and :meth:`TransferFunction.from_parameters`.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final, SupportsFloat, SupportsIndex

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cnc_common.errors import TransferFunctionError

__all__ = [
    "MODEL_PARAMETERS",
    "MODEL_PREFIX",
    "PARAM_A",
    "PARAM_B",
    "PARAM_DELAY",
    "TransferFunction",
    "causality_problem",
    "closed_loop_polynomial",
    "integrator_problem",
    "parameter_names",
    "remove_integrator",
    "static_gain_problem",
]

#: Parameter prefix under which the axis node (and the params files) carry the model.
MODEL_PREFIX: Final = "model"
#: ROS parameter holding B [mm/V], coefficients of q^0..q^-nB after the delay.
PARAM_B: Final = f"{MODEL_PREFIX}.b"
#: ROS parameter holding the monic A, coefficients of q^0..q^-nA.
PARAM_A: Final = f"{MODEL_PREFIX}.a"
#: ROS parameter holding the delay d [samples].
PARAM_DELAY: Final = f"{MODEL_PREFIX}.delay"
#: The three model parameters, in the order they are documented and pushed.
MODEL_PARAMETERS: Final = (PARAM_B, PARAM_A, PARAM_DELAY)

#: |A(1)| below this fraction of max |a_i| counts as an integrator (A(1) = 0 up to rounding).
INTEGRATOR_TOLERANCE: Final = 1e-9
#: |B(1)| below this (mm/V) counts as a zero static gain.
STATIC_GAIN_FLOOR: Final = 1e-15

_DIFFERENCE: Final = (1.0, -1.0)  # 1 - q^-1

ComplexArray = NDArray[np.complex128]
FloatArray = NDArray[np.float64]
ParameterValue = list[float] | int


def parameter_names(prefix: str = MODEL_PREFIX) -> tuple[str, str, str]:
    """Return the (B, A, delay) parameter names under ``prefix`` (``"model"`` -> model.b, ...)."""
    return f"{prefix}.b", f"{prefix}.a", f"{prefix}.delay"


def _coefficients(name: str, values: Iterable[Any]) -> tuple[float, ...]:
    """Return ``values`` as a tuple of finite floats, or raise naming the bad coefficient."""
    try:
        coefficients = tuple(float(c) for c in values)
    except (TypeError, ValueError) as error:
        raise TransferFunctionError(f"coefficients of {name}", values, "numbers") from error
    if not coefficients:
        raise TransferFunctionError(f"number of coefficients of {name}", 0,
                                    "at least one (A and B need one each)")
    for i, c in enumerate(coefficients):
        if not math.isfinite(c):
            raise TransferFunctionError(f"coefficient {name}[{i}]", c, "finite")
    return coefficients


def _number(value: object) -> float:
    """Return ``value`` as a float (NaN for anything that is not a number, so it is refused)."""
    if isinstance(value, bool) or not isinstance(value, SupportsFloat):
        return math.nan
    return float(value)


def _delay(value: object) -> int:
    """Return ``value`` as an int delay >= 0 (bools and fractional numbers are refused)."""
    if isinstance(value, bool) or not isinstance(value, SupportsIndex):
        raise TransferFunctionError("delay d", value, "an integer number of samples")
    delay = operator.index(value)
    if delay < 0:
        raise TransferFunctionError("delay d", f"{delay} samples", ">= 0")
    return int(delay)


@dataclass(frozen=True)
class TransferFunction:
    """A discrete model y/u = q^-d B(q^-1)/A(q^-1), validated once at construction.

    Attributes:
        b: B coefficients of q^0..q^-nB after the delay (output unit per input unit, mm/V).
        a: Monic A coefficients of q^0..q^-nA (``a[0] == 1.0``).
        delay: Input delay d in samples (>= 0).
        ts: Sample time in s (> 0).

    Raises:
        TransferFunctionError: a rule above is broken (the message names the quantity, the
            value and the limit).
    """

    b: tuple[float, ...]
    a: tuple[float, ...]
    delay: int
    ts: float

    def __post_init__(self) -> None:
        """Normalise the coefficients to float tuples and check the type's rules."""
        b = _coefficients("B", self.b)
        a = _coefficients("A", self.a)
        if a[0] != 1.0:
            raise TransferFunctionError("leading coefficient a0 of A", a[0],
                                        "1.0 (A must be monic)")
        if not any(b):
            raise TransferFunctionError("B", list(b), "a nonzero coefficient",
                                        relation="must have")
        ts = _number(self.ts)
        if not math.isfinite(ts) or ts <= 0.0:
            raise TransferFunctionError("sample time Ts", f"{self.ts!r} s", "positive and finite")
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "delay", _delay(self.delay))
        object.__setattr__(self, "ts", ts)

    @classmethod
    def from_coefficients(
        cls, b: ArrayLike, a: ArrayLike, delay: int, ts: float
    ) -> TransferFunction:
        """Build a model from any sequences or arrays of coefficients (e.g. parameter values)."""
        return cls(tuple(np.ravel(np.asarray(b, dtype=float)).tolist()),
                   tuple(np.ravel(np.asarray(a, dtype=float)).tolist()), delay, ts)

    @classmethod
    def from_parameters(
        cls, values: Mapping[str, object], *, ts: float, prefix: str = MODEL_PREFIX
    ) -> TransferFunction:
        """Build a model from ROS parameter values ``<prefix>.b``, ``.a`` and ``.delay``.

        Args:
            values: Parameter values by name (lists of numbers and an int, as rclpy gives them).
            ts: Sample time in s (the node's own ``ts`` parameter).
            prefix: Name prefix of the three parameters.

        Raises:
            TransferFunctionError: a parameter is missing or the model is malformed.
        """
        names = parameter_names(prefix)
        missing = [name for name in names if name not in values]
        if missing:
            raise TransferFunctionError("missing parameters", ", ".join(missing), "none",
                                        relation="must be")
        b_name, a_name, delay_name = names
        b, a = values[b_name], values[a_name]
        if not isinstance(b, Iterable) or not isinstance(a, Iterable):
            raise TransferFunctionError(f"{b_name}, {a_name}", (b, a), "lists of numbers")
        return cls(tuple(b), tuple(a), values[delay_name], ts)  # type: ignore[arg-type]

    def to_parameters(self, prefix: str = MODEL_PREFIX) -> dict[str, ParameterValue]:
        """Return the ROS parameters ``<prefix>.b`` and ``.a`` (lists) and ``.delay`` (int)."""
        b_name, a_name, delay_name = parameter_names(prefix)
        return {b_name: list(self.b), a_name: list(self.a), delay_name: self.delay}

    @property
    def static_gain(self) -> float:
        """B(1), the sum of the B coefficients (mm/V)."""
        return sum(self.b)

    @property
    def has_integrator(self) -> bool:
        """True when A(1) = 0 (up to rounding): the model integrates velocity to position."""
        return abs(sum(self.a)) < INTEGRATOR_TOLERANCE * max(abs(c) for c in self.a)

    @property
    def a1(self) -> FloatArray:
        """A1 = A / (1 - q^-1), the denominator without its integrator (ascending powers).

        Raises:
            TransferFunctionError: the model has no integrator.
        """
        problem = integrator_problem(self)
        if problem is not None:
            raise TransferFunctionError("A(1)", f"{sum(self.a):.3g}",
                                        "0 (A must contain the integrator 1 - q^-1)")
        return remove_integrator(self.a)

    @property
    def velocity_gain(self) -> float:
        """Kv = B(1) / (A1(1) Ts) in output units per s per input unit (mm/s/V)."""
        return float(sum(self.b) / (float(np.sum(self.a1)) * self.ts))

    def trimmed(self) -> TransferFunction:
        """Return the same model with trailing (highest-power) zeros of B dropped."""
        last = max(i for i, c in enumerate(self.b) if c != 0.0)
        return TransferFunction(self.b[: last + 1], self.a, self.delay, self.ts)

    def frequency_response(self, freqs_hz: ArrayLike) -> ComplexArray:
        r"""Return G(e^{jwTs}) = e^{-jwdTs} B(e^{-jwTs}) / A(e^{-jwTs}) at ``freqs_hz`` (mm/V).

        For an integrating model G is the position per volt of a sinusoidal command; at
        f = 0 (where A(1) = 0) it is ``inf``.

        Args:
            freqs_hz: Frequencies in Hz.

        Returns:
            Complex response, same shape as ``freqs_hz``.
        """
        z_inv = np.exp(-2j * np.pi * np.asarray(freqs_hz, dtype=float) * self.ts)
        num = np.polyval(self.b[::-1], z_inv)
        den = np.polyval(self.a[::-1], z_inv)
        pole = (den == 0.0) | (self.has_integrator & (z_inv == 1.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            value = z_inv**self.delay * num / den
        return np.asarray(np.where(pole, complex(math.inf, 0.0), value), dtype=np.complex128)

    def closed_loop_polynomial(
        self, r: ArrayLike = (1.0,), s: ArrayLike = (1.0,)
    ) -> FloatArray:
        """Return P = A S + q^-d B R, the characteristic polynomial under S u = T r - R y.

        Args:
            r: Feedback polynomial R (ascending powers of q^-1; a P loop is ``(kp,)``, V/mm).
            s: Polynomial S acting on u (ascending powers; ``(1.0,)`` for a P loop).

        Returns:
            The coefficients of P in ascending powers of q^-1.
        """
        return closed_loop_polynomial(self.a, self.b, delay=self.delay, r=r, s=s)

    def closed_loop_poles(
        self, r: ArrayLike = (1.0,), s: ArrayLike = (1.0,)
    ) -> ComplexArray:
        """Return the z-plane roots of :meth:`closed_loop_polynomial` (``|z| < 1``: stable)."""
        return np.asarray(np.roots(self.closed_loop_polynomial(r, s)), dtype=np.complex128)


def closed_loop_polynomial(
    a: ArrayLike, b: ArrayLike, *, delay: int, r: ArrayLike, s: ArrayLike
) -> FloatArray:
    """Return P = A S + q^-d B R for plain coefficient arrays (ascending powers of q^-1).

    The one builder of the closed-loop polynomial; :meth:`TransferFunction.closed_loop_polynomial`
    calls it, and so do the identification's predictors, whose intermediate estimates (B = 0
    at the start, for instance) are not valid transfer functions.

    Args:
        a: Plant denominator A.
        b: Plant numerator B (coefficient of q^0 after the delay first).
        delay: Pure delay d in samples (>= 0).
        r: Controller feedback polynomial R.
        s: Controller polynomial S acting on u.

    Returns:
        The coefficients of P.
    """
    a_s = np.convolve(np.asarray(a, dtype=float).ravel(), np.asarray(s, dtype=float).ravel())
    b_r = np.convolve(np.asarray(b, dtype=float).ravel(), np.asarray(r, dtype=float).ravel())
    shifted = np.concatenate([np.zeros(_delay(delay)), b_r])  # q^-d B R
    out = np.zeros(max(a_s.size, shifted.size))
    out[: a_s.size] += a_s
    out[: shifted.size] += shifted
    return out


def remove_integrator(a: Sequence[float]) -> FloatArray:
    """Return A / (1 - q^-1) (the quotient; the remainder A(1) is dropped), ascending powers."""
    quotient, _ = np.polydiv(np.asarray(a, dtype=float), np.array(_DIFFERENCE))
    return np.asarray(quotient, dtype=float)


def causality_problem(model: TransferFunction) -> str | None:
    """Return why ``model`` has direct feedthrough (d < 1), or None when d >= 1.

    A plant that publishes y(k) before it receives u(k), and a law that predicts y(k+1)
    from u(k), both need y(k) to depend on u(0..k-1) only.
    """
    if model.delay >= 1:
        return None
    return f"model delay d = {model.delay} samples must be >= 1 (no direct feedthrough)"


def static_gain_problem(model: TransferFunction) -> str | None:
    """Return why the static gain B(1) of ``model`` is unusable (zero), or None."""
    if abs(model.static_gain) >= STATIC_GAIN_FLOOR:
        return None
    return f"model static gain B(1) = {model.static_gain} mm/V must be nonzero"


def integrator_problem(model: TransferFunction) -> str | None:
    """Return why ``model`` has no integrator (A(1) != 0), or None when it has one."""
    if model.has_integrator:
        return None
    return f"model A = {list(model.a)} must contain the integrator 1 - q^-1 (A(1) = 0)"
