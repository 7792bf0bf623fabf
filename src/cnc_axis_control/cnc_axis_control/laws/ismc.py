"""Integral sliding mode control designed from an RST controller (Xi 2008, ch. 7).

Model (open loop, Appendix A): A(q^-1) y(k) = q^-d B(q^-1) u(k) + w(k), w the lumped
disturbance (friction, load, model error). Step by step (§7.3-7.6):

1. RST controller (§7.3): S(q^-1) u(k) = T(q^-1) r(k) - R(q^-1) y(k); P control is
   R = T = Kp, S = 1, with closed-loop polynomial A S + q^-d B R.

2. Sliding surface (§7.4-7.5): on the tracking error e = r - y,

       s(k) = C(q^-1) e(k),   C = 1 - lambda q^-1,   lambda = exp(-w_s Ts),           (1)

   so that on s = 0 the error decays as e(k) = lambda e(k-1) with the surface bandwidth
   w_s (``ismc.bandwidth``). Faster surfaces track better but feed more encoder noise into u.

3. Equivalent control (§7.4.1): the d-step predictor from the Diophantine identity

       C = A F + q^-d G,   F monic of degree d - 1,                                     (2)

   gives C y(k+d) = F B u(k) + G y(k) + F w(k+d). Setting s(k+d) = 0 with w = 0:

       F B u_eq(k) = C r(k+d) - G y(k),                                                  (3)

   an RST controller with S = F B, R = G, T = q^d C (§7.4.2): its closed-loop polynomial is
   A F B + q^-d B G = B C, so it cancels the (stable) zeros of B and places the tracking
   poles at the root of C, and y = r exactly for the nominal model (it uses r(k+d), the
   preview). Implemented with the past *applied* commands:
   b0 u_eq(k) = C r(k+d) - G y(k) - sum_{i>=1} (F B)_i u(k-i).

4. With u = u_eq + v the sliding variable obeys s(k+d) = -b0 v(k) - F w(k+d): the
   disturbance shows up directly in s, d samples after it acts. Integral sliding mode
   (§7.6; Utkin & Shi, "Integral sliding mode in systems operating under uncertainty
   conditions", CDC 1996): the integral sliding variable is the part of s that the nominal
   closed loop does not explain, sigma(k) = s(k) + b0 v(k-d) = -F w(k); it is zero from the
   first sample on for the nominal model (no reaching phase). Its discrete equivalent control
   is an integral of the delay-compensated sliding variable (Smith predictor: s corrected for
   the corrections already sent but not yet seen),

       s^(k) = s(k) - b0 (v(k-1) - v(k-d)),     I(k) = I(k-1) + s^(k),
       v(k) = (ki / b0) I(k) + rho sat(s(k) / phi),                                       (4)

   plus the bounded switching term rho sat(.) with boundary layer phi against chattering.
   For the nominal model and rho = 0 this gives b0 v = ki / (1 - (1 - ki) q^-1) sigma and

       s = (1 - q^-d ki / (1 - (1 - ki) q^-1)) sigma,                                      (5)

   which removes any constant disturbance (friction, a command offset the drive's velocity PI
   would otherwise integrate) with the single pole 1 - ki after the dead time d. Choice of
   ki (§7.6.2): with a plant gain gamma times the model's, the s-loop polynomial is
   z^d - (1 - ki) z^(d-1) + ki (gamma - 1); ki = 0.5 keeps it stable up to gamma = 2 for any
   d <= 3 (ki = 1 is deadbeat and marginal there) while halving the disturbance estimation
   error every sample.

   Defaults: w_s = 200 rad/s, twice the matched P loop gain K = 100/s and well below the
   drive's velocity loop (950 rad/s for X); rho = 50 mV, above the drive's static
   breakaway command (30 mV on the default physical drive, cf. ``stiction.u_max``), with a
   boundary layer phi of 5 encoder steps (5 um), so quantization noise stays in its linear
   part.

5. Bounded output and anti-windup: u = clip(u_eq + v, -u_lim, u_lim); while the output is
   clipped the integral is not updated in the direction that deepens the saturation
   (conditional integration), and the predictor uses the correction actually applied.

6. Real time (the axis node's ``mode`` is ``realtime``; see
   :mod:`cnc_axis_control.laws.robustness`). There some samples reach the machine one period
   late, so the law also runs against the axis with delay d + 1. The design above does not
   survive that: its equivalent control is a d-step predictor that also moves the drive's own
   fast poles (the roots of A1, |z| = 0.50 and 0.34 on Table A.2) to zero, a high gain near
   Nyquist, and with one sample more delay the loop has poles at |z| = 1.13 (X) and 1.04 (Y):
   a 10 mm circle at 1000 mm/min then leaves the path by 346 um instead of 0.002 um. Lowering
   w_s and ki does not cure it (at w_s = 10 rad/s and any ki from 0.02 to 0.5 a pole pair of
   the X axis keeps a damping ratio of at most 0.08 at d + 1). In real time the surface keeps
   the drive's poles instead,

       C = A1(q^-1) (1 - lambda q^-1),                                                    (6)

   so that (2) gives F = 1 + (1 - lambda)(q^-1 + ... + q^-(d-1)) and G = (1 - lambda) A1: the
   equivalent control (3) closes only the integrator, through a Smith predictor, with the loop
   gain (1 - lambda) q^-d / ((1 - q^-1) F) whatever the drive's dynamics; the nominal loop is
   still B C, y = r. With it the integral coefficient is ``ismc.realtime_ki`` (0.1) and the
   boundary layer ``ismc.realtime_boundary_layer`` (12.5 um, slope rho/phi = 4 V/mm), which
   keep every closed-loop pole at d and d + 1 within the margin of the robustness check; C r(k+d)
   then reaches back deg C - d samples before k, kept from the reference.

7. The linear feedback the robustness check uses (:func:`feedback_of`): inside the boundary
   layer and unsaturated, S_tot u = -R_tot y with S_tot = D_v F B, R_tot = D_v G + b0 N_v C,
   D_v = 1 - (1 - ki) q^-1 - ki q^-d, N_v = rho/phi (1 - q^-1) + ki/b0.                     (7)

Bumpless handover (sliding starts at the switch, without a reaching phase). At a switch the
law starts in its own steady state on the reference: y = r for the nominal model, so past
outputs are the reference extrapolated from r, r', r'' and the jerk j (the error and the
sliding variable are zero), and past commands are the steady command psi_1 r' + psi_2 r'' +
psi_3 j of the axis (:func:`cnc_axis_control.laws.series.plant_inverse_coefficients`). The
law runs on the measurement minus the deviation p = y - r from its path, and the handover
(:class:`~cnc_axis_control.laws.handover.HandoverPlan`) adds w = u_prev - u(k0), so the first
command equals the previous law's last one. While the plan's model still depends on the
previous law's (unknown) commands, d + deg B samples, p is the measured y - r and w is held;
then the model continues p, and w takes the axis onto y = r no faster than the steady command
changes. A gain change (``retune``), and a switch with ``handover.blend_time`` = 0, continue
from the previous law's last state instead: past commands are its last command, past outputs
and errors its last measured values, and the integral state is set so that the first command
equals the previous one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.laws.base import AxisSample, Handover, LawContext, LawSpec
from cnc_axis_control.laws.handover import HandoverPlan, PathShift
from cnc_axis_control.laws.parameters import LAW_SPECS, law_specs
from cnc_axis_control.laws.preview import ReferenceHistory, starting_jerk
from cnc_axis_control.laws.robustness import Feedback
from cnc_axis_control.laws.series import trimmed
from cnc_common.table_a2 import TABLE_A2_DELAY

if TYPE_CHECKING:
    from cnc_axis_control.model import AxisModel

__all__ = [
    "BANDWIDTH",
    "BOUNDARY_LAYER",
    "KI",
    "SPEC",
    "SWITCHING_GAIN",
    "U_LIMIT",
    "IsmcDesign",
    "IsmcLaw",
    "check_ismc",
    "design_ismc",
    "diophantine",
    "feedback_of",
    "ismc_feedback",
    "surface_polynomial",
]

# The parameters, declared in :class:`~cnc_axis_control.laws.parameters.IsmcSettings`.
BANDWIDTH = LAW_SPECS["ismc.bandwidth"]
KI = LAW_SPECS["ismc.ki"]
SWITCHING_GAIN = LAW_SPECS["ismc.switching_gain"]
BOUNDARY_LAYER = LAW_SPECS["ismc.boundary_layer"]
U_LIMIT = LAW_SPECS["ismc.u_limit"]
REALTIME_KI = LAW_SPECS["ismc.realtime_ki"]
REALTIME_BOUNDARY_LAYER = LAW_SPECS["ismc.realtime_boundary_layer"]


def diophantine(c: np.ndarray, a: np.ndarray, delay: int) -> tuple[np.ndarray, np.ndarray]:
    """Solve C = A F + q^-d G for monic F of degree d-1 and G, eq. (2).

    Args:
        c: Monic C coefficients of q^0, q^-1, ...
        a: Monic A coefficients.
        delay: d >= 1.

    Returns:
        (F, G) coefficients of q^0, q^-1, ...
    """
    n = max(len(c), len(a) + delay - 1)
    c_pad = np.zeros(n)
    c_pad[: len(c)] = c
    f = np.zeros(delay)
    rest = c_pad.copy()
    for i in range(delay):
        f[i] = rest[i]
        rest[i : i + len(a)] -= f[i] * a
    g = rest[delay:]
    return f, trimmed(g) if np.any(g) else np.zeros(1)


@dataclass(frozen=True)
class IsmcDesign:
    """Polynomials of eq. (1)-(4).

    Attributes:
        c: C = 1 - lambda q^-1.
        f: F of (2).
        g: G = R of (2), V/mm scaled by b0.
        s: S = F B, mm/V.
        delay: d, samples.
        ts: Sample time, s.
        ki: Integral coefficient.
        rho: Switching amplitude, V.
        phi: Boundary layer, mm.
        u_limit: Output limit, V.
    """

    c: np.ndarray
    f: np.ndarray
    g: np.ndarray
    s: np.ndarray
    delay: int
    ts: float
    ki: float
    rho: float
    phi: float
    u_limit: float

    @property
    def b0(self) -> float:
        """Leading coefficient of B (= of S), mm/V."""
        return float(self.s[0])


def surface_polynomial(model: AxisModel, bandwidth: float, *, realtime: bool = False
                       ) -> np.ndarray:
    """Return C of eq. (1), or in real time C = A1 (1 - lambda q^-1) of eq. (6).

    Raises:
        ModelError: ``realtime`` and the model has no integrator (no A1).
    """
    c = np.array([1.0, -math.exp(-bandwidth * model.ts)])
    return np.convolve(model.a1, c) if realtime else c


def design_ismc(model: AxisModel, *, bandwidth: float, ki: float, rho: float, phi: float,
                u_limit: float, realtime: bool = False) -> IsmcDesign:
    """Return the ISMC design of eqs. (1)-(4) for ``model`` (eq. (6) with ``realtime``)."""
    c = surface_polynomial(model, bandwidth, realtime=realtime)
    f, g = diophantine(c, np.asarray(model.a, dtype=float), model.delay)
    s = np.convolve(f, trimmed(model.b))
    return IsmcDesign(c, f, g, s, model.delay, model.ts, ki, rho, phi, u_limit)


class IsmcLaw:
    """Integral sliding mode control, eqs. (3)-(4), with output limit and anti-windup."""

    def __init__(self, design: IsmcDesign, *, plan: HandoverPlan | None = None,
                 path: PathShift | None = None) -> None:
        """Create the law from its design, at rest.

        Args:
            design: The ISMC design.
            plan: The handover after a switch; None continues from the previous law's last
                state instead (see the module docstring).
            path: The reference's shift in time after a switch from a law with a lag
                (:class:`~cnc_axis_control.laws.handover.PathShift`), or None.
        """
        self.design = design
        self._path = path
        self.integral = 0.0
        self._plan = plan
        self._continue: float | None = None  # command to continue from (integral init)
        self._anchor: list[float] | None = None  # measured p(k), p(k-1), ... of a handover
        self._offset = 0.0  # w held while the handover's model fills, V
        self._u = np.zeros(len(design.s) - 1)  # u(k-1), u(k-2), ...
        self._y = np.zeros(len(design.g) - 1)  # y(k-1), ...
        self._e = np.zeros(len(design.c) - 1)  # e(k-1), ...
        self._v = np.zeros(design.delay)  # v(k-1), ..., v(k-d)
        # r(k-1), ... that C r(k+d) needs beyond the preview r(k..k+d) (real-time surface).
        self._r = ReferenceHistory(max(len(design.c) - 1 - design.delay, 0), design.ts)
        self._previous: Handover | None = None
        self._started = False

    def update(self, sample: AxisSample) -> float:
        """Return u(k) = clip(u_eq + (ki/b0) I + rho sat(s/phi)), V, plus the handover's w."""
        if self._path is not None:
            sample = self._path.shifted(sample)
        previous, plan = self._previous, self._plan
        if not self._started:
            self._start(sample)
            if plan is not None and previous is not None and previous.k >= 0 \
                    and not previous.retune:
                self._anchor = []
                self._offset = previous.last_command
        if plan is None:
            return self._sliding(sample)
        if self._anchor is not None:
            return self._anchored(sample, plan)
        if not plan.active:
            return self._sliding(sample)
        shifted = sample._replace(measured=sample.measured - plan.deviation())
        return self._limit(plan.command(self._sliding(shifted), sample))

    steady_lag = 0.0  # s: the sliding surface holds e = 0 on the path, no lag

    def handover(self, previous: Handover) -> None:
        """Start from the previous law's state so the first command equals its last one."""
        self._started = False
        self._previous = previous
        if self._path is not None and not previous.retune and previous.k >= 0:
            self._path.arm(self.steady_lag, previous.lag)

    def _anchored(self, sample: AxisSample, plan: HandoverPlan) -> float:
        """Run on y - p with the measured p = y - r while the model's memory fills.

        Until the plan's model no longer needs the previous law's (unknown) commands, the
        deviation from this law's path y = r is measured and the handover's w is held at
        u_prev - u(k0), so the first command equals the previous one and the next ones change
        like this law's own.
        """
        assert self._anchor is not None
        reference = float(sample.position[0])
        raw = self._sliding(sample._replace(measured=reference))
        if not self._anchor:
            self._offset -= raw
        self._anchor.insert(0, sample.measured - reference)
        if len(self._anchor) >= plan.memory:
            plan.begin(deviations=self._anchor, commands=[self._offset], steady=raw,
                       elapsed=len(self._anchor))
            self._anchor = None
        return self._limit(raw + self._offset)

    def _limit(self, command: float) -> float:
        """Return ``command`` clipped to the output limit."""
        return max(-self.design.u_limit, min(self.design.u_limit, command))

    def _sliding(self, sample: AxisSample) -> float:
        """Return the ISMC command of eqs. (3)-(4) for ``sample`` and advance the states."""
        d = self.design
        s = sample.error + float(np.dot(d.c[1:], self._e))
        u_eq = self._equivalent(sample)
        u_sw = d.rho * max(-1.0, min(1.0, s / d.phi))
        predicted = s - d.b0 * (self._v[0] - self._v[-1])
        if self._continue is not None:
            self._bumpless(self._continue - u_eq - u_sw, predicted)
        command = self._limited(u_eq + u_sw, predicted)
        self._push(command, command - u_eq, sample)
        return command

    def _equivalent(self, sample: AxisSample) -> float:
        """Return u_eq(k) of eq. (3) aiming at s(k+d) = 0, V."""
        d = self.design
        if self._r.length == 0:
            future = np.asarray(sample.position[d.delay - len(d.c) + 1 : d.delay + 1])[::-1]
        else:
            ahead = np.asarray(sample.position[: d.delay + 1])[::-1]
            future = np.concatenate((ahead, self._r.values))
        cr = float(np.dot(d.c, future))
        gy = float(d.g[0]) * sample.measured + float(np.dot(d.g[1:], self._y))
        return (cr - gy - float(np.dot(d.s[1:], self._u))) / d.b0

    def _bumpless(self, correction: float, predicted: float) -> None:
        """Set I (and the past corrections) so that the first command is ``correction`` + u_eq."""
        d = self.design
        self._v[:] = correction
        self.integral = (d.b0 * correction / d.ki - predicted) if d.ki > 0.0 else 0.0
        self._continue = None

    def _limited(self, base: float, predicted: float) -> float:
        """Add the integral term with conditional integration and clip to the limit."""
        d = self.design
        candidate = self.integral + predicted
        raw = base + d.ki * candidate / d.b0
        command = max(-d.u_limit, min(d.u_limit, raw))
        if command == raw or predicted * (raw - command) < 0.0:
            self.integral = candidate
        return command

    def _push(self, command: float, correction: float, sample: AxisSample) -> None:
        """Shift the histories after sample k."""
        self._u = _shifted(self._u, command)
        self._y = _shifted(self._y, sample.measured)
        self._e = _shifted(self._e, sample.error)
        self._v = _shifted(self._v, correction)
        self._r.push(float(sample.position[0]))

    def _start(self, sample: AxisSample) -> None:
        """Initialise the histories: at rest, in steady state for a handover, or continuing."""
        previous, plan = self._previous, self._plan
        self._started = True
        self._previous = None
        self._v[:] = 0.0
        self.integral = 0.0
        if self._r.length:
            r, v, a = (float(x[0]) for x in (sample.position, sample.velocity,
                                             sample.acceleration))
            self._r.fill(r, v, a, starting_jerk(sample.acceleration, self.design.ts))
        if previous is None or previous.k < 0:
            self._u[:] = 0.0
            self._y[:] = sample.measured
            self._e[:] = sample.error
        elif plan is not None and not previous.retune:
            self._steady_start(sample, plan)
        else:
            y = sample.measured
            self._u[:] = previous.last_command
            self._y = np.asarray(y - np.arange(1, len(self._y) + 1) * (y - previous.last_measured),
                                 dtype=float)
            self._e[:] = previous.last_error
            self._continue = previous.last_command

    def _steady_start(self, sample: AxisSample, plan: HandoverPlan) -> None:
        """Set the histories of the steady state y = r, extrapolated from r, r', r'' and j."""
        r, v, a = (float(x[0]) for x in (sample.position, sample.velocity, sample.acceleration))
        jerk = starting_jerk(sample.acceleration, self.design.ts)
        t = np.arange(1, max(len(self._u), len(self._y), 1) + 1) * self.design.ts
        past_r = r - v * t + a * t**2 / 2.0 - jerk * t**3 / 6.0
        past_v, past_a = v - a * t + jerk * t**2 / 2.0, a - jerk * t
        self._y = past_r[: len(self._y)].copy()
        self._e[:] = 0.0
        self._u = np.array([plan.steady_command(pv, pa, jerk)
                            for pv, pa in zip(past_v, past_a, strict=True)])[: len(self._u)]


