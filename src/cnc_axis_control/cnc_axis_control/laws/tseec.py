"""Taylor series expansion error compensation, TSEEC (Xi 2008, ch. 6; Xi, Poo & Hong 2008).

The closed-loop model of the axis under P control, derived from the open-loop model and Kp
(thesis §6.2, Appendix A), is Gcl = q^-d Kp B / (A + q^-d Kp B). Expanding it as a Taylor
series around the current point of the desired path predicts the actual position and the
tracking error from the reference and its derivatives
(:mod:`cnc_axis_control.laws.series`, eq. 2):

    y(t) = r(t) - sum_{i>=1} eps_i r^(i)(t),      1 - Gcl(e^{sT}) = sum_i eps_i s^i,    (1)

with eps_1 = 1/K (the ramp lag v/K), eps_2 the radial (acceleration) term of circles, ...
The compensation component is the deviation from the path point that the loop needs to land
exactly on it: with 1/Gcl(e^{sT}) = 1 + sum_{i>=1} phi_i s^i (phi_1 = eps_1,
phi_2 = eps_2 + eps_1^2, ...), feeding

    delta(k) = sum_{i=1..n} phi_i r^(i)(k)                                             (2)

forward as a reference correction gives y = r up to the truncation order n
(``tseec.order``; n = 2 uses the interpolator's exact velocity and acceleration, n = 3, 4
add the jerk and snap from central differences of the acceleration). A straight line in
cruise needs only phi_1 v and is compensated exactly; a circle of angular velocity w keeps a
radial residual of order phi_{n+1} w^{n+1} R for even n + 1 (about 0.01 um at n = 2 for
R = 10 mm and 4000 mm/min on Table A.2).

Modifications for the real machine (§6.5.2-6.5.4): the correction is low-pass filtered and
scaled by the compensation gain g,

    u(k) = Kp (r(k) + g sum_{j=-M..M} h_j delta(k + j) - y(k)),                         (3)

where h is a zero-phase Gaussian FIR with -3 dB at ``tseec.filter_cutoff``
(:func:`cnc_axis_control.laws.preview.gaussian_taps`). Filtering over the reference preview
makes the filter non-causal and phase-free, so it smooths the acceleration steps of the
trapezoidal profile without delaying the compensation; it needs M + 1 future samples (one
more for the central differences). g < 1 trades accuracy for robustness to model error.

Per-axis form: the thesis expands the *contour* error of both axes around the path point;
an :class:`AxisController` sees one axis, so this law removes each axis's predicted
*tracking* error instead, which removes the contour error of lines and circles as well
(and the tangential lag with it), matched axes or not.

At a switch the past corrections are extrapolated from v, a and the slope-limited jerk
(:func:`cnc_axis_control.laws.preview.starting_jerk`; exact on ramps and parabolas), and the
handover (:class:`cnc_axis_control.laws.handover.CommandBlend`) moves the axis from the
previous law's path onto this one no faster than the steady command changes.
"""

from __future__ import annotations

import numpy as np

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.gains import check_kp
from cnc_axis_control.laws.base import AxisSample, Handover, LawContext, LawSpec
from cnc_axis_control.laws.handover import CommandBlend
from cnc_axis_control.laws.p import proportional_feedback
from cnc_axis_control.laws.parameters import DEFAULT_CUTOFF, LAW_SPECS, law_specs
from cnc_axis_control.laws.preview import gaussian_taps, starting_jerk
from cnc_axis_control.laws.series import inverse_coefficients

__all__ = [
    "CUTOFF",
    "GAIN",
    "ORDER",
    "SPEC",
    "TseecLaw",
    "check_tseec",
    "required_preview",
]

# The parameters, declared in :class:`~cnc_axis_control.laws.parameters.TseecSettings`.
GAIN = LAW_SPECS["tseec.gain"]
CUTOFF = LAW_SPECS["tseec.filter_cutoff"]
ORDER = LAW_SPECS["tseec.order"]


def corrections(phi: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
                ts: float) -> np.ndarray:
    """Return delta of eq. (2) at the inner samples of velocity/acceleration windows.

    Args:
        phi: phi_1..phi_n, s^i.
        velocity: r' over consecutive samples, mm/s.
        acceleration: r'' over the same samples, mm/s^2.
        ts: Sample time, s.

    Returns:
        delta at samples 1..len-2 (the ends only serve the central differences), mm.
    """
    terms = [velocity[1:-1], acceleration[1:-1],
             (acceleration[2:] - acceleration[:-2]) / (2.0 * ts),
             (acceleration[2:] - 2.0 * acceleration[1:-1] + acceleration[:-2]) / ts**2]
    return np.asarray(sum(p * term for p, term in zip(phi, terms, strict=False)))


