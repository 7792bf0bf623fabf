"""P position control with matched loop gains (Xi 2008, ch. 3-4; Xi, Poo & Hong, IJMTM 2009).

    u(k) = Kp (r(k) - y(k))                                      [V]

With the axis velocity gain Kv the loop gain is K = Kp Kv; matching K on both axes removes the
steady-state contour error of straight lines (see :mod:`cnc_axis_control.gains`). A switch to P
from another law is blended (:class:`~cnc_axis_control.laws.handover.CommandBlend`): a law that
tracked with almost no lag hands over an error near zero, so Kp e alone would drop the command;
the blend moves the axis onto P's lag no faster than the steady command changes. A change of
Kp takes effect at the next sample, unblended.
"""

from __future__ import annotations

from cnc_axis_control.gains import check_kp
from cnc_axis_control.laws.base import AxisSample, Handover, LawContext, LawSpec
from cnc_axis_control.laws.handover import CommandBlend
from cnc_axis_control.laws.parameters import LAW_SPECS, law_specs
from cnc_axis_control.laws.robustness import Feedback

__all__ = ["KP", "SPEC", "ProportionalLaw", "check_p", "proportional_feedback"]

KP = LAW_SPECS["kp"]
"""The shared P gain ``kp`` (V/mm), declared as :attr:`LawSettings.kp
<cnc_axis_control.laws.parameters.LawSettings.kp>`."""


class ProportionalLaw:
    """u = Kp e."""

    def __init__(self, kp: float, blend: CommandBlend | None = None) -> None:
        """Create the law with gain ``kp`` in V/mm; ``blend`` smooths a switch to it."""
        self.kp = kp
        self._blend = blend

    def update(self, sample: AxisSample) -> float:
        """Return Kp (r(k) - y(k)), blended after a switch."""
        if self._blend is None:
            return self.kp * sample.error
        sample = self._blend.shifted(sample)
        return self._blend.apply(self.kp * sample.error, sample)

    @property
    def steady_lag(self) -> float:
        """How far the steady path lags the reference, s (the blend's, 0 without a model)."""
        return 0.0 if self._blend is None else self._blend.steady_lag

    def handover(self, previous: Handover) -> None:
        """Blend from the previous law's last command (a gain change is not blended)."""
        if self._blend is not None:
            self._blend.arm(previous)


def check_p(context: LawContext) -> str | None:
    """Reject a Kp outside the stable range of the axis model (when a model is known)."""
    return check_kp(context.model, context.settings.kp, axis=context.axis)


def proportional_feedback(context: LawContext) -> Feedback:
    """Return the feedback of the P loop, R = Kp, S = 1 (every law of the P family).

    The laws built on P (feedforward, stiction, TSEEC, ZPETC) change only the reference the
    P loop follows, or add a bounded pulse at reversals (stiction), so their feedback from the
    measured position is this one.
    """
    return Feedback.of((context.settings.kp,), (1.0,))


def build_p(context: LawContext) -> ProportionalLaw:
    """Build the P law of ``context``."""
    return ProportionalLaw(context.settings.kp, CommandBlend.of(context))


SPEC = LawSpec(
    name="p",
    summary="P position control; Kp per axis for matched loop gains Kp*Kv",
    params=law_specs("kp", "handover"),
    build=build_p,
    feedback=proportional_feedback,
    validate=check_p,
)
