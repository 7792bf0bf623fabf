r"""Pre- and post-processing of the closed-loop training data (thesis section A.4).

**Known integrator.** The axis :math:`y/u = q^{-d}B / (A_1 (1 - q^{-1}))` is identified
through the output variation (eq. A-2 of section A.4)

.. math:: y'(k) = (1 - q^{-1})\, y(k) = y(k) - y(k-1), \qquad
          A_1(q^{-1})\, y'(k) = q^{-d} B(q^{-1})\, u(k).

**Scaling.** :math:`y'` is scaled so that it spans the same range as u (eq. A-3),

.. math:: \alpha = \frac{u_{max} - u_{min}}{y'_{max} - y'_{min}} \;[\mathrm{V/mm}], \qquad
          y_\alpha(k) = \alpha\, y'(k), \qquad
          A_1\, y_\alpha = q^{-d} B_1\, u, \quad B_1 = \alpha B \quad (A\text{-}4).

**Equivalent controller (Fig. A.3).** Moving the integrator out of the plant and the
scaling into the feedback path, the loop :math:`S u = T r - R y` becomes

.. math:: S'(q^{-1})\, u = T'(q^{-1})\, r - R'(q^{-1})\, y_\alpha, \qquad
          S' = S (1 - q^{-1}), \; T' = T (1 - q^{-1}), \; R' = R / \alpha,

whose characteristic polynomial :math:`A_1 S' + q^{-d} B_1 R' = A S + q^{-d} B R` is the
original one. The excitation of the equivalent loop
:math:`v(k) = T'(q^{-1}) r(k) = (1 - q^{-1})[S u(k) + R y(k)]` is computed from the
reference when it is recorded and otherwise reconstructed from u and y (identical when the
controller acted on the recorded y).

**Post-processing** (eq. A-5): :math:`B = B_1 / \alpha`, :math:`A = A_1 (1 - q^{-1})`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import signal

from .errors import (
    ConfigurationError,
    ControllerMismatchError,
    DataShapeError,
    DataTooShortError,
    InsufficientExcitationError,
    NonFiniteDataError,
    PlantNotMovingError,
)
from .model import RSTController
from .polynomials import DIFFERENCE, FloatArray, as_poly, as_tuple, poly_mul

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: Default minimum span of y' in quantization steps (section A.4 scaling needs a y' that
#: is more than a few counts of the encoder, otherwise the "signal" is quantization noise).
MIN_QUANTIZATION_STEPS = 5.0


@dataclass(frozen=True, eq=False)
class IdentificationData:
    r"""Training data in the identification domain of section A.4 (all arrays aligned).

    Attributes:
        u: Plant input u(k) [V].
        z: Scaled output variation :math:`y_\alpha(k) = \alpha (y(k) - y(k-1))` [V].
        v: Excitation of the equivalent loop :math:`T'(q^{-1}) r(k)` [V].
        controller: Equivalent controller (R/alpha, S(1-q^-1), T(1-q^-1)).
        original_controller: The controller of the experiment (R, S, T).
        alpha: Scaling factor alpha [V/mm].
        ts: Sampling period [s].
        resolution: Position quantization step [mm] (0 when continuous/unknown).
        start: Index in the original record of the first aligned sample.
    """

    u: FloatArray
    z: FloatArray
    v: FloatArray
    controller: RSTController
    original_controller: RSTController
    alpha: float
    ts: float
    resolution: float
    start: int

    @property
    def n_samples(self) -> int:
        """Number of aligned samples N."""
        return int(self.u.size)


def difference(y: ArrayLike) -> FloatArray:
    """Output variation :math:`y'(k) = y(k) - y(k-1)`, k = 1..N-1 (length N-1)."""
    return np.diff(np.asarray(y, dtype=np.float64))


def scale_factor(u: ArrayLike, y_variation: ArrayLike) -> float:
    r"""Scaling :math:`\alpha = (u_{max} - u_{min}) / (y'_{max} - y'_{min})` (eq. A-3)."""
    span_y = float(np.ptp(np.asarray(y_variation, dtype=np.float64)))
    if span_y <= 0.0:
        raise PlantNotMovingError("span of the output variation y'", span_y, 0.0, unit="mm",
                                  relation="is not above the minimum")
    return float(np.ptp(np.asarray(u, dtype=np.float64))) / span_y


def equivalent_controller(controller: RSTController, *, alpha: float) -> RSTController:
    r"""Controller of Fig. A.3(c): :math:`R' = R/\alpha`, :math:`S' = S(1-q^{-1})`, T' likewise."""
    if not np.isfinite(alpha) or alpha <= 0.0:
        raise ConfigurationError("scaling factor alpha", alpha, "> 0", unit="V/mm")
    return RSTController(
        r=as_tuple(np.asarray(controller.r) / alpha),
        s=as_tuple(poly_mul(controller.s, DIFFERENCE)),
        t=as_tuple(poly_mul(controller.t, DIFFERENCE)),
    )