def _shifted(past: np.ndarray, value: float) -> np.ndarray:
    """Return ``past`` with ``value`` prepended and the oldest entry dropped."""
    if past.size == 0:
        return past
    return np.concatenate(([value], past[:-1]))


def check_ismc(context: LawContext) -> str | None:
    """Reject a missing model, zeros of B outside the unit circle or too short a preview.

    In real time the surface (6) needs an integrating model (A = A1 (1 - q^-1)).
    """
    model = context.model
    if model is None:
        return f"axis {context.axis}: ismc needs an axis model"
    b = trimmed(model.b)
    zeros = np.roots(b) if len(b) > 1 else np.zeros(0)
    if np.any(np.abs(zeros) >= 1.0) or b[0] == 0.0:
        return (f"axis {context.axis}: ismc cancels the zeros of B, which must lie inside the "
                f"unit circle with b0 != 0; got zeros {np.round(zeros, 4).tolist()}")
    if context.preview < model.delay:
        return (f"axis {context.axis}: ismc needs a preview of d = {model.delay} samples, "
                f"the node has {context.preview}")
    if context.realtime and not model.has_integrator:
        return (f"axis {context.axis}: ismc in real time keeps the drive's poles A1 in its "
                f"sliding surface and needs an integrating axis model, A(1) = 0; got "
                f"A(1) = {float(np.sum(model.a)):.6g}")
    return None


