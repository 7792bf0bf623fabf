"""Physical drive model of one machine axis: delay, PI velocity drive, motor, friction, screw.

Signal chain (Fig. A.1 of Xi 2008, Appendix A, with a physical motor, friction and screw):
analog command u (V, zero-order hold over each sample Ts) -> transport delay tau -> velocity
reference of the drive -> PI velocity controller -> torque (current) loop -> motor and
mechanics with friction -> velocity -> ball screw -> table position y (mm).

Model (continuous time; motor-side SI units, y in mm):

    u_d(t)     = u(t - tau)                                   delayed command, V
    omega_ref  = g u_d                                        velocity reference, rad/s
    dxi/dt     = omega_ref - omega                            PI integrator state, rad
    T_cmd      = Kp (beta omega_ref - omega) + Ki xi,   Ki = Kp / Tvi      N m
    T_sat      = clip(T_cmd, -T_max, T_max)                   (xi frozen while clipped)
    Tc dT/dt   = T_sat - T                                    torque loop, N m
    J domega/dt = T - b omega - F                             mechanics, rad/s^2
    dy/dt      = p / (2 pi) omega                             screw, mm/s

    F (friction torque, :mod:`cnc_sim_plant.friction`):
        sliding (omega != 0): F = (Fc + (Fs - Fc) exp(-(omega/vs)^2)) sign(omega)
        stuck   (omega = 0):  F = T while |T| <= Fs, so omega stays 0 and y holds

(sigma2 of the friction model adds to b). The beta-weighted PI is the textbook PI
Kp (1 + 1/(Tvi s)) of Fig. A.1 acting on omega_ref filtered by (1 + beta Tvi s)/(1 + Tvi s), a
command filter of the drive; beta = 1 is the plain PI. Without friction and saturation the
velocity loop is

    omega / omega_ref = (beta Kp s + Ki) / (J Tc s^3 + (J + b Tc) s^2 + (b + Kp) s + Ki),

and y/u = g p/(2 pi) e^{-s tau} (omega/omega_ref) / s.

Simulation. The linear part is integrated exactly: per internal step h (default 25 us, at most
50 us, dividing Ts) x(n+1) = Phi x(n) + G_u u_d + G_f F with precomputed matrix exponentials
(the step in which the fractional delay switches u_d is split exactly), and F held over the
step. Stick/slip is an exact switch: a sliding step that reaches or crosses omega = 0 with
|T| <= Fs ends stuck (omega = 0); a stuck step integrates (xi, T) exactly and breaks away
as soon as |T| > Fs, starting to slide against F = Fs sign(T). A sample in which friction
stays constant is done in one exact step over Ts, which equals the composition of the
internal steps: stuck with |T| and the piecewise-linear |T_cmd| <= Fs at the piece ends (a
sufficient condition), or sliding with |omega| >= 5 vs at the start, middle and end of the
sample and at the extremum of the parabola through them (a conservative check; the tests
find 1e-9 mm agreement with internal steps everywhere on circles), with |T_cmd| below 90 %
of the torque limit at those points. Measured per axis on the
(shared, 2-core) development host: friction off 0.15..1.2 M samples/s; with friction
0.085..0.15 M samples/s open loop and 0.1..0.28 M samples/s in a closed-loop circle; with
every sample forced through the 40 internal steps (``fast_path=False``) 25..48 k samples/s.

The model lives in four modules: the parameters (:mod:`cnc_sim_plant.physical_params`), the
linear part and its exact sampled model (:mod:`cnc_sim_plant.physical_linear`), this stick-slip
simulation, and the breakaway experiment (:mod:`cnc_sim_plant.physical_breakaway`); the ROS
parameter names are in :mod:`cnc_sim_plant.physical_ros`, the fit to Table A.2 in
:mod:`cnc_sim_plant.physical_fit`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from cnc_sim_plant.errors import PlantError
from cnc_sim_plant.physical_linear import (
    FloatArray,
    saturated_system,
    slip_system,
    split_delay,
    stick_system,
    two_piece_map,
    zoh,
)
from cnc_sim_plant.physical_params import PhysicalAxisParams, require, require_positive

__all__ = [
    "DEFAULT_INTERNAL_STEP",
    "MAX_INTERNAL_STEP",
    "PhysicalAxis",
]

DEFAULT_INTERNAL_STEP = 25e-6
"""Default internal integration step, s (40 steps per 1 ms sample)."""

MAX_INTERNAL_STEP = 50e-6
"""Largest admissible internal integration step, s."""

STRIBECK_FAST_PATH_FACTOR = 5.0
"""A sample is integrated in one exact step when |omega| stays above this many vs (the
Stribeck term is then below exp(-25) = 1.4e-11 of Fs - Fc, i.e. friction is constant)."""

TORQUE_FAST_PATH_MARGIN = 0.9
"""With a torque limit, one-step samples need |T_cmd| below this fraction of the limit."""


Row = tuple[float, ...]


def _rows(matrix: FloatArray) -> tuple[Row, ...]:
    """Matrix as a tuple of row tuples of plain floats (fast scalar access)."""
    return tuple(tuple(float(v) for v in row) for row in np.atleast_2d(matrix))


def _vec(vector: FloatArray) -> Row:
    """Vector as a tuple of plain floats."""
    return tuple(float(v) for v in vector)


@dataclass(frozen=True)
class _Plan:
    """Precomputed exact maps of one axis for a given sample time and internal step."""

    n_steps: int
    step: float
    delay_samples: int
    switch_step: int
    split: bool
    # slip, unsaturated: states (w, xi, T, y)
    step_phi: tuple[Row, ...]
    step_gu: Row
    step_gf: Row
    split_ga: Row
    split_gb: Row
    sample_phi: tuple[Row, ...]
    sample_ga: Row
    sample_gb: Row
    sample_gf: Row
    mid_phi: tuple[Row, ...]
    mid_ga: Row
    mid_gb: Row
    mid_gf: Row
    # Stuck axis: the state vector is the speed integrator xi and the torque T.
    stick_step_phi: tuple[Row, ...]
    stick_step_gu: Row
    stick_split_ga: Row
    stick_split_gb: Row
    stick_sample_phi: tuple[Row, ...]
    stick_sample_ga: Row
    stick_sample_gb: Row
    # saturated slip: states (w, T, y), inputs T_sat, F
    sat_phi: tuple[Row, ...]
    sat_gc: Row
    sat_gf: Row
    torque_decay: float
    # switch time of the delayed input inside a sample, s
    switch_time: float


def _build_plan(params: PhysicalAxisParams, sample_time: float, step: float) -> _Plan:
    """Precompute all exact maps (matrix exponentials) used by :class:`PhysicalAxis`."""
    n_steps = round(sample_time / step)
    n_delay, eps = split_delay(params.delay, sample_time)
    switch_step = math.floor(eps / step + 1e-9)
    first = eps - switch_step * step
    split = first > 1e-9 * step
    a, b_u, b_f = slip_system(params)
    step_phi, step_gu = zoh(a, b_u, step)
    _, step_gf = zoh(a, b_f, step)
    _, split_ga, split_gb = two_piece_map(a, b_u, step, first)
    sample_phi, sample_ga, sample_gb = two_piece_map(a, b_u, sample_time, eps)
    _, sample_gf = zoh(a, b_f, sample_time)
    mid_phi, mid_ga, mid_gb = two_piece_map(a, b_u, sample_time / 2.0, eps)
    _, mid_gf = zoh(a, b_f, sample_time / 2.0)
    sa, sb = stick_system(params)
    stick_step_phi, stick_step_gu = zoh(sa, sb, step)
    _, stick_split_ga, stick_split_gb = two_piece_map(sa, sb, step, first)
    stick_sample_phi, stick_sample_ga, stick_sample_gb = two_piece_map(sa, sb, sample_time, eps)
    ta, tb, tf = saturated_system(params)
    sat_phi, sat_gc = zoh(ta, tb, step)
    _, sat_gf = zoh(ta, tf, step)
    return _Plan(
        n_steps=n_steps,
        step=step,
        delay_samples=n_delay,
        switch_step=switch_step,
        split=split,
        step_phi=_rows(step_phi),
        step_gu=_vec(step_gu),
        step_gf=_vec(step_gf),
        split_ga=_vec(split_ga),
        split_gb=_vec(split_gb),
        sample_phi=_rows(sample_phi),
        sample_ga=_vec(sample_ga),
        sample_gb=_vec(sample_gb),
        sample_gf=_vec(sample_gf),
        mid_phi=_rows(mid_phi),
        mid_ga=_vec(mid_ga),
        mid_gb=_vec(mid_gb),
        mid_gf=_vec(mid_gf),
        stick_step_phi=_rows(stick_step_phi),
        stick_step_gu=_vec(stick_step_gu),
        stick_split_ga=_vec(stick_split_ga),
        stick_split_gb=_vec(stick_split_gb),
        stick_sample_phi=_rows(stick_sample_phi),
        stick_sample_ga=_vec(stick_sample_ga),
        stick_sample_gb=_vec(stick_sample_gb),
        sat_phi=_rows(sat_phi),
        sat_gc=_vec(sat_gc),
        sat_gf=_vec(sat_gf),
        torque_decay=math.exp(-step / params.torque_lag),
        switch_time=eps,
    )


def _check_timing(sample_time: float, internal_step: float) -> None:
    """Validate the sample period and the internal step (which must divide it)."""
    require_positive("sample time Ts", sample_time, "s")
    require(
        math.isfinite(internal_step) and 0.0 < internal_step <= MAX_INTERNAL_STEP,
        "internal step h (s)",
        internal_step,
        f"in (0, {MAX_INTERNAL_STEP!r}] s",
    )
    ratio = sample_time / internal_step
    require(
        abs(ratio - round(ratio)) <= 1e-6 * ratio,
        "internal step h (s)",
        internal_step,
        f"an integer divisor of the sample time Ts = {sample_time!r} s",
    )


class PhysicalAxis:
    """Continuous-time physical axis sampled at Ts (implements ``AxisDynamics``).

    The linear part is integrated exactly (precomputed matrix exponentials); friction is a
    torque input held over each internal step of length h, with an exact stick/slip switch
    at zero velocity. A sample whose friction torque stays constant (sliding well above the
    Stribeck velocity, or stuck throughout) is integrated in one exact step, which equals
    the composition of the internal steps.

    Args:
        params: Physical parameters.
        sample_time: Sample period Ts of ``advance``, s.
        internal_step: Internal step h, s (<= 50 us, must divide Ts).
        fast_path: Integrate constant-friction samples in one exact step (``False`` forces
            the internal steps everywhere; the results agree to rounding).

    Raises:
        PhysicalParameterError: Invalid sample time or internal step.
    """

    def __init__(
        self,
        params: PhysicalAxisParams,
        *,
        sample_time: float = 1e-3,
        internal_step: float = DEFAULT_INTERNAL_STEP,
        fast_path: bool = True,
    ) -> None:
        """Precompute the exact maps and put the axis at rest at 0 mm."""
        _check_timing(sample_time, internal_step)
        self._params = params
        self._sample_time = sample_time
        self._plan = _build_plan(params, sample_time, internal_step)
        self._fast_path = fast_path
        friction = params.friction
        self._has_friction = friction is not None
        self._fc = 0.0 if friction is None else friction.coulomb
        self._fs = 0.0 if friction is None else friction.static
        self._inv_vs = 0.0 if friction is None else 1.0 / friction.stribeck_velocity
        self._slip_threshold = (
            0.0 if friction is None else STRIBECK_FAST_PATH_FACTOR * friction.stribeck_velocity
        )
        self._limited = math.isfinite(params.torque_limit)
        self._history: deque[float] = deque(maxlen=self._plan.delay_samples + 2)
        self._w = self._xi = self._torque = self._y = 0.0
        self._stuck = False
        self._breakaway_torque = math.nan
        self.reset()

    # -- AxisDynamics --------------------------------------------------------------------------

    @property
    def position(self) -> float:
        """True table position y(k), mm."""
        return self._y

    def reset(self, position: float = 0.0) -> None:
        """Return to rest at ``position`` (mm): zero velocity, PI state, torque and history.

        Raises:
            PlantError: The position is not a finite number.
        """
        if not math.isfinite(position):
            raise PlantError(f"position must be a finite number of mm, got {position!r}")
        self._w = self._xi = self._torque = 0.0
        self._y = float(position)
        self._stuck = self._has_friction
        self._breakaway_torque = math.nan
        self._history.clear()
        self._history.extend([0.0] * (self._plan.delay_samples + 1))

    def advance(self, command: float) -> None:
        """Apply the command u(k) (V) over one sample period and move to sample k+1.

        Raises:
            PlantError: The command is not a finite number.
        """
        command = float(command)
        if not math.isfinite(command):
            raise PlantError(f"command u must be a finite number of V, got {command!r}")
        self._history.append(command)
        u_a, u_b = self._history[0], self._history[1]
        if self._fast_path:
            done = self._stick_sample(u_a, u_b) if self._stuck else self._slip_sample(u_a, u_b)
            if done:
                return
        self._fine_sample(u_a, u_b)

    # -- extra read-outs -----------------------------------------------------------------------

    @property
    def params(self) -> PhysicalAxisParams:
        """Physical parameters of the axis."""
        return self._params

    @property
    def sample_time(self) -> float:
        """Sample period Ts, s."""
        return self._sample_time

    @property
    def internal_step(self) -> float:
        """Internal integration step h, s."""
        return self._plan.step

    @property
    def velocity(self) -> float:
        """Table velocity, mm/s."""
        return self._w * self._params.mm_per_rad

    @property
    def motor_torque(self) -> float:
        """Motor torque T (output of the torque loop), N m."""
        return self._torque

    @property
    def stuck(self) -> bool:
        """Whether the axis is held by static friction."""
        return self._stuck

    @property
    def breakaway_torque(self) -> float:
        """Motor torque at the internal step of the latest breakaway, N m (nan: none yet)."""
        return self._breakaway_torque

    # -- one-step samples ----------------------------------------------------------------------

    def _torque_command(self, u: float, w: float, xi: float) -> float:
        """Unsaturated torque command of the PI, N m."""
        p = self._params
        return p.velocity_kp * (p.setpoint_weight * p.velocity_gain * u - w) + (
            p.integral_gain * xi
        )

    def _torque_within(self, u_a: float, u_b: float, w: float, xi: float, bound: float) -> bool:
        """Whether |T_cmd| <= bound for both inputs at the given state."""
        return (
            abs(self._torque_command(u_a, w, xi)) <= bound
            and abs(self._torque_command(u_b, w, xi)) <= bound
        )

    def _stick_sample(self, u_a: float, u_b: float) -> bool:
        """Stay stuck over the whole sample if the torque provably stays below Fs."""
        pl, p, fs = self._plan, self._params, self._fs
        xi, torque = self._xi, self._torque
        if abs(torque) > fs:
            return False
        kref = p.velocity_kp * p.setpoint_weight * p.velocity_gain
        ki, g = p.integral_gain, p.velocity_gain
        xi_switch = xi + g * u_a * pl.switch_time
        xi_end = xi_switch + g * u_b * (self._sample_time - pl.switch_time)
        # The torque lags a command that is linear in time on each piece, so it stays within
        # the range spanned by its start value and the command at the piece ends.
        for cmd in (
            kref * u_a + ki * xi,
            kref * u_a + ki * xi_switch,
            kref * u_b + ki * xi_switch,
            kref * u_b + ki * xi_end,
        ):
            if abs(cmd) > fs:
                return False
        (s00, s01), (s10, s11) = pl.stick_sample_phi
        ga, gb = pl.stick_sample_ga, pl.stick_sample_gb
        self._xi = s00 * xi + s01 * torque + ga[0] * u_a + gb[0] * u_b
        self._torque = s10 * xi + s11 * torque + ga[1] * u_a + gb[1] * u_b
        return True

    def _slip_friction(self, w: float) -> float:
        """Coulomb + Stribeck friction torque while sliding at w != 0, N m."""
        r = w * self._inv_vs
        mag = self._fc + (self._fs - self._fc) * math.exp(-r * r)
        return mag if w > 0.0 else -mag

    def _slip_sample(self, u_a: float, u_b: float) -> bool:
        """Integrate a sliding sample in one exact step if friction stays constant."""
        pl = self._plan
        w, xi, torque, y = self._w, self._xi, self._torque, self._y
        f = 0.0
        if self._has_friction:
            if abs(w) < self._slip_threshold:
                return False
            f = self._slip_friction(w)
        r0, r1, r2, r3 = pl.sample_phi
        ga, gb, gf = pl.sample_ga, pl.sample_gb, pl.sample_gf
        w1 = r0[0] * w + r0[1] * xi + r0[2] * torque + ga[0] * u_a + gb[0] * u_b + gf[0] * f
        xi1 = r1[0] * w + r1[1] * xi + r1[2] * torque + ga[1] * u_a + gb[1] * u_b + gf[1] * f
        if self._has_friction or self._limited:
            m0, m1 = pl.mid_phi[0], pl.mid_phi[1]
            ma, mb, mf = pl.mid_ga, pl.mid_gb, pl.mid_gf
            wm = m0[0] * w + m0[1] * xi + m0[2] * torque + ma[0] * u_a + mb[0] * u_b + mf[0] * f
            if self._has_friction and not self._stays_sliding(w, wm, w1):
                return False
            if self._limited:
                xim = m1[0] * w + m1[1] * xi + m1[2] * torque + ma[1] * u_a + mb[1] * u_b
                xim += mf[1] * f
                bound = TORQUE_FAST_PATH_MARGIN * self._params.torque_limit
                if not (
                    self._torque_within(u_a, u_b, w, xi, bound)
                    and self._torque_within(u_a, u_b, wm, xim, bound)
                    and self._torque_within(u_a, u_b, w1, xi1, bound)
                ):
                    return False
        self._torque = (
            r2[0] * w + r2[1] * xi + r2[2] * torque + ga[2] * u_a + gb[2] * u_b + gf[2] * f
        )
        self._y = y + r3[0] * w + r3[1] * xi + r3[2] * torque + ga[3] * u_a + gb[3] * u_b
        self._y += gf[3] * f
        self._w, self._xi = w1, xi1
        return True

    def _stays_sliding(self, w0: float, wm: float, w1: float) -> bool:
        """Whether omega keeps its sign and stays above the Stribeck threshold.

        Checks the sample's start, middle and end and the extremum of the parabola through
        them.
        """
        thr = self._slip_threshold
        sign = 1.0 if w0 > 0.0 else -1.0
        a0, am, a1 = sign * w0, sign * wm, sign * w1
        if min(a0, am, a1) < thr:
            return False
        c2 = 2.0 * (a0 - 2.0 * am + a1)
        if c2 > 0.0:
            c1 = -3.0 * a0 + 4.0 * am - a1
            s = -c1 / (2.0 * c2)
            if 0.0 < s < 1.0 and a0 - c1 * c1 / (4.0 * c2) < thr:
                return False
        return True

    # -- internal steps ------------------------------------------------------------------------

    def _fine_sample(self, u_a: float, u_b: float) -> None:
        """Integrate one sample with internal steps of length h."""
        pl = self._plan
        p = self._params
        kref = p.velocity_kp * p.setpoint_weight * p.velocity_gain
        gu, sgu = pl.step_gu, pl.stick_step_gu
        first = pl.switch_step
        self._fine_steps(
            first, tuple(v * u_a for v in gu), (sgu[0] * u_a, sgu[1] * u_a), kref * u_a
        )
        rest = pl.n_steps - first
        if pl.split:
            ga, gb, sga, sgb = pl.split_ga, pl.split_gb, pl.stick_split_ga, pl.stick_split_gb
            self._fine_steps(
                1,
                tuple(a * u_a + b * u_b for a, b in zip(ga, gb, strict=True)),
                (sga[0] * u_a + sgb[0] * u_b, sga[1] * u_a + sgb[1] * u_b),
                kref * u_b,
            )
            rest -= 1
        self._fine_steps(
            rest, tuple(v * u_b for v in gu), (sgu[0] * u_b, sgu[1] * u_b), kref * u_b
        )

    def _fine_steps(self, count: int, slip_in: Row, stick_in: Row, torque_ref: float) -> None:
        """Advance ``count`` internal steps with a constant delayed command.

        Args:
            count: Number of internal steps.
            slip_in: Input contribution to (omega, xi, T, y) per step while sliding.
            stick_in: Input contribution to (xi, T) per step while stuck.
            torque_ref: Reference part of the torque command, Kp beta g u_d, N m.
        """
        if count <= 0:
            return
        pl = self._plan
        (a00, a01, a02, _), (a10, a11, a12, _), (a20, a21, a22, _), (a30, a31, a32, _) = (
            pl.step_phi
        )
        f0, f1, f2, f3 = pl.step_gf
        c0, c1, c2, c3 = slip_in
        d0, d1 = stick_in
        (s00, s01), (s10, s11) = pl.stick_step_phi
        fc, fs, ivs, has_friction = self._fc, self._fs, self._inv_vs, self._has_friction
        dfs = fs - fc
        limited = self._limited
        limit = self._params.torque_limit
        kp, ki = self._params.velocity_kp, self._params.integral_gain
        exp = math.exp
        w, xi, torque, y, stuck = self._w, self._xi, self._torque, self._y, self._stuck
        for _ in range(count):
            if limited:
                cmd = torque_ref - kp * w + ki * xi
                if abs(cmd) > limit:
                    w, torque, y, stuck = self._saturated_step(
                        math.copysign(limit, cmd), w, torque, y, stuck
                    )
                    continue
            if stuck:
                xi, torque = s00 * xi + s01 * torque + d0, s10 * xi + s11 * torque + d1
                if abs(torque) > fs:
                    stuck = False
                    self._breakaway_torque = torque
                continue
            if w > 0.0:
                r = w * ivs
                f = fc + dfs * exp(-r * r)
                direction = 1.0
            elif w < 0.0:
                r = w * ivs
                f = -(fc + dfs * exp(-r * r))
                direction = -1.0
            else:  # just broke away: friction at rest opposes the motor torque
                direction = 1.0 if torque > 0.0 else -1.0
                f = direction * fs
            w_new = a00 * w + a01 * xi + a02 * torque + c0 + f0 * f
            xi_new = a10 * w + a11 * xi + a12 * torque + c1 + f1 * f
            t_new = a20 * w + a21 * xi + a22 * torque + c2 + f2 * f
            y += a30 * w + a31 * xi + a32 * torque + c3 + f3 * f
            w, xi, torque = w_new, xi_new, t_new
            if has_friction and direction * w <= 0.0 and abs(torque) <= fs:
                w = 0.0
                stuck = True
        self._w, self._xi, self._torque, self._y, self._stuck = w, xi, torque, y, stuck

    def _saturated_step(
        self, t_sat: float, w: float, torque: float, y: float, stuck: bool
    ) -> tuple[float, float, float, bool]:
        """One internal step with the torque command held at the limit (PI frozen)."""
        pl = self._plan
        if stuck:
            torque = t_sat + (torque - t_sat) * pl.torque_decay
            if abs(torque) > self._fs:
                self._breakaway_torque = torque
                return w, torque, y, False
            return w, torque, y, True
        if w != 0.0:
            direction = 1.0 if w > 0.0 else -1.0
            f = self._slip_friction(w) if self._has_friction else 0.0
        else:
            direction = 1.0 if torque > 0.0 else -1.0
            f = direction * self._fs
        (p00, p01, _), (p10, p11, _), (p20, p21, _) = pl.sat_phi
        gc, gf = pl.sat_gc, pl.sat_gf
        w_new = p00 * w + p01 * torque + gc[0] * t_sat + gf[0] * f
        t_new = p10 * w + p11 * torque + gc[1] * t_sat + gf[1] * f
        y += p20 * w + p21 * torque + gc[2] * t_sat + gf[2] * f
        if self._has_friction and direction * w_new <= 0.0 and abs(t_new) <= self._fs:
            return 0.0, t_new, y, True
        return w_new, t_new, y, False
