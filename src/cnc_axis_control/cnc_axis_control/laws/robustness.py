"""The one robustness check of every law: closed-loop poles at the model's delay d and at d + 1.

Every law's feedback from the measured position, linearized, is an RST controller
(:class:`Feedback`): S(q^-1) u(k) = T r - R(q^-1) y(k). Against the axis model y/u = q^-d B/A,
and against the same axis seen with one more sample of delay, the closed loop has the
characteristic polynomial

    P_j = A S + q^-(d + j) B R,        j = 0 (the model), j = 1 (one sample late),      (1)

(:func:`cnc_common.transfer_function.closed_loop_polynomial`). In real time an axis node
answers some samples one period late and the plant then applies its previous command
(:mod:`cnc_sim_plant.lockstep`), so the machine sees the law with delay d for some samples and
d + 1 for others; a law that runs in real time must be stable and damped at both.

The margin. Each root z of P_j, with s = ln(z) / Ts and damping ratio zeta = -Re(s) / |s|
(zeta = 1 on the positive real axis), must

* lie within ``RADIUS_LIMIT`` = exp(-Ts / TAU_LIMIT): every mode decays with a time constant of
  at most ``TAU_LIMIT`` (a stability margin; an integrator left in the loop is refused), and
* have zeta >= ``DAMPING_LIMIT``, unless it is fast, |z| <= ``FAST_RADIUS``: such a mode decays
  to 1 % within 13 samples whatever its damping (ISMC cancels the zeros of B, one of them at
  z = -0.68 on the Y axis of Table A.2, zeta = 0.12).

A switching (sliding) term is linearized inside its boundary layer, where sat(s / phi) =
s / phi, and output limits are left out (the loop is checked unsaturated). In lockstep the
plant applies every command at its sample, so there the check asks only for stability (every
|z| < 1) at delay d, which keeps what lockstep accepted before; in real time it asks for the
full margin at d and d + 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from cnc_common.transfer_function import closed_loop_polynomial

if TYPE_CHECKING:
    from cnc_axis_control.model import AxisModel

__all__ = [
    "DAMPING_LIMIT",
    "FAST_RADIUS",
    "TAU_LIMIT",
    "Feedback",
    "PoleMargin",
    "checked_delays",
    "closed_loop_poles",
    "damping_ratios",
    "pole_margin",
    "robustness_problem",
]

DAMPING_LIMIT = 0.3
"""Smallest damping ratio of a closed-loop pole outside ``FAST_RADIUS`` in real time: an
oscillation loses 86 % of its amplitude per period (a step overshoots by at most 37 %)."""

FAST_RADIUS = 0.7
"""Poles with |z| at most this decay to 1 % within 13 samples and need no damping limit."""

TAU_LIMIT = 2.0
"""Longest time constant of a closed-loop mode in real time, s (the radius limit
exp(-Ts / TAU_LIMIT) is 0.9995 at Ts = 1 ms)."""


@dataclass(frozen=True)
class Feedback:
    """A law's linear feedback S(q^-1) u = -R(q^-1) y (+ terms in r), coefficients of q^0, q^-1...

    Attributes:
        r: R, V/mm.
        s: S (s[0] != 0), dimensionless.
    """

    r: tuple[float, ...]
    s: tuple[float, ...]

    @classmethod
    def of(cls, r: npt.ArrayLike, s: npt.ArrayLike) -> Feedback:
        """Return the feedback of polynomial arrays ``r`` and ``s``."""
        return cls(tuple(float(c) for c in np.ravel(r)), tuple(float(c) for c in np.ravel(s)))


@dataclass(frozen=True)
class PoleMargin:
    """The closed loop at one delay: its poles and the worst of them against the margin.

    Attributes:
        delay: Delay of the axis the loop was closed around, samples.
        poles: Roots of (1) in z.
        radius: Largest |z|.
        damping: Smallest damping ratio of the poles outside ``FAST_RADIUS`` (1.0 if none).
        worst: The pole of smallest damping outside ``FAST_RADIUS``, or the largest one.
    """

    delay: int
    poles: np.ndarray
    radius: float
    damping: float
    worst: complex


def closed_loop_poles(model: AxisModel, feedback: Feedback, delay: int) -> np.ndarray:
    """Return the roots in z of A S + q^-delay B R, eq. (1), for the model's A and B."""
    poly = closed_loop_polynomial(model.a, model.b, delay=delay, r=feedback.r, s=feedback.s)
    return np.asarray(np.roots(poly), dtype=np.complex128)