def _design(context: LawContext) -> IsmcDesign:
    """Return the design of ``context``: eq. (1)-(4), or in real time eq. (6)."""
    if context.model is None:
        raise ControllerError(f"axis {context.axis}: ismc needs an axis model")
    settings = context.settings.ismc
    realtime = context.realtime
    return design_ismc(
        context.model,
        bandwidth=settings.bandwidth,
        ki=settings.realtime_ki if realtime else settings.ki,
        rho=settings.switching_gain,
        phi=settings.realtime_boundary_layer if realtime else settings.boundary_layer,
        u_limit=settings.u_limit,
        realtime=realtime,
    )


def feedback_of(design: IsmcDesign) -> Feedback:
    """Return the linear feedback S u = -R y of ``design`` inside the boundary layer, eq. (7).

    With r = 0, s = -C y; u = u_eq + v and eq. (3) give S u = -G y + b0 v, and eq. (4) with
    sat(s/phi) = s/phi gives D_v v = N_v s with
    D_v = 1 - (1 - ki) q^-1 - ki q^-d and N_v = rho/phi (1 - q^-1) + ki/b0 (for ki = 0:
    D_v = 1, N_v = rho/phi). Hence S_tot = D_v S and R_tot = D_v G + b0 N_v C.
    """
    gain = design.rho / design.phi
    if design.ki > 0.0:
        d_v = np.zeros(design.delay + 1)
        d_v[0] = 1.0
        d_v[1] -= 1.0 - design.ki
        d_v[design.delay] -= design.ki
        n_v = np.array([gain + design.ki / design.b0, -gain])
    else:
        d_v, n_v = np.ones(1), np.array([gain])
    r1 = np.convolve(d_v, design.g)
    r2 = design.b0 * np.convolve(n_v, design.c)
    r = np.zeros(max(len(r1), len(r2)))
    r[: len(r1)] += r1
    r[: len(r2)] += r2
    return Feedback.of(r, np.convolve(d_v, design.s))


def ismc_feedback(context: LawContext) -> Feedback:
    """Return the linear feedback of the ISMC of ``context`` (eq. (7))."""
    return feedback_of(_design(context))


def _build(context: LawContext) -> IsmcLaw:
    design = _design(context)
    assert context.model is not None  # _design refused a context without one
    blend_time = context.settings.handover.blend_time
    plan = (HandoverPlan(context.model, floor=context.settings.handover.rate_floor,
                         max_time=blend_time) if blend_time > 0.0 else None)
    path = PathShift(context.ts, round(blend_time / context.ts)) if plan is not None else None
    return IsmcLaw(design, plan=plan, path=path)


SPEC = LawSpec(
    name="ismc",
    summary="Integral sliding mode control from an RST design, bounded output (thesis ch. 7)",
    params=law_specs("ismc", "handover"),
    build=_build,
    feedback=ismc_feedback,
    needs_model=True,
    validate=check_ismc,
    min_preview=TABLE_A2_DELAY,
)
