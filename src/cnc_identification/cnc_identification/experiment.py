r"""The closed-loop identification experiment: simulation and safety checks (section A.6).

**Simulation** (:func:`simulate_closed_loop_experiment`): the plant
:math:`A(q^{-1}) y_0(k) = q^{-d}B(q^{-1}) u(k)` (u [V], y [mm]) is measured with white
noise and an encoder quantization,

.. math:: y(k) = Q\big(y_0(k) + n(k)\big), \qquad Q(x) = q_y\,\mathrm{round}(x / q_y),
          \qquad n \sim \mathcal N(0, \sigma^2),

and the controller acts on the *measured* position (as on the machine),
:math:`S u(k) = T r(k) - R y(k)`, by default :math:`u(k) = K_p (r(k) - y(k))`.

**Safety** (pure functions for the node that runs the real experiment; the PRBS steps
the reference by :math:`2a` so a P loop sees following errors up to :math:`2a` and
commands up to :math:`2 K_p a`):

* :func:`check_plan` rejects an amplitude whose worst-case following error or command
  exceeds the limits before the experiment starts;
* :func:`check_sample` is called every sample and returns the abort reason (or None);
* :func:`check_record` replays a whole record (first violation).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from .errors import ConfigurationError, DataShapeError
from .model import RSTController
from .polynomials import FloatArray, as_poly

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


@dataclass(frozen=True, eq=False)
class ClosedLoopRecord:
    """Signals of a closed-loop experiment (all of length N).

    Attributes:
        r: Reference [mm].
        u: Controller output [V].
        y: Measured (noisy, quantized) position [mm].
        y_true: Noise-free plant output [mm].
        ts: Sampling period [s].
    """

    r: FloatArray
    u: FloatArray
    y: FloatArray
    y_true: FloatArray
    ts: float


def simulate_closed_loop_experiment(
    model_a: ArrayLike,
    model_b: ArrayLike,
    delay: int,
    r: ArrayLike,
    *,
    kp: float = 1.0,
    noise_std: float = 0.0,
    quantization: float = 0.0,
    seed: int = 0,
    controller: RSTController | None = None,
    ts: float = 1e-3,
) -> ClosedLoopRecord:
    r"""Simulate the identification experiment on a known model (tests and demos).

    Args:
        model_a: A(q^-1) of the plant, ``a[0] = 1`` (with the integrator, Table A.2).
        model_b: B(q^-1) [mm/V], coefficient of q^0 after the delay first.
        delay: d >= 1 [samples].
        r: Reference r(k) [mm] (e.g. a PRBS).
        kp: Proportional gain [V/mm] of the P loop (ignored when ``controller`` given).
        noise_std: sigma of the white measurement noise on y [mm].
        quantization: Encoder resolution :math:`q_y` [mm] (0: none).
        seed: Seed of the noise generator.
        controller: RST controller; ``RSTController.proportional(kp)`` if None.
        ts: Sampling period [s] (stored in the record).

    Returns:
        The record (r, u, y, y_true).
    """
    a, b = as_poly(model_a, name="A"), as_poly(model_b, name="B")
    if a[0] != 1.0:
        raise ConfigurationError("leading coefficient a0 of A", float(a[0]), 1.0,
                                 relation="differs from the required")
    if int(delay) != delay or delay < 1:
        raise ConfigurationError("delay d", delay, ">= 1 (integer)", unit="samples")
    if noise_std < 0.0 or quantization < 0.0:
        raise ConfigurationError("noise_std / quantization", min(noise_std, quantization),
                                 ">= 0", unit="mm")
    ctrl = RSTController.proportional(kp) if controller is None else controller
    ref = np.asarray(r, dtype=np.float64)
    if ref.ndim != 1:
        raise DataShapeError("number of dimensions of r", ref.ndim, 1)
    noise = np.random.default_rng(seed).normal(0.0, noise_std, ref.size) if noise_std else (
        np.zeros(ref.size))
    return _simulate(a, b, int(delay), ref, noise=noise, quantization=quantization, ctrl=ctrl,
                     ts=ts)


def _simulate(
    a: FloatArray, b: FloatArray, delay: int, ref: FloatArray, *, noise: FloatArray,
    quantization: float, ctrl: RSTController, ts: float,
) -> ClosedLoopRecord:
    """Per-sample loop (the quantizer makes the loop nonlinear)."""
    n = ref.size
    a_tail, b_list = a[1:].tolist(), b.tolist()
    rr, ss, tt = list(ctrl.r), list(ctrl.s), list(ctrl.t)
    y0, y, u = [0.0] * n, [0.0] * n, [0.0] * n
    rl, nl = ref.tolist(), noise.tolist()
    for k in range(n):
        acc = -sum(c * y0[k - 1 - i] for i, c in enumerate(a_tail) if k - 1 - i >= 0)
        acc += sum(c * u[k - delay - j] for j, c in enumerate(b_list) if k - delay - j >= 0)
        y0[k] = acc
        measured = acc + nl[k]
        if quantization > 0.0:
            measured = quantization * round(measured / quantization)
        y[k] = measured
        drive = sum(c * rl[k - i] for i, c in enumerate(tt) if k - i >= 0)
        drive -= sum(c * y[k - i] for i, c in enumerate(rr) if k - i >= 0)
        drive -= sum(c * u[k - i] for i, c in enumerate(ss) if i >= 1 and k - i >= 0)
        u[k] = drive / ss[0]
    return ClosedLoopRecord(r=ref.copy(), u=np.array(u), y=np.array(y), y_true=np.array(y0),
                            ts=float(ts))


class AbortReason(StrEnum):
    """Why a running identification experiment must be aborted."""

    FOLLOWING_ERROR = "following_error"
    COMMAND_LIMIT = "command_limit"
    TRAVEL_LIMIT = "travel_limit"
    NON_FINITE = "non_finite"


@dataclass(frozen=True)
class SafetyLimits:
    """Limits of an identification experiment on the machine.

    Attributes:
        max_following_error: Largest admissible :math:`|r - y|` [mm].
        max_command: Largest admissible :math:`|u|` [V] (drive input range).
        max_excursion: Largest admissible :math:`|y - y_{start}|` [mm] (travel).
    """

    max_following_error: float = 0.5
    max_command: float = 10.0
    max_excursion: float = 2.0

    def __post_init__(self) -> None:
        """All limits must be positive and finite."""
        for name in ("max_following_error", "max_command", "max_excursion"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ConfigurationError(f"safety limit {name}", value, "> 0")


@dataclass(frozen=True)
class SafetyViolation:
    """An abort decision.

    Attributes:
        reason: The violated limit.
        quantity: Name of the checked quantity.
        value: Its value.
        limit: The limit.
        sample: Sample index (-1 for a plan check).
    """

    reason: AbortReason
    quantity: str
    value: float
    limit: float
    sample: int = -1

    @property
    def message(self) -> str:
        """Human-readable abort message naming quantity, value and limit."""
        where = f" at sample {self.sample}" if self.sample >= 0 else ""
        return (f"abort ({self.reason}){where}: {self.quantity} = {self.value:.6g} exceeds "
                f"the limit {self.limit:.6g}")


def check_sample(
    limits: SafetyLimits,
    *,
    reference: float,
    position: float,
    command: float,
    start_position: float = 0.0,
    sample: int = -1,
) -> SafetyViolation | None:
    """Check one sample of a running experiment.

    Args:
        limits: The experiment limits.
        reference: r(k) [mm].
        position: Measured y(k) [mm].
        command: u(k) [V] about to be applied.
        start_position: Position at the start of the experiment [mm].
        sample: Sample index (for the message).

    Returns:
        The violation to abort on, or None when the sample is safe.
    """
    values = (reference, position, command)
    if not all(np.isfinite(v) for v in values):
        return SafetyViolation(AbortReason.NON_FINITE, "non-finite r, y or u", float("nan"),
                               0.0, sample)
    following = abs(reference - position)
    if following > limits.max_following_error:
        return SafetyViolation(AbortReason.FOLLOWING_ERROR, "|r - y| [mm]", following,
                               limits.max_following_error, sample)
    if abs(command) > limits.max_command:
        return SafetyViolation(AbortReason.COMMAND_LIMIT, "|u| [V]", abs(command),
                               limits.max_command, sample)
    excursion = abs(position - start_position)
    if excursion > limits.max_excursion:
        return SafetyViolation(AbortReason.TRAVEL_LIMIT, "|y - y_start| [mm]", excursion,
                               limits.max_excursion, sample)
    return None


def check_record(
    limits: SafetyLimits, *, reference: ArrayLike, position: ArrayLike, command: ArrayLike
) -> SafetyViolation | None:
    """First violation in a recorded experiment (start position = first sample), or None."""
    r = np.asarray(reference, dtype=np.float64)
    y = np.asarray(position, dtype=np.float64)
    u = np.asarray(command, dtype=np.float64)
    if not r.shape == y.shape == u.shape or r.ndim != 1 or r.size == 0:
        raise DataShapeError("shapes of r, y, u", f"{r.shape}, {y.shape}, {u.shape}",
                             "equal 1-D")
    start = float(y[0])
    for k in range(r.size):
        found = check_sample(limits, reference=float(r[k]), position=float(y[k]),
                             command=float(u[k]), start_position=start, sample=k)
        if found is not None:
            return found
    return None


def check_plan(
    limits: SafetyLimits, *, amplitude: float, kp: float = 1.0
) -> SafetyViolation | None:
    """Reject a PRBS amplitude whose worst-case P-loop transient breaks the limits.

    A reference step of :math:`2a` (a PRBS transition) gives at once a following error
    :math:`2a` and a command :math:`2 K_p a`.

    Args:
        limits: The experiment limits.
        amplitude: PRBS amplitude a [mm].
        kp: Proportional gain [V/mm].

    Returns:
        The violation, or None when the plan is admissible.
    """
    if not amplitude > 0.0 or not kp > 0.0:
        raise ConfigurationError("PRBS amplitude and Kp", min(amplitude, kp), "> 0")
    if 2.0 * amplitude > limits.max_following_error:
        return SafetyViolation(AbortReason.FOLLOWING_ERROR, "worst-case |r - y| = 2a [mm]",
                               2.0 * amplitude, limits.max_following_error)
    if 2.0 * kp * amplitude > limits.max_command:
        return SafetyViolation(AbortReason.COMMAND_LIMIT, "worst-case |u| = 2 Kp a [V]",
                               2.0 * kp * amplitude, limits.max_command)
    return None
