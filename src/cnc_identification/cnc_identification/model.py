r"""Discrete-time axis models and the RST controller of the identification loop.

Plant (thesis eq. A-1, Table A.2), input u [V], output y [mm], sampling period Ts [s]:

.. math::

    A(q^{-1})\, y(k) = q^{-d} B(q^{-1})\, u(k), \qquad
    A = A_1(q^{-1})(1 - q^{-1}),

    B(q^{-1}) = b_0 + b_1 q^{-1} + \dots + b_{n_B} q^{-n_B} \;[\mathrm{mm/V}], \qquad
    A_1(q^{-1}) = 1 + a_1 q^{-1} + \dots + a_{n_A} q^{-n_A}.

Controller (Fig. A.2), reference r [mm]:

.. math:: S(q^{-1})\, u(k) = T(q^{-1})\, r(k) - R(q^{-1})\, y(k),

so the proportional position loop of the identification experiment is
:math:`R = T = K_p`, :math:`S = 1` (:math:`K_p = 1` V/mm gives the thesis' R = S = T = 1).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from cnc_common.errors import TransferFunctionError
from cnc_common.transfer_function import TransferFunction, remove_integrator

from .errors import ConfigurationError
from .polynomials import ComplexArray, as_poly, as_tuple

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

_MODEL_KEYS = ("a", "b", "delay", "ts")


@dataclass(frozen=True)
class RSTController:
    r"""Two-degree-of-freedom controller :math:`S u = T r - R y` (polynomials in q^-1).

    Attributes:
        r: Feedback polynomial R [V/mm].
        s: Polynomial S acting on u (dimensionless, ``s[0] != 0``).
        t: Feedforward polynomial T [V/mm].
    """

    r: tuple[float, ...] = (1.0,)
    s: tuple[float, ...] = (1.0,)
    t: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        """Normalise the coefficients to float tuples and check ``s[0] != 0``."""
        for name in ("r", "s", "t"):
            object.__setattr__(self, name, as_tuple(getattr(self, name)))
        if self.s[0] == 0.0:
            raise ConfigurationError("controller coefficient s0", 0.0, "nonzero")

    @classmethod
    def proportional(cls, kp: float = 1.0) -> RSTController:
        """P position loop :math:`u(k) = K_p (r(k) - y(k))`, ``kp`` in V/mm."""
        if not np.isfinite(kp) or kp <= 0.0:
            raise ConfigurationError("proportional gain Kp", kp, "> 0", unit="V/mm")
        return cls(r=(kp,), s=(1.0,), t=(kp,))

    @property
    def order(self) -> int:
        """Largest degree among R, S and T [samples of memory]."""
        return max(len(self.r), len(self.s), len(self.t)) - 1


def _transfer_function(a: tuple[float, ...], b: tuple[float, ...], delay: int,
                       ts: float) -> TransferFunction:
    """Validate the structural fields of a :class:`DiscreteModel` through the one model type.

    Raises:
        ConfigurationError: the transfer function's rules are broken (A monic, B not zero,
            d >= 0, Ts > 0), with the quantity, value and limit of the broken rule.
    """
    try:
        return TransferFunction(b, a, delay, ts)
    except TransferFunctionError as error:
        raise ConfigurationError(f"model {error.quantity}", str(error.value), error.limit,
                                 relation=error.relation) from error


@dataclass(frozen=True)
class DiscreteModel:
    r"""Identified open-loop axis model :math:`y/u = q^{-d} B(q^{-1}) / A(q^{-1})`.

    Attributes:
        a: A including the integrator, ``a[0] = 1`` (Table A.2 row "A").
        b: B [mm/V], coefficient of :math:`q^0` (after the delay) first (row "B").
        delay: Pure delay d [samples].
        ts: Sampling period [s].
        method: Identification method that produced the model ("cloe", ...).
        r0: Validation R(0), mean square closed-loop output error (identification domain).
        rn_max: Largest normalised cross-correlation :math:`\max_i |R_N(i)|`.
        n_samples: Number of samples the model was identified from.
        alpha: Output scaling factor used in pre-processing [V/mm].
        passed_validation: Whether :math:`|R_N(i)| \le \beta/\sqrt{N}` held for all lags.
        integrator: Whether A contains the factor :math:`(1 - q^{-1})`.
        passes: Passes over the data the method used.
        extra: Further figures of the method, by name.
        tf: The validated transfer function q^-d B/A the math is delegated to.
    """

    a: tuple[float, ...]
    b: tuple[float, ...]
    delay: int
    ts: float
    method: str = "unknown"
    r0: float = float("nan")
    rn_max: float = float("nan")
    n_samples: int = 0
    alpha: float = 1.0
    passed_validation: bool = False
    integrator: bool = True
    passes: int = 0
    extra: Mapping[str, float] = field(default_factory=dict, compare=False)
    tf: TransferFunction = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Normalise the coefficients to float tuples and validate them."""
        object.__setattr__(self, "a", as_tuple(self.a))
        object.__setattr__(self, "b", as_tuple(self.b))
        for name, kind in (("delay", int), ("ts", float), ("r0", float), ("rn_max", float),
                           ("n_samples", int), ("alpha", float), ("passes", int),
                           ("passed_validation", bool), ("integrator", bool),
                           ("method", str)):
            object.__setattr__(self, name, kind(getattr(self, name)))
        object.__setattr__(self, "extra", {str(k): float(v) for k, v in self.extra.items()})
        object.__setattr__(self, "tf", _transfer_function(self.a, self.b, self.delay, self.ts))

    @property
    def a1(self) -> tuple[float, ...]:
        r"""A without the integrator, :math:`A_1 = A / (1 - q^{-1})` (A itself if none)."""
        if not self.integrator:
            return self.a
        return as_tuple(remove_integrator(self.a))

    @property
    def orders(self) -> tuple[int, int]:
        """(nA, nB): degree of A1 and degree of B."""
        return len(self.a1) - 1, len(np.trim_zeros(np.array(self.b), "b")) - 1

    def frequency_response(self, freqs_hz: ArrayLike) -> ComplexArray:
        r"""Open-loop frequency response :math:`G(e^{j\omega})` [mm/V].

        .. math:: G = e^{-j\omega d} B(e^{-j\omega}) / A(e^{-j\omega}),
                  \quad \omega = 2 \pi f T_s

        Args:
            freqs_hz: Frequencies f [Hz]; at f = 0 an integrating model returns ``inf``.

        Returns:
            Complex response in mm/V (:meth:`TransferFunction.frequency_response`).
        """
        return self.tf.frequency_response(freqs_hz)

    def to_dict(self) -> dict[str, Any]:
        """JSON/YAML-friendly representation (lists of floats, plain scalars)."""
        return {
            "a": list(self.a), "b": list(self.b), "delay": self.delay, "ts": self.ts,
            "method": self.method, "r0": self.r0, "rn_max": self.rn_max,
            "n_samples": self.n_samples, "alpha": self.alpha,
            "passed_validation": self.passed_validation, "integrator": self.integrator,
            "passes": self.passes, "extra": dict(self.extra),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DiscreteModel:
        """Inverse of :meth:`to_dict`; only "a", "b", "delay" and "ts" are required.

        Raises:
            ConfigurationError: A required key is missing.
        """
        missing = [key for key in _MODEL_KEYS if key not in data]
        if missing:
            raise ConfigurationError("missing model keys", ", ".join(missing), "none",
                                     relation="must be")
        optional = {k: data[k] for k in ("method", "r0", "rn_max", "n_samples", "alpha",
                                          "passed_validation", "integrator", "passes")
                    if k in data}
        extra = {str(k): float(v) for k, v in dict(data.get("extra", {})).items()}
        return cls(a=tuple(_floats(data["a"])), b=tuple(_floats(data["b"])),
                   delay=int(data["delay"]), ts=float(data["ts"]), extra=extra, **optional)


def _floats(values: Sequence[Any]) -> list[float]:
    """Convert a sequence of numbers to Python floats."""
    return [float(v) for v in as_poly(values)]
