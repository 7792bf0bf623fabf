"""Tuning experiments of the thesis, written against a small :class:`Experiment` protocol.

An experiment runs a reference through the closed loop of the machine with a registered law
and returns what was measured, so every procedure here runs on :func:`closed_loop.simulate`
(:class:`SimulatedExperiment`) now and on the ROS graph later (an experiment that sets the
axis nodes' parameters and streams the reference).

* :func:`match_gains` (thesis §4.2.3; Xi, Poo & Hong, IJMTM 2009): run a ramp on every
  axis, measure the steady-state following error e_ss = v / K, scale Kp by K_target / K (K is
  proportional to Kp) and repeat until every K is within the tolerance of the target.
* :func:`measure_feedforward_coefficient` (§4.5.4): run a circle, fit the steady amplitude
  of every axis and turn the radial error into the feedforward coefficient with
  :func:`cnc_axis_control.laws.feedforward.coefficient_from_radial_error`.
* :func:`measure_breakaway` (§5.3): the breakaway displacement d_b, the creep before gross
  breakaway in a slow ramp from standstill plus the position resolution.
* :func:`calibrate_u_max` (§5.4): the stiction pulse u_max, by experiment on a single-axis
  velocity reversal: the amplitude that leaves the smallest excess following error beyond
  the frictionless P loop (the closed-loop model filtered over the reference).
* :func:`calibrate_torque_step`: the constants of the stiction law's ``torque_step`` variant
  on the same reversal: the static breakaway command u_static (the thesis's u_max), then the
  drive's integral time tau and the Coulomb torque step u_max, the pair (on a grid of tau, the
  best u_max for each) with the smallest excess error.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from scipy.signal import lfilter

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.errors import ControllerError
from cnc_axis_control.laws.feedforward import COEFFICIENT, coefficient_from_radial_error
from cnc_axis_control.laws.p import KP
from cnc_axis_control.laws.series import closed_loop
from cnc_axis_control.registry import build_law
from cnc_axis_control.typed_settings import replace_values

if TYPE_CHECKING:
    from cnc_axis_control.laws.base import LawContext
    from cnc_axis_control.model import AxisModel
    from cnc_common.machine import SampledMachine

__all__ = [
    "Breakaway",
    "Experiment",
    "FeedforwardMeasurement",
    "GainMatching",
    "Measurement",
    "SimulatedExperiment",
    "TorqueStepCalibration",
    "calibrate_torque_step",
    "calibrate_u_max",
    "circle_reference",
    "match_gains",
    "measure_breakaway",
    "measure_feedforward_coefficient",
    "ramp_reference",
    "reversal_reference",
]

AxisParams = Mapping[str, Mapping[str, object]]

TAU_GRID = tuple(0.002 * 2.0 ** (i / 2) for i in range(9))
"""Integral times tried by :func:`calibrate_torque_step`: 2 ms to 32 ms in steps of sqrt 2."""


@dataclass(frozen=True)
class Measurement:
    """What one run measured.

    Attributes:
        reference: Reference (3, N, axes): position mm, velocity mm/s, acceleration mm/s^2.
        measured: Measured positions (N, axes), mm.
        command: Commands (N, axes), V.
    """

    reference: np.ndarray
    measured: np.ndarray
    command: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """Following errors r - y (N, axes), mm."""
        return np.asarray(self.reference[0] - self.measured)


class Experiment(Protocol):
    """Runs a reference through the closed loop and returns the measurement."""

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Axes in reference order."""
        ...

    @property
    def ts(self) -> float:
        """Sample time, s."""
        ...

    def run(self, controller: str, params: AxisParams, reference: np.ndarray) -> Measurement:
        """Run ``reference`` (3, N, axes) with law ``controller`` and per-axis ``params``."""
        ...