class TseecLaw:
    """P loop with the filtered Taylor-series correction (3)."""

    def __init__(self, kp: float, phi: np.ndarray, taps: np.ndarray, *, gain: float,
                 ts: float, blend: CommandBlend) -> None:
        """Create the law.

        Args:
            kp: P gain, V/mm.
            phi: phi_1..phi_n of eq. (2), s^i.
            taps: Zero-phase FIR taps h_-M..h_M.
            gain: Compensation gain g.
            ts: Sample time, s.
            blend: Bumpless command blend.
        """
        self.kp = kp
        self.phi = phi
        self.taps = taps
        self.gain = gain
        self.ts = ts
        self.half = len(taps) // 2
        # v, a at k-M-1 .. k-1 (oldest first); None until the first sample.
        self._past: np.ndarray | None = None
        self._blend = blend

    def update(self, sample: AxisSample) -> float:
        """Return Kp (r(k) + g delta_f(k) - y(k)), V."""
        sample = self._blend.shifted(sample)
        ahead = self.half + 2
        now = np.vstack((sample.velocity[:ahead], sample.acceleration[:ahead]))
        if self._past is None:
            jerk = starting_jerk(now[1], self.ts)
            self._past = self._extrapolate(float(now[0, 0]), float(now[1, 0]), jerk)
        window = np.hstack((self._past, now))
        delta = corrections(self.phi, window[0], window[1], self.ts)
        self._past = window[:, 1 : self.half + 2]
        correction = self.gain * float(np.dot(self.taps, delta[: len(self.taps)]))
        return self._blend.apply(self.kp * (sample.error + correction), sample)

    @property
    def steady_lag(self) -> float:
        """How far the steady path lags the reference, s (the blend's)."""
        return self._blend.steady_lag

    def handover(self, previous: Handover) -> None:
        """Restart the filter from the current reference and hand over the command."""
        self._past = None
        self._blend.arm(previous)

    def _extrapolate(self, velocity: float, acceleration: float, jerk: float) -> np.ndarray:
        """Return v, a at k-M-1 .. k-1 from v(k), a(k) and the jerk (constant jerk)."""
        t = np.arange(self.half + 1, 0, -1) * self.ts
        return np.vstack((velocity - acceleration * t + 0.5 * jerk * t**2,
                          acceleration - jerk * t))


def required_preview(context: LawContext) -> int:
    """Return M + 1, the future samples TSEEC needs (M filter taps, 1 for the differences)."""
    return len(gaussian_taps(context.settings.tseec.filter_cutoff, context.ts)) // 2 + 1


def check_tseec(context: LawContext) -> str | None:
    """Reject an unstable kp, a missing model or too short a preview for the filter."""
    problem = check_kp(context.model, context.settings.kp, axis=context.axis)
    if problem is not None or context.model is None:
        return problem or f"axis {context.axis}: tseec needs an axis model"
    need = required_preview(context)
    if context.preview < need:
        return (f"axis {context.axis}: tseec with filter_cutoff="
                f"{context.settings.tseec.filter_cutoff:g} Hz needs a preview of {need} "
                f"samples, the node has {context.preview}; raise the cutoff or the preview")
    return None


def _build(context: LawContext) -> TseecLaw:
    if context.model is None:
        raise ControllerError(f"axis {context.axis}: tseec needs an axis model")
    settings = context.settings
    phi = inverse_coefficients(context.model, settings.kp, settings.tseec.order)[1:]
    taps = gaussian_taps(settings.tseec.filter_cutoff, context.ts)
    return TseecLaw(settings.kp, phi, taps, gain=settings.tseec.gain, ts=context.ts,
                    blend=CommandBlend.of(context, lag=0.0))


def _default_preview() -> int:
    """Preview of the default parameters at Ts = 1 ms."""
    return len(gaussian_taps(DEFAULT_CUTOFF, 1e-3)) // 2 + 1


SPEC = LawSpec(
    name="tseec",
    summary="P loop with Taylor series expansion error compensation (thesis ch. 6)",
    params=law_specs("kp", "tseec", "handover"),
    build=_build,
    feedback=proportional_feedback,
    needs_model=True,
    validate=check_tseec,
    min_preview=_default_preview(),
)
