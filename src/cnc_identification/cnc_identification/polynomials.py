r"""Polynomials in the backward-shift operator :math:`q^{-1}`.

A polynomial :math:`P(q^{-1}) = p_0 + p_1 q^{-1} + \dots + p_n q^{-n}` is stored as the
sequence of its coefficients in *ascending* powers of :math:`q^{-1}`, ``(p0, p1, ..., pn)``,
which is the order used by the thesis tables (Table A.2) and by
:func:`scipy.signal.lfilter`. Its roots in the z-plane are the roots of
:math:`z^n P(z^{-1}) = p_0 z^n + \dots + p_n`, i.e. :func:`numpy.roots` of the same
sequence; the polynomial is (strictly) stable when every root satisfies :math:`|z| < 1`.

The transfer function q^-d B/A itself (validation, A1, frequency response, the closed-loop
polynomial) is :class:`cnc_common.transfer_function.TransferFunction`; this module keeps
the polynomial helpers of the identification's estimators.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cnc_common.transfer_function import closed_loop_polynomial as common_closed_loop_polynomial

from .errors import ConfigurationError

if TYPE_CHECKING:
    from collections.abc import Sequence

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

#: The difference operator :math:`\Delta(q^{-1}) = 1 - q^{-1}` (integrator removal).
DIFFERENCE: tuple[float, float] = (1.0, -1.0)


def as_poly(coefficients: ArrayLike, *, name: str = "polynomial") -> FloatArray:
    """Convert coefficients to a finite 1-D float array of at least one element.

    Args:
        coefficients: Coefficients in ascending powers of q^-1.
        name: Name used in the error message.

    Returns:
        A new float64 array.

    Raises:
        ConfigurationError: Empty, multi-dimensional or non-finite coefficients.
    """
    array = np.array(coefficients, dtype=np.float64, ndmin=1)
    if array.ndim != 1 or array.size == 0:
        raise ConfigurationError(f"number of coefficients of {name}", int(array.size), "1..")
    bad = int(np.count_nonzero(~np.isfinite(array)))
    if bad:
        raise ConfigurationError(f"number of non-finite coefficients of {name}", bad, 0,
                                 relation="exceeds the maximum")
    return array


def poly_mul(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Product :math:`P(q^{-1}) Q(q^{-1})` (a convolution of the coefficient sequences)."""
    return np.convolve(as_poly(p), as_poly(q)).astype(np.float64)


def poly_shift(p: ArrayLike, delay: int) -> FloatArray:
    r"""Multiply by :math:`q^{-d}`: prepend ``delay`` zero coefficients."""
    if delay < 0:
        raise ConfigurationError("delay d", delay, ">= 0", unit="samples")
    return np.concatenate([np.zeros(delay), as_poly(p)])


def roots(p: ArrayLike) -> ComplexArray:
    """Roots in the z-plane of :math:`z^n P(z^{-1})` (zeros at z = 0 for trailing zeros)."""
    array = as_poly(p)
    if array[0] == 0.0:
        raise ConfigurationError("leading coefficient p0", 0.0, "nonzero")
    return np.asarray(np.roots(array), dtype=np.complex128)


def max_root_magnitude(p: ArrayLike) -> float:
    r"""Spectral radius :math:`\max |z_i|` of the roots (0 for a constant)."""
    r = roots(p)
    return float(np.max(np.abs(r))) if r.size else 0.0


def closed_loop_polynomial(
    a: ArrayLike, *, b: ArrayLike, delay: int, r: ArrayLike, s: ArrayLike
) -> FloatArray:
    r"""Characteristic polynomial of a plant :math:`q^{-d}B/A` under an RST controller.

    .. math:: P(q^{-1}) = A(q^{-1}) S(q^{-1}) + q^{-d} B(q^{-1}) R(q^{-1})   \quad (A\text{-}15)

    The coefficients are checked here (finite, non-empty, d >= 0, as every polynomial of this
    package) and P is built by :func:`cnc_common.transfer_function.closed_loop_polynomial`,
    the stack's one builder.

    Args:
        a: Plant denominator A.
        b: Plant numerator B (coefficient of q^0 first, before the delay).
        delay: Pure delay d [samples].
        r: Controller feedback polynomial R.
        s: Controller polynomial S (acting on u).

    Returns:
        The coefficients of P.

    Raises:
        ConfigurationError: empty or non-finite coefficients, or d < 0.
    """
    if delay < 0:
        raise ConfigurationError("delay d", delay, ">= 0", unit="samples")
    return common_closed_loop_polynomial(as_poly(a, name="A"), as_poly(b, name="B"),
                                         delay=delay, r=as_poly(r, name="R"),
                                         s=as_poly(s, name="S"))


def as_tuple(p: ArrayLike | Sequence[float]) -> tuple[float, ...]:
    """Coefficients as an immutable tuple of Python floats (for frozen dataclasses)."""
    return tuple(float(c) for c in as_poly(p))