def damping_ratios(poles: npt.ArrayLike, ts: float) -> np.ndarray:
    """Return zeta = -Re(s)/|s| of s = ln(z)/Ts per pole (1 at z = 0, 0 on the unit circle)."""
    z = np.asarray(poles, dtype=np.complex128)
    out = np.ones(z.shape)
    nonzero = np.abs(z) > 0.0
    s = np.log(z[nonzero]) / ts
    size = np.abs(s)
    out[nonzero] = np.where(size > 0.0, -s.real / np.where(size > 0.0, size, 1.0), 0.0)
    return out


def pole_margin(model: AxisModel, feedback: Feedback, delay: int) -> PoleMargin:
    """Return the poles of the loop closed around ``model`` with delay ``delay`` and the worst."""
    poles = closed_loop_poles(model, feedback, delay)
    radii = np.abs(poles)
    zeta = damping_ratios(poles, model.ts)
    slow = radii > FAST_RADIUS
    if slow.any():
        index = int(np.flatnonzero(slow)[np.argmin(zeta[slow])])
        damping = float(zeta[index])
    else:
        index, damping = int(np.argmax(radii)), 1.0
    if radii.max() >= 1.0:
        index = int(np.argmax(radii))
    return PoleMargin(delay, poles, float(radii.max()), damping, complex(poles[index]))


def checked_delays(model: AxisModel, *, realtime: bool) -> tuple[int, ...]:
    """Return the delays the check covers: d, and d + 1 in real time."""
    return (model.delay, model.delay + 1) if realtime else (model.delay,)


def _limits(ts: float, *, realtime: bool) -> tuple[float, float]:
    """Return (radius limit, damping limit) of a mode."""
    if not realtime:
        return 1.0, 0.0
    return math.exp(-ts / TAU_LIMIT), DAMPING_LIMIT


def robustness_problem(law: str, axis: str, model: AxisModel, feedback: Feedback, *,
                       realtime: bool) -> str | None:
    """Return why law ``law`` on ``axis`` is unstable or badly damped at d or d + 1, or None.

    In lockstep only delay d is checked, for stability (|z| < 1); in real time delays d and
    d + 1 against the full margin of the module docstring.
    """
    radius_limit, damping_limit = _limits(model.ts, realtime=realtime)
    mode = "real time" if realtime else "lockstep"
    for delay in checked_delays(model, realtime=realtime):
        margin = pole_margin(model, feedback, delay)
        late = "" if delay == model.delay else " (one sample late)"
        where = f"axis {axis}: {law} in {mode} at delay {delay}{late}"
        if margin.radius >= radius_limit:
            return (f"{where} has a closed-loop pole of radius {margin.radius:.4f} at "
                    f"{_z(margin.worst)}; the limit is |z| < {radius_limit:.4f}"
                    f"{_stable_note(realtime)}")
        if margin.damping < damping_limit:
            return (f"{where} has a closed-loop pole at {_z(margin.worst)} (radius "
                    f"{abs(margin.worst):.4f}) with damping ratio {margin.damping:.3f}; the limit "
                    f"is zeta >= {damping_limit} for poles with |z| > {FAST_RADIUS}")
    return None


def _z(pole: complex) -> str:
    """Format a pole for a message."""
    return f"z = {pole.real:.4f}{pole.imag:+.4f}j"


def _stable_note(realtime: bool) -> str:
    """Explain the radius limit in a message."""
    return f" (time constant <= {TAU_LIMIT:g} s)" if realtime else " (stability)"
