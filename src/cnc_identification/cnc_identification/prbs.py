r"""Pseudo-random binary sequences (thesis section A.3.2; Landau et al. ch. 5).

A maximum-length sequence is produced by an n-bit Fibonacci shift register
:math:`s(k) = (s_1, \dots, s_n)` whose new bit is the XOR of the tapped cells,

.. math::

    b(k+1) = s_{t_1}(k) \oplus s_{t_2}(k) \oplus \dots, \qquad
    s(k+1) = (b(k+1), s_1(k), \dots, s_{n-1}(k)),

with the taps of a primitive polynomial :math:`1 + \sum_i x^{t_i}` over GF(2)
(:data:`TAPS`), so that every non-zero state is visited and the bit sequence has the
period :math:`L = 2^n - 1`. Each bit is held for ``divider`` = p samples (clock
divider), so the signal period is :math:`p L` samples and the longest pulse lasts
:math:`n p` samples. Bits are mapped to :math:`\pm` amplitude; over one period there is
one more "+" than "-", so the mean is :math:`a / L` and the autocorrelation at non-zero
lags (p = 1) is :math:`-a^2 / L`: approximately white noise of variance :math:`a^2`.

Design rule (Landau): choose n and p so that the longest pulse :math:`n p T_s` exceeds
the rise time of the identified dynamics and :math:`p L` is at most the record length.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .errors import ConfigurationError

if TYPE_CHECKING:
    from .polynomials import FloatArray

#: Taps (cell numbers, 1-based, including n) of primitive feedback polynomials
#: :math:`1 + \sum x^{t}` for n = 2..32 (every entry is checked for primitivity in the
#: tests; n <= 16 also by running a full period).
TAPS: dict[int, tuple[int, ...]] = {
    2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4),
    9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 6, 4, 1), 13: (13, 4, 3, 1),
    14: (14, 5, 3, 1), 15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11),
    19: (19, 6, 2, 1), 20: (20, 17), 21: (21, 19), 22: (22, 21), 23: (23, 18),
    24: (24, 23, 22, 17), 25: (25, 22), 26: (26, 6, 2, 1), 27: (27, 5, 2, 1),
    28: (28, 25), 29: (29, 27), 30: (30, 6, 4, 1), 31: (31, 28), 32: (32, 22, 2, 1),
}


def prbs_period(n_bits: int, *, divider: int = 1) -> int:
    """Period of the PRBS signal in samples, :math:`p (2^n - 1)`."""
    _check_bits(n_bits)
    _check_divider(divider)
    return divider * ((1 << n_bits) - 1)


def prbs_bits(n_bits: int, *, length: int, seed_state: int | None = None) -> list[int]:
    """Raw register output bits (0/1), one per register clock.

    Args:
        n_bits: Register length n (2..32).
        length: Number of bits to produce.
        seed_state: Initial register contents, ``1 <= seed_state < 2**n`` (all ones if
            None).

    Returns:
        The bit sequence, periodic with period :math:`2^n - 1`.
    """
    _check_bits(n_bits)
    mask = (1 << n_bits) - 1
    state = mask if seed_state is None else int(seed_state)
    if not 1 <= state <= mask:
        raise ConfigurationError("PRBS seed_state", state, f"1..{mask}")
    shifts = tuple(t - 1 for t in TAPS[n_bits])
    bits = [0] * length
    for k in range(length):
        new = 0
        for shift in shifts:
            new ^= (state >> shift) & 1
        state = ((state << 1) | new) & mask
        bits[k] = new
    return bits


def prbs(
    n_bits: int,
    *,
    divider: int = 1,
    amplitude: float = 0.1,
    length: int | None = None,
    seed_state: int | None = None,
) -> FloatArray:
    r"""PRBS excitation signal with values :math:`\pm` ``amplitude``.

    Args:
        n_bits: Register length n (2..32); bit period :math:`2^n - 1`.
        divider: Clock divider p >= 1: every bit is held for p samples.
        amplitude: Signal amplitude a > 0 (units of the excited signal, e.g. mm).
        length: Number of samples; one full period :math:`p (2^n - 1)` if None.
        seed_state: Initial register state (all ones if None), see :func:`prbs_bits`.

    Returns:
        Float array of ``length`` samples.

    Raises:
        ConfigurationError: Invalid n, p, amplitude, length or seed.
    """
    period = prbs_period(n_bits, divider=divider)
    n_samples = period if length is None else int(length)
    if n_samples < 1:
        raise ConfigurationError("PRBS length", n_samples, ">= 1", unit="samples")
    if not np.isfinite(amplitude) or amplitude <= 0.0:
        raise ConfigurationError("PRBS amplitude", amplitude, "> 0")
    n_clocks = -(-n_samples // divider)
    bits = np.array(prbs_bits(n_bits, length=n_clocks, seed_state=seed_state), dtype=np.float64)
    held = np.repeat(bits, divider)[:n_samples]
    return np.asarray(amplitude * (2.0 * held - 1.0), dtype=np.float64)


def _check_bits(n_bits: int) -> None:
    """Raise unless a tap table entry exists for ``n_bits``."""
    if n_bits not in TAPS:
        raise ConfigurationError("PRBS register length n", n_bits, f"{min(TAPS)}..{max(TAPS)}",
                                 unit="bits")


def _check_divider(divider: int) -> None:
    """Raise unless the clock divider is a positive integer."""
    if int(divider) != divider or divider < 1:
        raise ConfigurationError("PRBS clock divider p", divider, ">= 1 (integer)")