def postprocess(
    a1: ArrayLike, b1: ArrayLike, *, alpha: float
) -> tuple[FloatArray, FloatArray]:
    r"""Back to :math:`y/u = q^{-d}B/A`: :math:`B = B_1/\alpha`, :math:`A = A_1(1-q^{-1})` (A-5).

    Args:
        a1: Estimated :math:`A_1` (monic) of the identification domain.
        b1: Estimated :math:`B_1 = \alpha B` [V/V].
        alpha: Scaling factor used in pre-processing [V/mm].

    Returns:
        (A, B) with A including the integrator and B in mm/V.
    """
    if not np.isfinite(alpha) or alpha <= 0.0:
        raise ConfigurationError("scaling factor alpha", alpha, "> 0", unit="V/mm")
    return poly_mul(a1, DIFFERENCE), as_poly(b1) / alpha


def infer_resolution(y: ArrayLike, *, tolerance: float = 1e-6) -> float:
    """Quantization step of a position record, or 0.0 when it is not on a lattice.

    The step is the smallest non-zero :math:`|y(k) - y(k-1)|`; the record is accepted as
    quantized when every variation is an integer multiple of it (within ``tolerance``
    steps plus floating-point rounding).

    Args:
        y: Position samples [mm].
        tolerance: Admissible deviation from an integer multiple [steps].

    Returns:
        The step [mm], or 0.0 for continuous (e.g. noisy, unquantized) data.
    """
    steps = np.abs(np.diff(np.asarray(y, dtype=np.float64)))
    nonzero = steps[steps > 0.0]
    if nonzero.size == 0:
        return 0.0
    step = float(np.min(nonzero))
    ratio = nonzero / step
    rounding = 64.0 * np.finfo(np.float64).eps * float(np.max(np.abs(np.asarray(y)))) / step
    if float(np.max(np.abs(ratio - np.round(ratio)))) <= tolerance + rounding:
        return step
    return 0.0


def _as_signal(values: ArrayLike, *, name: str) -> FloatArray:
    """A finite 1-D float copy of a recorded signal."""
    array = np.array(values, dtype=np.float64)
    if array.ndim != 1:
        raise DataShapeError(f"number of dimensions of {name}", array.ndim, 1)
    bad = int(np.count_nonzero(~np.isfinite(array)))
    if bad:
        raise NonFiniteDataError(f"number of non-finite samples in {name}", bad, 0)
    return array


def _check_motion(u: FloatArray, y: FloatArray, *, resolution: float) -> None:
    """Raise when the axis did not move or the input was not excited."""
    span_y = float(np.ptp(y))
    if span_y <= resolution:
        raise PlantNotMovingError(
            "position range max(y) - min(y)", span_y, resolution, unit="mm",
            relation="is not above the minimum",
            hint="the axis did not move: is the drive enabled and the reference excited?")
    span_u = float(np.ptp(u))
    if span_u <= 0.0:
        raise InsufficientExcitationError("input range max(u) - min(u)", span_u, 0.0,
                                          unit="V", relation="is not above the minimum")


def _check_quantization(y_variation: FloatArray, *, resolution: float, min_steps: float) -> None:
    """Raise when y' spans fewer than ``min_steps`` quantization steps."""
    if resolution <= 0.0:
        return
    steps = float(np.ptp(y_variation)) / resolution
    if steps < min_steps:
        raise InsufficientExcitationError(
            "span of the output variation y'(k) = y(k) - y(k-1)", steps, min_steps,
            unit="quantization steps",
            hint=f"resolution {resolution:.6g} mm: raise the PRBS amplitude")


def _fir(poly: tuple[float, ...], x: FloatArray) -> FloatArray:
    """FIR filter :math:`P(q^{-1}) x(k)` with zero initial conditions."""
    return np.asarray(signal.lfilter(np.asarray(poly), [1.0], x), dtype=np.float64)


