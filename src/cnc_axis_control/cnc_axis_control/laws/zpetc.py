"""Zero-phase-error tracking control around the P loop (Tomizuka, ASME JDSMC 109, 1987, 65-68).

The P loop of the axis (u = Kp (r_c - y)) is, with Acl = A + q^-d Kp B (thesis §6.4.1),

    y(k) = q^-d Kp B(q^-1) / Acl(q^-1) r_c(k).                                      (1)

B is split into the zeros that may be cancelled, B^a (|z| < ``zpetc.zero_radius``; b0 goes
with B^a), and the rest B^u = prod (1 - z_j q^-1) (unstable, or so close to the unit circle
that cancelling them would ring). The feedforward prefilter from the reference to r_c is

    r_c(k) = Acl(q^-1) B^u*(q^-1) / (Kp B^a(q^-1) B^u(1)^2) r(k + d + s),           (2)

with s = deg B^u and B^u*(q^-1) = q^-s B^u(q) the coefficient-reversed polynomial. Then

    y(k) / r(k) = B^u(q^-1) B^u(q) / B^u(1)^2,                                        (3)

which is real on the unit circle (zero phase error at every frequency) and has unit DC gain;
with every zero cancelled (s = 0, the case of Table A.2, whose zeros lie at |z| <= 0.68) it is
the perfect tracking controller y = r. The prefilter needs d + s future references
(``min_preview``) and keeps its own past r and r_c. Implemented as

    w(k) = sum_j p_j r(k + d + s - j),    p = Acl * B^u* / B^u(1)^2,
    r_c(k) = (w(k) / Kp - sum_{i>=1} ba_i r_c(k - i)) / ba_0,
    u(k) = Kp (r_c(k) - y(k)).

At a switch (and at start) the past r is extrapolated from r, v, a and the jerk j (from the
preview, slope-limited) and the past r_c from the Taylor series of (2)
(r_c = z0 r + z1 v + z2 a + z3 j, exact on ramps and parabolas), so the recursion starts in
its steady state; the handover onto this law's path is bounded in rate
(:class:`cnc_axis_control.laws.handover.CommandBlend`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.gains import check_kp
from cnc_axis_control.laws.base import AxisSample, Handover, LawContext, LawSpec
from cnc_axis_control.laws.handover import CommandBlend
from cnc_axis_control.laws.p import proportional_feedback
from cnc_axis_control.laws.parameters import LAW_SPECS, law_specs
from cnc_axis_control.laws.preview import ReferenceHistory, starting_jerk
from cnc_axis_control.laws.series import (
    closed_loop,
    series_of,
    series_quotient,
    to_time_units,
    trimmed,
)
from cnc_common.table_a2 import TABLE_A2_DELAY

if TYPE_CHECKING:
    from cnc_axis_control.model import AxisModel

__all__ = ["SPEC", "ZERO_RADIUS", "ZpetcDesign", "ZpetcLaw", "check_zpetc", "design_zpetc"]

ZERO_RADIUS = LAW_SPECS["zpetc.zero_radius"]
"""``zpetc.zero_radius``, declared in :class:`~cnc_axis_control.laws.parameters.ZpetcSettings`."""


@dataclass(frozen=True)
class ZpetcDesign:
    """The prefilter (2): numerator taps, the cancelled part of B and the preview it needs.

    Attributes:
        kp: P gain, V/mm.
        numerator: p_j of w(k) = sum_j p_j r(k + lead - j).
        cancelled: B^a coefficients (q^0, q^-1, ...), mm/V.
        uncancelled: B^u coefficients, monic.
        lead: d + s, future samples needed.
        taylor: z0..z3 of the prefilter's Taylor series (s^i) for the initial state.
    """

    kp: float
    numerator: np.ndarray
    cancelled: np.ndarray
    uncancelled: np.ndarray
    lead: int
    taylor: np.ndarray


def _split_zeros(b: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (B^a, B^u) of B = B^a B^u; B^u is monic in q^-1 and holds |z| >= radius."""
    zeros = np.roots(b) if len(b) > 1 else np.zeros(0)
    keep = np.abs(zeros) >= radius
    uncancelled = np.real(np.poly(zeros[keep])) if keep.any() else np.ones(1)
    cancelled = b[0] * (np.real(np.poly(zeros[~keep])) if (~keep).any() else np.ones(1))
    return np.asarray(cancelled), np.asarray(uncancelled)