class SimulatedExperiment:
    """An :class:`Experiment` on :func:`cnc_axis_control.closed_loop.simulate`.

    Every run builds a fresh machine (at rest) and fresh laws from the registry.
    """

    def __init__(self, machine: Callable[[], SampledMachine], contexts: Mapping[str, LawContext]
                 ) -> None:
        """Create the experiment.

        Args:
            machine: Factory of the machine, called once per run.
            contexts: Base law context per axis (model, default parameters, preview); a run's
                parameters override its ``settings`` by name.
        """
        self._machine = machine
        self._contexts = dict(contexts)
        probe = machine()
        self._axes = probe.axis_names
        self._ts = probe.ts

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Axes in reference order."""
        return self._axes

    @property
    def ts(self) -> float:
        """Sample time, s."""
        return self._ts

    def run(self, controller: str, params: AxisParams, reference: np.ndarray) -> Measurement:
        """Simulate ``reference`` under law ``controller`` with per-axis ``params``."""
        laws = {}
        preview = 0
        for axis in self._axes:
            base = self._contexts[axis]
            settings = replace_values(base.settings, params.get(axis, {}))
            context = dataclasses.replace(base, settings=settings)
            laws[axis] = build_law(controller, context)
            preview = max(preview, base.preview)
        run = simulate(laws, self._machine(), reference, preview=preview)
        return Measurement(reference, run.measured, run.command)


# ----------------------------------------------------------------------------- references


def ramp_reference(ts: float, velocities: Sequence[float], *, acceleration: float,
                   duration: float, start: float = 0.0) -> np.ndarray:
    """Return ramps from rest, one per axis: accelerate at ``acceleration`` to v, then cruise.

    Args:
        ts: Sample time, s.
        velocities: Cruise velocity per axis, mm/s (signed).
        acceleration: Acceleration magnitude, mm/s^2 (``inf``: a velocity step).
        duration: Length of the reference, s.
        start: Rest time before the motion starts, s.

    Returns:
        Reference (3, N, axes).
    """
    t = np.arange(round(duration / ts) + 1) * ts - start
    out = np.zeros((3, t.size, len(velocities)))
    for i, v in enumerate(velocities):
        t_acc = abs(v) / acceleration if math.isfinite(acceleration) and v else 0.0
        a = math.copysign(acceleration, v) if t_acc > 0.0 else 0.0
        moving = t > 0.0
        accel = moving & (t < t_acc)
        out[0, :, i] = np.where(accel, 0.5 * a * t**2, v * (t - 0.5 * t_acc)) * moving
        out[1, :, i] = np.where(accel, a * t, v) * moving
        out[2, :, i] = np.where(accel, a, 0.0)
    return out


def circle_reference(ts: float, radius: float, feedrate: float, *, acceleration: float,
                     turns: float) -> tuple[np.ndarray, float]:
    """Return a CCW circle from the origin (centre (R, 0)) and its angular velocity w (rad/s).

    The angular velocity ramps up at the tangential ``acceleration`` and then stays at
    w = v / R for ``turns`` turns (no deceleration: the run ends on the circle).

    Returns:
        Reference (3, N, 2) and w.
    """
    omega = feedrate / 60.0 / radius
    alpha = acceleration / radius
    t_acc = omega / alpha
    duration = t_acc + 2.0 * math.pi * turns / omega
    t = np.arange(round(duration / ts) + 1) * ts
    accel = t < t_acc
    theta = np.where(accel, 0.5 * alpha * t**2, omega * (t - 0.5 * t_acc))
    rate = np.where(accel, alpha * t, omega)
    rate_dot = np.where(accel, alpha, 0.0)
    s, c = np.sin(theta), np.cos(theta)
    ref = np.empty((3, t.size, 2))
    ref[0] = np.stack([radius * (1.0 - c), -radius * s], axis=1)
    ref[1] = radius * rate[:, None] * np.stack([s, -c], axis=1)
    ref[2] = (radius * rate_dot[:, None] * np.stack([s, -c], axis=1)
              + radius * (rate**2)[:, None] * np.stack([c, s], axis=1))
    return ref, omega


def reversal_reference(ts: float, velocity: float, *, acceleration: float, hold: float,
                       axes: int) -> tuple[np.ndarray, int]:
    """Return a velocity reversal on every axis and the sample of the reversal.

    From rest the axes accelerate to ``velocity``, cruise for ``hold``, decelerate through
    zero at the constant ``acceleration`` (the velocity passes zero like a circle's axis at
    a quadrant) to -``velocity`` and cruise for ``hold`` again.

    Returns:
        Reference (3, N, axes) and the sample index at which the velocity changes sign.
    """
    t_ramp = velocity / acceleration
    knots = np.cumsum([0.0, t_ramp, hold, 2.0 * t_ramp, hold])
    t = np.arange(round(knots[-1] / ts) + 1) * ts
    accel = np.select([t < knots[1], t < knots[2], t < knots[3]],
                      [acceleration, 0.0, -acceleration], 0.0)
    v = np.select([t < knots[1], t < knots[2], t < knots[3]],
                  [acceleration * t, velocity, velocity - acceleration * (t - knots[2])],
                  -velocity)
    position = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1])) * ts))
    ref = np.repeat(np.stack([position, v, accel])[:, :, None], axes, axis=2)
    return ref, round((knots[2] + t_ramp) / ts)


# ----------------------------------------------------------------------------- gain matching


@dataclass(frozen=True)
class GainMatching:
    """Result of :func:`match_gains`.

    Attributes:
        kp: Matched Kp per axis, V/mm.
        loop_gain: Measured loop gain K = v / e_ss per axis with those gains, 1/s.
        iterations: Ramp runs made.
    """

    kp: dict[str, float]
    loop_gain: dict[str, float]
    iterations: int


def _loop_gains(measurement: Measurement, velocity: float, window: slice) -> np.ndarray:
    """Return K = v / mean(e) over ``window`` per axis, 1/s."""
    e_ss = np.mean(measurement.error[window], axis=0)
    if np.any(e_ss <= 0.0):
        raise ControllerError(f"steady-state following errors {e_ss} mm of a ramp at "
                              f"{velocity} mm/s must be positive")
    return np.asarray(velocity / e_ss)


def match_gains(experiment: Experiment, kp: Mapping[str, float], *, loop_gain: float = 100.0,
                velocity: float = 20.0, acceleration: float = 500.0, duration: float = 0.5,
                tolerance: float = 1e-3, max_iterations: int = 8) -> GainMatching:
    """Tune Kp per axis until K = v / e_ss equals ``loop_gain`` on every axis (§4.2.3).

    Args:
        experiment: Where the ramps run.
        kp: Starting Kp per axis, V/mm.
        loop_gain: Target K, 1/s.
        velocity: Ramp velocity, mm/s.
        acceleration: Ramp acceleration, mm/s^2.
        duration: Ramp duration, s; e_ss is averaged over its last third.
        tolerance: Relative tolerance on K.
        max_iterations: Most ramp runs.

    Raises:
        ControllerError: a following error is not positive or K does not converge.
    """
    gains = {axis: float(kp[axis]) for axis in experiment.axis_names}
    reference = ramp_reference(experiment.ts, [velocity] * len(gains),
                               acceleration=acceleration, duration=duration)
    window = slice(2 * reference.shape[1] // 3, None)
    for iteration in range(1, max_iterations + 1):
        params = {axis: {KP.name: value} for axis, value in gains.items()}
        measured = _loop_gains(experiment.run("p", params, reference), velocity, window)
        ratios = dict(zip(gains, loop_gain / measured, strict=True))
        if all(abs(r - 1.0) <= tolerance for r in ratios.values()):
            return GainMatching(gains, dict(zip(gains, measured.tolist(), strict=True)),
                                iteration)
        gains = {axis: value * ratios[axis] for axis, value in gains.items()}
    raise ControllerError(f"loop gains did not converge to K={loop_gain} 1/s within "
                          f"{max_iterations} ramps (last ratios {ratios})")


# ----------------------------------------------------------------------------- feedforward


@dataclass(frozen=True)
class FeedforwardMeasurement:
    """Result of :func:`measure_feedforward_coefficient`.

    Attributes:
        coefficient: Feedforward coefficient c per axis, s^2.
        radial_error: Steady radial error R - amplitude per axis in the run, mm.
        omega: Angular velocity of the run, rad/s.
    """

    coefficient: dict[str, float]
    radial_error: dict[str, float]
    omega: float


def steady_amplitude(signal: np.ndarray, omega: float, ts: float) -> float:
    """Return the amplitude of the w-sinusoid in ``signal`` (least squares with offset), mm."""
    t = np.arange(signal.size) * ts
    basis = np.stack([np.ones_like(t), np.cos(omega * t), np.sin(omega * t)], axis=1)
    coeffs, *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return float(math.hypot(coeffs[1], coeffs[2]))


def measure_feedforward_coefficient(
    experiment: Experiment, kp: Mapping[str, float], *, used: float = 0.0,
    radius: float = 10.0, feedrate: float = 4000.0, acceleration: float = 500.0,
    turns: float = 2.0,
) -> FeedforwardMeasurement:
    """Run a circle under the feedforward law with coefficient ``used`` and solve for c (§4.5.4).

    Args:
        experiment: Where the circle runs (two axes).
        kp: Kp per axis, V/mm.
        used: Coefficient in effect during the run, s^2 (0: plain P).
        radius: Circle radius, mm.
        feedrate: Feedrate, mm/min.
        acceleration: Tangential acceleration of the start, mm/s^2.
        turns: Turns at constant speed; the last one is evaluated.
    """
    reference, omega = circle_reference(experiment.ts, radius, feedrate,
                                        acceleration=acceleration, turns=turns)
    params = {axis: {KP.name: kp[axis], COEFFICIENT.name: used} for axis in experiment.axis_names}
    measurement = experiment.run("feedforward", params, reference)
    turn = round(2.0 * math.pi / omega / experiment.ts)
    steady = measurement.measured[-turn:]
    radial = {axis: radius - steady_amplitude(steady[:, i], omega, experiment.ts)
              for i, axis in enumerate(experiment.axis_names)}
    coefficient = {axis: coefficient_from_radial_error(dr, radius, omega, used=used)
                   for axis, dr in radial.items()}
    return FeedforwardMeasurement(coefficient, radial, omega)


# ----------------------------------------------------------------------------- stiction


@dataclass(frozen=True)
class Breakaway:
    """Result of :func:`measure_breakaway`, per axis.

    Attributes:
        d_b: Breakaway displacement, mm.
        creep: Displacement before gross breakaway (presliding), mm.
        resolution: Smallest measured position step, mm.
    """

    d_b: dict[str, float]
    creep: dict[str, float]
    resolution: float


def _creep(position: np.ndarray, start: int, velocity: float, ts: float) -> float:
    """Return the displacement before the axis first moves faster than v (presliding), mm."""
    step = np.diff(position[start:]) * math.copysign(1.0, velocity)
    fast = np.nonzero(step > abs(velocity) * ts)[0]
    if fast.size == 0:
        raise ControllerError(f"the axis never moved faster than the {velocity} mm/s ramp; "
                              "lengthen the breakaway ramp")
    return abs(float(position[start + int(fast[0])] - position[start]))


def _resolution(measurement: Measurement) -> float:
    """Return the smallest nonzero position step of a run (the quantization), mm."""
    steps = np.abs(np.diff(measurement.measured, axis=0)).ravel()
    steps = steps[steps > 1e-9]
    return float(steps.min()) if steps.size else 1e-6


def measure_breakaway(experiment: Experiment, kp: Mapping[str, float], *,
                      velocity: float = 0.2, start: float = 0.02,
                      duration: float = 0.15) -> Breakaway:
    """Measure the breakaway displacement d_b of every axis from standstill under P (§5.3).

    A slow ramp (``velocity``, well below one resolution step per sample) starts from
    standstill; the axis sticks, creeps (presliding) and breaks away, after which it moves
    faster than the ramp to catch up. d_b is the creep before that first fast step plus the
    position resolution: the displacement by which a real breakaway can be told from creep
    and quantization.

    Args:
        experiment: Where the ramp runs.
        kp: Kp per axis, V/mm.
        velocity: Ramp velocity, mm/s.
        start: Rest before the ramp, s.
        duration: Length of the run, s.

    Raises:
        ControllerError: an axis never breaks away.
    """
    k0 = round(start / experiment.ts)
    axes = experiment.axis_names
    run = experiment.run("p", {axis: {KP.name: kp[axis]} for axis in axes}, ramp_reference(
        experiment.ts, [velocity] * len(axes), acceleration=math.inf, duration=duration,
        start=start))
    resolution = _resolution(run)
    creep = {axis: _creep(run.measured[:, i], k0, velocity, experiment.ts)
             for i, axis in enumerate(axes)}
    return Breakaway({a: c + resolution for a, c in creep.items()}, creep, resolution)


def _excess_error(measurement: Measurement, models: Mapping[str, AxisModel],
                  kp: Mapping[str, float], axes: Sequence[str]) -> np.ndarray:
    """Return e - e^ (N, axes): the error beyond the linear P-loop prediction, mm."""
    out = np.empty_like(measurement.measured)
    for i, axis in enumerate(axes):
        num, den = closed_loop(models[axis], kp[axis])
        predicted = lfilter(num, den, measurement.reference[0, :, i])
        out[:, i] = predicted - measurement.measured[:, i]
    return out


def calibrate_u_max(experiment: Experiment, kp: Mapping[str, float],
                    models: Mapping[str, AxisModel], d_b: Mapping[str, float], *,
                    velocity: float = 5.0, acceleration: float = 100.0, hold: float = 0.1,
                    upper: float = 0.1, points: int = 11, variant: str = "tracking_error",
                    ) -> dict[str, float]:
    """Find u_max per axis by experiment: the pulse that best removes a reversal's glitch (§5.4).

    Each axis runs a single velocity reversal (:func:`reversal_reference`) under the stiction
    law for a grid of pulse amplitudes in [0, ``upper``]; the excess following error beyond
    the frictionless linear P loop (the model's closed loop, :func:`laws.series.closed_loop`,
    filtered over the reference) is measured over the reversal, and u_max is the amplitude
    with the smallest RMS excess error, refined by a parabola through it and its neighbours.

    Returns:
        u_max per axis, V.
    """
    reversal = _Reversal(experiment, kp, models, velocity=velocity, acceleration=acceleration,
                         hold=hold)
    base = {a: {"stiction.d_b": d_b[a], "stiction.variant": variant} for a in reversal.axes}
    best, _ = reversal.best_amplitude(base, np.linspace(0.0, upper, points))
    return best


@dataclass(frozen=True)
class TorqueStepCalibration:
    """Result of :func:`calibrate_torque_step`, per axis.

    Attributes:
        u_static: Static breakaway command (``stiction.u_static``), V.
        u_max: Coulomb torque step in command volts (``stiction.u_max``), V.
        tau: Integral time of the drive's velocity PI (``stiction.tau``), s.
        cost: RMS excess following error of the reversal with these constants, mm.
    """

    u_static: dict[str, float]
    u_max: dict[str, float]
    tau: dict[str, float]
    cost: dict[str, float]

    def params(self, axis: str) -> dict[str, float | str]:
        """Return the law parameters of ``axis`` (with ``stiction.variant``)."""
        return {"stiction.variant": "torque_step", "stiction.u_static": self.u_static[axis],
                "stiction.u_max": self.u_max[axis], "stiction.tau": self.tau[axis]}


def calibrate_torque_step(experiment: Experiment, kp: Mapping[str, float],
                          models: Mapping[str, AxisModel], d_b: Mapping[str, float], *,
                          taus: Sequence[float] = TAU_GRID,
                          velocity: float = 5.0, acceleration: float = 100.0, hold: float = 0.1,
                          upper: float = 0.1, points: int = 11) -> TorqueStepCalibration:
    """Find the stiction law's torque_step constants per axis on a single-axis reversal.

    The reversal, window and cost are those of :func:`calibrate_u_max`:

    1. u_static: :func:`calibrate_u_max` with the thesis's pulse, which comes out near the
       static breakaway command Fs / (beta Kp g) of the drive.
    2. For every tau of ``taus`` (a geometric grid, default 2..32 ms, the integral times of
       servo drives) the u_max in [0, ``upper``] with the smallest RMS excess error; tau is the
       minimiser of those smallest costs, refined by a parabola in log tau.
    3. u_max: the best amplitude at that tau.

    Returns:
        The constants and the cost they leave, per axis.
    """
    u_static = calibrate_u_max(experiment, kp, models, d_b, velocity=velocity,
                               acceleration=acceleration, hold=hold, upper=upper, points=points)
    reversal = _Reversal(experiment, kp, models, velocity=velocity, acceleration=acceleration,
                         hold=hold)
    axes = reversal.axes
    grid = np.linspace(0.0, upper, points)
    lowest = np.empty((len(taus), len(axes)))
    for j, trial in enumerate(taus):
        base = {a: {"stiction.d_b": d_b[a], "stiction.variant": "torque_step",
                    "stiction.u_static": u_static[a], "stiction.tau": float(trial)} for a in axes}
        _, cost = reversal.best_amplitude(base, grid)
        lowest[j] = cost.min(axis=0)
    log_taus = np.log(np.asarray(taus, dtype=float))
    tau = {a: float(np.exp(_parabola_minimum(log_taus, lowest[:, i])))
           for i, a in enumerate(axes)}
    base = {a: {"stiction.d_b": d_b[a], "stiction.variant": "torque_step",
                "stiction.u_static": u_static[a], "stiction.tau": tau[a]} for a in axes}
    u_max, _ = reversal.best_amplitude(base, grid)
    final = reversal.cost({a: {**base[a], "stiction.u_max": u_max[a]} for a in axes})
    return TorqueStepCalibration(u_static, u_max, tau,
                                 {a: float(final[i]) for i, a in enumerate(axes)})


class _Reversal:
    """The single-axis velocity reversal of :func:`calibrate_u_max` and its excess error."""

    def __init__(self, experiment: Experiment, kp: Mapping[str, float],
                 models: Mapping[str, AxisModel], *, velocity: float, acceleration: float,
                 hold: float) -> None:
        """Set up the reversal of :func:`reversal_reference` on every axis."""
        self.experiment = experiment
        self.axes = experiment.axis_names
        self._kp = kp
        self._models = models
        self._reference, k_rev = reversal_reference(
            experiment.ts, velocity, acceleration=acceleration, hold=hold, axes=len(self.axes))
        self._window = slice(k_rev - round(0.02 / experiment.ts),
                             k_rev + round(0.08 / experiment.ts))

    def cost(self, params: AxisParams) -> np.ndarray:
        """Return the RMS excess error (mm) per axis of one run of the stiction law."""
        run = self.experiment.run(
            "stiction", {a: {KP.name: self._kp[a], **params[a]} for a in self.axes},
            self._reference)
        excess = _excess_error(run, self._models, self._kp, self.axes)
        return np.asarray(np.sqrt(np.mean(excess[self._window] ** 2, axis=0)))

    def best_amplitude(self, base: AxisParams, grid: np.ndarray
                       ) -> tuple[dict[str, float], np.ndarray]:
        """Return the best ``stiction.u_max`` per axis (parabola-refined) and the costs.

        The costs are RMS excess errors (mm), shape (grid points, axes).
        """
        cost = np.stack([self.cost({a: {**base[a], "stiction.u_max": float(amplitude)}
                                    for a in self.axes}) for amplitude in grid])
        best = {a: _parabola_minimum(grid, cost[:, i]) for i, a in enumerate(self.axes)}
        return best, cost


def _parabola_minimum(grid: np.ndarray, cost: np.ndarray) -> float:
    """Return the minimiser of ``cost`` on a uniform ``grid``, refined by a parabola (3 points)."""
    j = int(np.argmin(cost))
    if j == 0 or j == grid.size - 1:
        return float(grid[j])
    c0, c1, c2 = cost[j - 1 : j + 2]
    curvature = c0 - 2.0 * c1 + c2
    shift = 0.5 * (c0 - c2) / curvature if curvature > 0.0 else 0.0
    return float(grid[j] + shift * (grid[1] - grid[0]))