def _excitation(
    u: FloatArray, y: FloatArray, *, controller: RSTController,
    reference: FloatArray | None, tolerance: float, start: int,
) -> FloatArray:
    """T r(k) (from the reference, or reconstructed as S u + R y), checked for consistency."""
    reconstructed = _fir(controller.s, u) + _fir(controller.r, y)
    if reference is None:
        return reconstructed
    from_reference = _fir(controller.t, reference)
    window = slice(start - 1, None)
    scale = max(float(np.ptp(from_reference[window])), np.finfo(np.float64).tiny)
    mismatch = float(np.max(np.abs(from_reference[window] - reconstructed[window]))) / scale
    if mismatch > tolerance:
        raise ControllerMismatchError(
            "max |T r - (S u + R y)| / range(T r)", mismatch, tolerance,
            hint="the declared controller does not match the recorded r, u, y")
    return from_reference


def preprocess(
    u: ArrayLike,
    y: ArrayLike,
    *,
    ts: float,
    controller: RSTController | None = None,
    reference: ArrayLike | None = None,
    resolution: float | None = None,
    min_quantization_steps: float = MIN_QUANTIZATION_STEPS,
    mismatch_tolerance: float = 1e-3,
) -> IdentificationData:
    r"""Turn a closed-loop record (u, y[, r]) into the identification domain of A.4.

    Args:
        u: Plant input (controller output) u(k) [V].
        y: Measured position y(k) [mm] (the signal the controller fed back).
        ts: Sampling period [s].
        controller: Controller of the experiment; P loop with Kp = 1 V/mm if None.
        reference: Reference r(k) [mm]; if None the excitation is reconstructed from u, y.
        resolution: Position quantization step [mm]; inferred from y if None (0 = none).
        min_quantization_steps: Minimum span of y' in quantization steps.
        mismatch_tolerance: Relative tolerance of the check :math:`S u + R y = T r`.

    Returns:
        The aligned, scaled data with the equivalent controller.

    Raises:
        DataShapeError, NonFiniteDataError, DataTooShortError: Unusable record.
        PlantNotMovingError: y is constant (within one quantization step).
        InsufficientExcitationError: u constant, or y' spans too few quantization steps.
        ControllerMismatchError: The recorded r, u, y contradict the declared controller.
    """
    if not np.isfinite(ts) or ts <= 0.0:
        raise ConfigurationError("sampling period Ts", ts, "> 0", unit="s")
    ctrl = RSTController.proportional(1.0) if controller is None else controller
    u_arr, y_arr = _as_signal(u, name="u"), _as_signal(y, name="y")
    if u_arr.size != y_arr.size:
        raise DataShapeError("length of y", int(y_arr.size), int(u_arr.size),
                             relation="differs from the length of u,", unit="samples")
    r_arr = None if reference is None else _as_signal(reference, name="r")
    if r_arr is not None and r_arr.size != u_arr.size:
        raise DataShapeError("length of r", int(r_arr.size), int(u_arr.size),
                             relation="differs from the length of u,", unit="samples")
    start = ctrl.order + 2
    if u_arr.size < start + 2:
        raise DataTooShortError("number of samples N", int(u_arr.size), start + 2,
                                unit="samples")
    res = infer_resolution(y_arr) if resolution is None else float(resolution)
    if not np.isfinite(res) or res < 0.0:
        raise ConfigurationError("position resolution", res, ">= 0", unit="mm")
    _check_motion(u_arr, y_arr, resolution=res)
    variation = np.concatenate([[0.0], difference(y_arr)])
    _check_quantization(variation[1:], resolution=res, min_steps=min_quantization_steps)
    excitation = _excitation(u_arr, y_arr, controller=ctrl, reference=r_arr,
                             tolerance=mismatch_tolerance, start=start)
    u_w, dy_w = u_arr[start:], variation[start:]
    alpha = scale_factor(u_w, dy_w)
    v_w = np.diff(excitation)[start - 1:]
    return IdentificationData(
        u=_frozen(u_w), z=_frozen(alpha * dy_w), v=_frozen(v_w),
        controller=equivalent_controller(ctrl, alpha=alpha), original_controller=ctrl,
        alpha=alpha, ts=float(ts), resolution=res, start=start)


def _frozen(array: FloatArray) -> FloatArray:
    """A read-only contiguous copy (the data classes are immutable)."""
    out = np.ascontiguousarray(array, dtype=np.float64).copy()
    out.flags.writeable = False
    return out