def design_zpetc(model: AxisModel, kp: float, zero_radius: float) -> ZpetcDesign:
    """Return the ZPETC prefilter of eq. (2) for ``model`` under P gain ``kp`` (V/mm).

    Raises:
        ControllerError: B has a leading zero coefficient (an unmodelled extra delay).
    """
    b = trimmed(model.b)
    if abs(b[0]) < 1e-12 * float(np.max(np.abs(b))):
        raise ControllerError(f"ZPETC needs b0 != 0, got B={list(model.b)}; move the leading "
                              "zero into model.delay")
    cancelled, uncancelled = _split_zeros(b, zero_radius)
    _, den = closed_loop(model, kp)
    dc = float(np.sum(uncancelled))
    numerator = np.convolve(den, uncancelled[::-1]) / dc**2
    lead = model.delay + len(uncancelled) - 1
    taylor = series_quotient(series_of(numerator, 3, shift=lead),
                             kp * series_of(cancelled, 3))
    return ZpetcDesign(kp, numerator, cancelled, uncancelled, lead,
                       to_time_units(taylor, model.ts))


class ZpetcLaw:
    """P loop with the ZPETC reference prefilter (2)."""

    def __init__(self, design: ZpetcDesign, ts: float, blend: CommandBlend) -> None:
        """Create the law from its design at sample time ``ts`` (s)."""
        self.design = design
        self.ts = ts
        past = max(len(design.numerator) - 1 - design.lead, 0)
        self._reference = ReferenceHistory(past, ts)
        self._compensated = ReferenceHistory(len(design.cancelled) - 1, ts)
        self._blend = blend

    def update(self, sample: AxisSample) -> float:
        """Return Kp (r_c(k) - y(k)), V."""
        sample = self._blend.shifted(sample)
        d = self.design
        if not self._reference.ready:
            self._start(sample)
        future = np.asarray(sample.position[: d.lead + 1], dtype=float)[::-1]
        window = np.concatenate((future, self._reference.values))[: len(d.numerator)]
        w = float(np.dot(d.numerator, window))
        past = float(np.dot(d.cancelled[1:], self._compensated.values))
        compensated = (w / d.kp - past) / d.cancelled[0]
        self._reference.push(float(sample.position[0]))
        self._compensated.push(compensated)
        return self._blend.apply(d.kp * (compensated - sample.measured), sample)

    @property
    def steady_lag(self) -> float:
        """How far the steady path lags the reference, s (the blend's)."""
        return self._blend.steady_lag

    def handover(self, previous: Handover) -> None:
        """Restart the prefilter in steady state and hand over the command."""
        self._reference.ready = False
        self._blend.arm(previous)

    def _start(self, sample: AxisSample) -> None:
        """Extrapolate the past r and r_c from the current r, v, a and the jerk j."""
        r, v, a = (float(x[0]) for x in (sample.position, sample.velocity, sample.acceleration))
        j = starting_jerk(sample.acceleration, self.ts)
        self._reference.fill(r, v, a, j)
        z0, z1, z2, z3 = self.design.taylor
        n = self._compensated.length
        t = np.arange(1, n + 1) * self.ts
        self._compensated.values = (z0 * (r - v * t + 0.5 * a * t**2 - j * t**3 / 6.0)
                                    + z1 * (v - a * t + 0.5 * j * t**2) + z2 * (a - j * t)
                                    + z3 * j)
        self._compensated.ready = True


def required_preview(context: LawContext) -> int:
    """Return d + s, the future samples ZPETC needs for the context's model."""
    if context.model is None:
        return TABLE_A2_DELAY
    design = design_zpetc(context.model, context.settings.kp, context.settings.zpetc.zero_radius)
    return design.lead


def check_zpetc(context: LawContext) -> str | None:
    """Reject an unstable kp, a missing model, a bad B or too short a preview."""
    problem = check_kp(context.model, context.settings.kp, axis=context.axis)
    if problem is not None or context.model is None:
        return problem or f"axis {context.axis}: zpetc needs an axis model"
    try:
        lead = required_preview(context)
    except ControllerError as error:
        return f"axis {context.axis}: {error}"
    if context.preview < lead:
        return (f"axis {context.axis}: zpetc needs a preview of d + s = {lead} samples for "
                f"this model, the node has {context.preview}")
    return None


def _build(context: LawContext) -> ZpetcLaw:
    if context.model is None:
        raise ControllerError(f"axis {context.axis}: zpetc needs an axis model")
    design = design_zpetc(context.model, context.settings.kp, context.settings.zpetc.zero_radius)
    return ZpetcLaw(design, context.ts, CommandBlend.of(context, lag=0.0))


SPEC = LawSpec(
    name="zpetc",
    summary="P loop with Tomizuka's zero-phase-error tracking prefilter (thesis §6.4)",
    params=law_specs("kp", "zpetc", "handover"),
    build=_build,
    feedback=proportional_feedback,
    needs_model=True,
    validate=check_zpetc,
    min_preview=TABLE_A2_DELAY,
)
