"""The bumpless handover after a switch: :class:`HandoverPlan` and :class:`CommandBlend`.

Equation numbers continue those of :mod:`cnc_axis_control.laws.series` (eqs. 1-3: the P closed
loop and its Taylor coefficients).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from cnc_axis_control.laws.parameters import law_specs
from cnc_axis_control.laws.preview import limited_jerk, starting_jerk
from cnc_axis_control.laws.series import (
    error_coefficients,
    plant_inverse_coefficients,
    trimmed,
)

if TYPE_CHECKING:
    from cnc_axis_control.laws.base import AxisSample, Handover, LawContext
    from cnc_axis_control.model import AxisModel

__all__ = ["HANDOVER", "CommandBlend", "HandoverPlan", "PathShift", "path_shift_allowance"]

HANDOVER = law_specs("handover")
"""The handover parameters every law declares (``handover.blend_time``, ``.rate_floor``)."""


MEDIAN_SECOND_DIFFERENCE = 0.6745 * math.sqrt(6.0)  # median |Δ²n| / sigma of white noise n
_SETTLED_V = 1e-9  # V: a command deviation this small is no deviation
_SETTLED_MM = 1e-9  # mm: nor is a position deviation this small


class HandoverPlan:
    """The handover after a switch: a planned command deviation with a bounded rate.

    At a switch the axis is on the previous law's steady path (for P the lag v/K behind the
    reference), the new law wants its own. The handover writes the command as the new law's
    steady command u_ss plus a deviation w, and the axis's deviation from the new law's steady
    path, p = y - y_ss, follows from the axis model (A(1) = 0: a constant p is a free motion):

        u(k) = u_ss(k) + w(k),        A(q^-1) p(k) = q^-d B(q^-1) w(k).                (4)

    The new law is run on the measurement minus the model's p, so it stays on its own steady
    path and returns u_ss: the internal-model form of a dynamic transfer that initialises the
    new controller as if it had been running (Graebe & Ahlén, "Dynamic transfer among
    alternative controllers", IEEE Trans. Control Syst. Technol. 4(4), 1996; bumpless
    transfer in Åström & Hägglund, *Advanced PID Control*, 2006, ch. 3). w starts at
    u_prev - u_ss(k0), so the first command equals the previous law's last one, and is
    steered to bring p to 0 under the rate bound

        |u(k) - u(k-1)| = |Δu_ss(k) + Δw(k)| <= B(k).                                   (5)

    B is the per-sample change of the steady command that the contour demands of any law
    that follows it: u_ss = 1/G y_ss ~ y'/Kv, so Δu_ss ~ Ts y''/Kv, and on a circle each axis
    moves harmonically (y'' = -w^2 (y - y_c)), where the envelope of y'' is
    sqrt(y''^2 - y' y''') = R w^2 at every point. From the reference preview r(k..k+P):

        B(k) = max(Ts/Kv max_j sqrt(r''_j^2 + max(0, -r'_j r'''_j)), Ts F),            (6)

    with r''' from slope-limited differences of r'' (:func:`limited_jerk`). On lines
    (r''' = 0) (6) is |r''| Ts/Kv, zero in cruise; there the floor F (``handover.rate_floor``,
    V/s) keeps the handover going. By (5) w may rise by up to B - Δu_ss and fall by up to
    B + Δu_ss in a sample; where the law's own change already exceeds B, w may only stay or
    move against it, so the handover never adds to the law's own change beyond B. w moves
    towards the largest value from which it can still be braked at beta per sample onto the
    remaining area R = -p_inf / (Kv Ts), p_inf the final value of (4) if w stayed 0 from now
    on (exact for the model; the square-root braking curve of time-optimal motion under a rate
    bound, e.g. Kröger, *On-Line Trajectory Generation in Robotic Systems*, 2010):

        w* = sign(R) min(|R|, (-beta + sqrt(beta^2 + 8 beta |R|)) / 2),
        beta = (B - Ts |psi_1 r'' + psi_2 r'''|) / 2.                                   (7)

    Braking is planned with half the slack that the contour leaves in the weaker direction
    (psi_i from :func:`plant_inverse_coefficients`: the plant's steady command is
    psi_1 r' + psi_2 r'' + ..., so encoder noise in the law's own change does not stall the
    plan), and w does not speed up in a phase in which it could not slow down again (near the
    largest steady change of a circle the slack in one direction vanishes for a while). The
    handover ends when w, p and p_inf are below 1e-9 (V, mm). After ``handover.blend_time``
    the bound grows by F Ts every sample so that the rest goes within a few tens of samples;
    after twice that time it is dropped.
    """

    def __init__(self, model: AxisModel, *, floor: float, max_time: float) -> None:
        """Plan handovers of an integrating axis ``model``.

        Args:
            model: Axis model with the integrator (A(1) = 0).
            floor: Lowest rate bound F, V/s.
            max_time: The handover time after which the bound grows, s.
        """
        self.ts = model.ts
        self.kv = model.velocity_gain
        self.floor = floor * model.ts
        self.limit = max(round(max_time / model.ts), 1)
        self.psi = plant_inverse_coefficients(model, 3)
        self._b = trimmed(model.b)
        self._a = np.asarray(model.a[1:], dtype=float)
        self._lag = model.delay - 1  # w(k+1-d) is _w[_lag]
        self._p = np.zeros(len(self._a))  # p(k), p(k-1), ...
        self._w = np.zeros(model.delay + len(self._b) - 1)  # w(k), w(k-1), ...
        self._final_p, self._final_w = _final_value_weights(model, len(self._p), len(self._w))
        self._next: float | None = None
        self._steady = 0.0
        self._elapsed = 0
        self.active = False

    @property
    def elapsed(self) -> int:
        """Samples since the switch (k - k0 + 1) of the last or running handover."""
        return self._elapsed

    @property
    def memory(self) -> int:
        """Samples of w that the model's next prediction and final value depend on."""
        return len(self._w)

    def begin(self, deviations: npt.ArrayLike, commands: npt.ArrayLike, steady: float,
              elapsed: int) -> None:
        """Start from the axis's state at sample k.

        Args:
            deviations: p(k), p(k-1), ... (mm, at least two); missing older values continue
                the last difference (the axis moves on at the same speed).
            commands: w(k), w(k-1), ... (V); missing older values repeat the last one.
            steady: u_ss(k), V.
            elapsed: Samples of this handover already sent (k - k0 + 1).
        """
        self._p = _padded(deviations, len(self._p), slope=True)
        self._w = _padded(commands, len(self._w), slope=False)
        self._steady = steady
        self._elapsed = elapsed
        self._next = None
        self.active = True

    def deviation(self) -> float:
        """Return the model's p at the coming sample (mm), from eq. (4)."""
        if self._next is None:
            ahead = self._w[self._lag : self._lag + len(self._b)]
            self._next = float(np.dot(self._b, ahead) - np.dot(self._a, self._p))
        return self._next

    def command(self, steady: float, sample: AxisSample) -> float:
        """Return u = u_ss + w for the coming sample, given the new law's u_ss there (V)."""
        p = self.deviation()
        bound = self.bound(sample) + self.floor * max(self._elapsed + 1 - self.limit, 0)
        step = steady - self._steady
        up, down = bound - step, bound + step  # how far w may rise and fall by (5)
        last = float(self._w[0])
        self._p = np.concatenate(([p], self._p[:-1]))
        self._w = np.concatenate(([0.0], self._w[:-1]))
        beta = 0.5 * max(bound - abs(self._contour_step(sample)), 0.0)
        target = _braking(-self._final() / (self.kv * self.ts), beta)
        w = min(max(target, last - max(down, 0.0)), last + max(up, 0.0))
        self._w[0] = w
        self._steady, self._next = steady, None
        self._elapsed += 1
        settled = max(abs(p), abs(self._final())) < _SETTLED_MM and abs(w) < _SETTLED_V
        self.active = not settled and self._elapsed < 2 * self.limit
        return steady + w

    def bound(self, sample: AxisSample) -> float:
        """Return B of eq. (6) for the reference preview of ``sample``, V per sample."""
        v = np.asarray(sample.velocity, dtype=float)
        a = np.asarray(sample.acceleration, dtype=float)
        if len(a) < 3:
            envelope = float(np.abs(a).max())
        else:
            jerk = limited_jerk(a, self.ts)
            inner = np.sqrt(a[1:-1] ** 2 + np.maximum(0.0, -v[1:-1] * jerk))
            envelope = max(float(inner.max()), abs(float(a[0])))
        return max(self.ts * envelope / self.kv, self.floor)

    def steady_command(self, velocity: float, acceleration: float, jerk: float) -> float:
        """Return u_ss = psi_1 y' + psi_2 y'' + psi_3 y''' of a smooth path (V)."""
        return float(self.psi[1] * velocity + self.psi[2] * acceleration + self.psi[3] * jerk)

    def _contour_step(self, sample: AxisSample) -> float:
        """Return Ts (psi_1 r'' + psi_2 r'''), the plant's steady command change now (V)."""
        jerk = starting_jerk(sample.acceleration, self.ts)
        return self.ts * float(self.psi[1] * sample.acceleration[0] + self.psi[2] * jerk)

    def _final(self) -> float:
        """Return p_inf, the final value of eq. (4) if w stayed 0 after the newest sample."""
        return float(np.dot(self._final_p, self._p) + np.dot(self._final_w, self._w))


def _time_shifted(values: npt.ArrayLike, delta: float) -> np.ndarray:
    """Return x(j + delta) of a sampled row x to second order (:meth:`CommandBlend.shifted`)."""
    x = np.asarray(values, dtype=float)
    first = np.diff(x)
    second = np.diff(x, 2)
    first = np.append(first, first[-1])
    second = np.append(second, second[-1:].repeat(2))
    return x + delta * (first - 0.5 * second) + 0.5 * delta * delta * second


def path_shift_allowance(lag_change: float, blend_time: float) -> float:
    """Return how much more than its own steady change a shifted law's command changes.

    The shift of eq. (10) runs the reference's time faster or slower by at most
    r = |d delta / dk| = pi |ΔL| / (2 blend_time) (ΔL and blend_time in s). A command that
    follows the path's velocity changes, per sample, with the path's acceleration along the
    shifted time, so by up to (1 + r)^2 times the unshifted change: the allowance is
    (1 + r)^2 - 1 (3.2 % for ΔL = 10 ms over 1 s; 0 for equal lags or without blending).
    """
    if blend_time <= 0.0:
        return 0.0
    rate = math.pi * abs(lag_change) / (2.0 * blend_time)
    return (1.0 + rate) ** 2 - 1.0


def _braking(remaining: float, beta: float) -> float:
    """Return w* of eq. (7) for the remaining area ``remaining`` (V samples)."""
    size = abs(remaining)
    return math.copysign(min(size, 0.5 * (math.sqrt(beta * beta + 8.0 * beta * size) - beta)),
                         remaining)


def _padded(values: npt.ArrayLike, length: int, *, slope: bool) -> np.ndarray:
    """Return the first ``length`` of ``values`` (newest first), continued where they run out.

    The continuation repeats the oldest value, or with ``slope`` extends the oldest difference.
    """
    given = np.atleast_1d(np.asarray(values, dtype=float))
    step = float(given[-1] - given[-2]) if slope and len(given) > 1 else 0.0
    extra = given[-1] + step * np.arange(1, max(length - len(given), 0) + 1)
    return np.concatenate((given, extra))[:length]


def _final_value_weights(model: AxisModel, n_p: int, n_w: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (f_p, f_w) with p_inf = f_p . [p(k), ...] + f_w . [w(k), ...] for w(>k) = 0.

    With A = A1 (1 - q^-1) and eta = p(k) - p(k-1), A1 eta = q^-d B w; summing it over all
    t > k gives A1(1) sum_{t>k} eta(t) = sum_i b_i sum_{m=k+1-d-i}^{k} w(m)
    - sum_{i>=1} a1_i (p(k) - p(k-i)), and p_inf = p(k) + sum_{t>k} eta(t).
    """
    a1 = model.a1
    b = trimmed(model.b)
    f_p = np.zeros(n_p)
    f_p[0] = 1.0
    for i in range(1, len(a1)):
        f_p[0] -= a1[i] / float(np.sum(a1))
        f_p[i] += a1[i] / float(np.sum(a1))
    f_w = np.zeros(n_w)
    for i, bi in enumerate(b):
        f_w[: model.delay + i] += bi / float(np.sum(a1))
    return f_p, f_w


class PathShift:
    """Eq. (10) of :class:`CommandBlend`: the new law's reference window shifted in time.

    Armed at a switch with the two laws' steady lags; then each :meth:`shifted` sample runs the
    shift one sample on, from delta_0 = (L_new - L_prev)/Ts to 0 over ``samples`` samples.
    """

    def __init__(self, ts: float, samples: int) -> None:
        """Shift over ``samples`` samples of ``ts`` s (0: never)."""
        self.ts = ts
        self.samples = samples
        self.start = 0.0  # delta_0, samples
        self.done = 0  # samples shifted

    def arm(self, lag: float, previous_lag: float) -> None:
        """Start a shift from a law of steady lag ``previous_lag`` to one of ``lag`` (s)."""
        self.start = (lag - previous_lag) / self.ts if self.samples else 0.0
        self.done = 0

    @property
    def active(self) -> bool:
        """True while the shift runs."""
        return self.start != 0.0 and self.done <= self.samples

    def shifted(self, sample: AxisSample) -> AxisSample:
        """Return ``sample`` with its reference window shifted by delta(k) of eq. (10).

        Every row of the window x (position, velocity, acceleration) becomes
        x + delta x' + delta^2 x'' / 2 with x' = Δx - Δ²x / 2 and x'' = Δ²x from forward
        differences (the last ones repeated at the window's end).
        """
        if not self.active or len(sample.position) < 3:
            return sample
        delta = self.start * 0.5 * (1.0 + math.cos(math.pi * self.done / self.samples))
        self.done += 1
        return sample._replace(position=_time_shifted(sample.position, delta),
                               velocity=_time_shifted(sample.velocity, delta),
                               acceleration=_time_shifted(sample.acceleration, delta))


class CommandBlend:
    """The handover of a law u = Kp (r_c(k) - y(k)) with a corrected reference r_c (P family).

    For such a law the measurement shift of :class:`HandoverPlan` is an added Kp p, so the
    law computes its raw command as always and the blend returns

        u(k) = raw(k) + Kp p(k) + w(k).                                                  (8)

    The start needs the new law's steady command u_ss(k0), i.e. the velocity of its steady
    path, which depends on the law. The blend reads the law's corrected reference from its raw
    command, r_c = raw/Kp + y (reference-only, so free of measurement noise), over the first
    three samples while it holds the previous command (two zero steps), and takes the steady
    command of the P loop from its error coefficients eps_i (:func:`error_coefficients`):

        u_ss = Kp (1 - Gcl) r_c = Kp (eps_1 r_c' + eps_2 r_c'' + eps_3 r_c''')          (9)

    with central differences of r_c at k0 + 1 (r_c''' ~ r''' from the preview). Then
    p = (u_ss - raw)/Kp at k0 and k0 + 1, and w = u_prev - u_ss there; before the switch the
    previous law's deviation u_prev - u_ss(k0 - 1) is taken as constant (it followed the same
    contour, so its command changed like u_ss). u_prev is the previous law's last command,
    unless its recent commands (:attr:`Handover.recent_commands`) scatter: then it is their
    fitted line's value at k0 - 1 (:meth:`_held_command`). Without an integrating axis model no
    steady state can be predicted: the step u_prev - raw(k0) is then blended out with a
    raised cosine over ``handover.blend_time``. A gain change (``retune``) takes effect at once.

    **Along the path.** Laws differ in how far their steady path lags the reference in time
    (``steady_lag`` L: P's 1/K = eps_1, 10 ms here; TSEEC, ZPETC and ISMC cancel it). Planned per
    axis, the move from one lag to the other leaves each axis on its own braking curve, and the
    two axes together leave the contour (9-15 µm on an R10 circle at 1000 mm/min). Instead the new
    law follows its reference shifted in time,

        r(k) -> r(k + delta(k)),    delta(k) = delta_0 (1 + cos(pi n / N)) / 2,              (10)
        delta_0 = (L_new - L_prev) / Ts,  n = k - k0 = 0..N,  N = handover.blend_time / Ts:

    the law runs on its sample's reference window shifted in time, to second order from the
    window's differences (:meth:`shifted`; the Taylor remainder, delta^3 / 6 times the third
    difference, is below 0.01 µm for delta = 10 samples on that circle), so its own corrections
    (TSEEC's, ZPETC's) shift with it. At k0 the shifted law's steady path is where the previous
    law left the axis; at the end it is its own. delta and L are the same on every axis of a
    machine with matched gains, so the axes move along the path, only in time (0.8-1.3 µm
    instead of 4-15 µm). The shift runs the reference faster or slower by at most
    |d delta/dk| = pi |delta_0| / (2N) = pi |L_new - L_prev| / (2 blend_time) (1.6 % for 10 ms
    over 1 s), so the command may change by up to (1 + that)^2 times the new law's own steady
    change (:func:`path_shift_allowance`).
    """

    def __init__(self, kp: float, ts: float, *, blend_time: float,
                 plan: HandoverPlan | None = None, eps: npt.ArrayLike = (0.0,) * 4,
                 lag: float | None = None) -> None:
        """Create the blend of a law with gain ``kp`` (V/mm) at sample time ``ts`` (s).

        Args:
            kp: The law's P gain, V/mm.
            ts: Sample time, s.
            blend_time: Longest handover (and the raised cosine's length without a plan), s;
                0 switches without blending.
            plan: The handover planner of the axis, or None without an axis model.
            eps: eps_0..eps_3 of the P loop (s^i), for eq. (9).
            lag: The law's steady lag L, s, for eq. (10); None: the P loop's eps_1 (0 without
                a plan).
        """
        self.kp = kp
        self.ts = ts
        self.samples = max(round(blend_time / ts), 0)
        self.plan = plan
        self.eps = np.asarray(eps, dtype=float)
        default_lag = float(self.eps[1]) if plan is not None else 0.0
        self.steady_lag = default_lag if lag is None else lag
        self.path = PathShift(ts, self.samples)
        self._previous = 0.0
        self._seen: list[tuple[float, float, float]] = []  # raw, r_c, r'' of the first samples
        self._offset: float | None = None  # raised cosine: the step, once known
        self._n = 0
        self.active = False

    @classmethod
    def of(cls, context: LawContext, *, lag: float | None = None) -> CommandBlend:
        """Return the blend of the law described by ``context`` (its ``kp`` and axis model).

        ``lag``: the law's steady lag, s (default: the P loop's, eps_1).
        """
        kp = context.settings.kp
        blend_time = context.settings.handover.blend_time
        model = context.model
        if model is None or not model.has_integrator:
            return cls(kp, context.ts, blend_time=blend_time)
        plan = HandoverPlan(model, floor=context.settings.handover.rate_floor,
                            max_time=blend_time)
        return cls(kp, context.ts, blend_time=blend_time, plan=plan,
                   eps=error_coefficients(model, kp, 3), lag=lag)

    def arm(self, previous: Handover) -> None:
        """Start a handover from the previous law's last command (not for a gain change)."""
        if self.samples == 0 or previous.retune or previous.k < 0:
            return
        self._previous = self._held_command(previous.recent_commands or (previous.last_command,))
        if self.plan is not None:
            self.path.arm(self.steady_lag, previous.lag)
        self._seen = []
        self._offset = None
        self._n = 0
        self.active = True

    def apply(self, raw: float, sample: AxisSample) -> float:
        """Return the command for the law's raw command ``raw`` (V) at ``sample``."""
        if not self.active:
            return raw
        if self.plan is None:
            return self._raised_cosine(raw)
        if len(self._seen) < 3:
            self._seen.append((raw, raw / self.kp + sample.measured,
                               float(sample.acceleration[0])))
            if len(self._seen) < 3:
                return self._previous
            self._start()
        command = raw  # the plan done, the path shift goes on alone
        if self.plan.active:
            command = self.plan.command(raw + self.kp * self.plan.deviation(), sample)
        self.active = self.plan.active or self.path.active
        return command

    @property
    def elapsed(self) -> int:
        """Samples of the last or running handover: the plan's, or the path shift's if longer."""
        planned = 0 if self.plan is None else self.plan.elapsed
        return max(planned, self.path.done)

    def shifted(self, sample: AxisSample) -> AxisSample:
        """Return ``sample`` with its reference shifted in time (eq. (10), :class:`PathShift`).

        The law runs on the shifted sample, so its own corrections (TSEEC's, ZPETC's) shift too.
        """
        return self.path.shifted(sample)

    def _start(self) -> None:
        """Start the plan at k0 + 1 from r_c(k0..k0+2) and r''(k0..k0+2), eq. (9)."""
        (raw0, rc0, a0), (raw1, rc1, _), (_, rc2, a2) = self._seen
        eps, ts = self.eps, self.ts
        rate = (rc2 - rc0) / (2.0 * ts)
        curvature = (rc2 - 2.0 * rc1 + rc0) / ts**2
        jerk = (a2 - a0) / (2.0 * ts)
        steady1 = self.kp * (eps[1] * rate + eps[2] * curvature + eps[3] * jerk)
        steady0 = self.kp * (eps[1] * (rate - ts * curvature) + eps[2] * (curvature - ts * jerk)
                             + eps[3] * jerk)
        assert self.plan is not None
        held = [self._previous - steady1, self._previous - steady0]
        self.plan.begin(deviations=[(steady1 - raw1) / self.kp, (steady0 - raw0) / self.kp],
                        commands=[*held, 2.0 * held[1] - held[0]], steady=steady1, elapsed=2)

    def _held_command(self, recent: tuple[float, ...]) -> float:
        """Return the command the handover starts from: the previous law's last, unless noisy.

        ``recent``: u(k0-1), u(k0-2), ... Their noise is estimated from the median of the
        second differences (for white noise of deviation sigma, |Δ²u| has the median
        0.6745 sqrt(6) sigma = 1.652 sigma; a smooth law's Δ²u is u'' Ts², about 1 µV here, and
        the few kinks of a handover in the history do not move a median). Where that sigma
        exceeds the plan's rate floor, the previous law chattered (ISMC on a 1 µm encoder:
        0.3 V per sample), and holding its last sample would drive the axis off the path for as
        long as the rate-bounded plan takes to remove the offset (0.34 mm on an R10 circle):
        the handover starts instead from a line fitted to the commands (least squares), at
        k0 - 1, a first step no larger than the previous law's own.
        """
        last = float(recent[0])
        if len(recent) < 4 or self.plan is None:
            return last
        commands = np.asarray(recent, dtype=float)
        sigma = float(np.median(np.abs(np.diff(commands, 2)))) / MEDIAN_SECOND_DIFFERENCE
        if sigma <= self.plan.floor:
            return last
        ages = -np.arange(len(commands), dtype=float)
        _, intercept = np.polyfit(ages, commands, 1)
        return float(intercept)

    def _raised_cosine(self, raw: float) -> float:
        """Without a plan: u = raw + delta (1 + cos(pi n / N)) / 2, delta = u_prev - raw(0)."""
        if self._offset is None:
            self._offset = self._previous - raw
        weight = 0.5 * (1.0 + math.cos(math.pi * self._n / self.samples))
        self._n += 1
        self.active = self._n < self.samples
        return raw + self._offset * weight
