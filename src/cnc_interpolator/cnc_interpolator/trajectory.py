"""Time sampling of a program: reference position, velocity and acceleration on a fixed grid.

Each segment runs its own rest-to-rest :class:`~cnc_interpolator.profile.TrapezoidProfile`
(exact stop at every junction); segment ``i`` starts when segment ``i - 1``'s profile ends. The
sample grid is global, ``t_k = k * dt``; sample ``k`` is evaluated in the segment whose time
interval ``[t_start, t_end)`` contains it. After the last segment the end point is held for the
program's ``settle_time`` (rounded up to whole samples). The first sample is the program start
point and the last sample the end point, both exactly.

Speed and acceleration limits: the segment speed is ``feedrate / 60`` (mm/min to mm/s). On a
line the tangential acceleration is the program acceleration ``a_max``. On an arc of radius
``R`` the *total* acceleration ``sqrt(s_ddot**2 + (s_dot**2 / R)**2)`` is kept within ``a_max``:
the speed is capped so that the centripetal acceleration ``v**2 / R`` is at most
``normal_accel_fraction * a_max`` (default sqrt(3)/2, so at least half of ``a_max`` is left
for the tangential ramps), and the tangential acceleration is ``sqrt(a_max**2 - (v**2/R)**2)``.
Arcs whose commanded centripetal acceleration is below that share keep the commanded feed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ._validation import FloatArray, check_non_negative, check_positive
from .errors import ParameterError, format_number
from .geometry import Arc, Program, Segment
from .profile import TrapezoidProfile
from .program_format import validate_program

__all__ = [
    "MAX_SAMPLES",
    "NORMAL_ACCEL_FRACTION",
    "SampledTrajectory",
    "sample_program",
    "segment_profile",
    "steady_state_mask",
]

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

NORMAL_ACCEL_FRACTION = 0.5 * math.sqrt(3.0)
"""Default share of ``a_max`` available for centripetal acceleration on arcs."""

MAX_SAMPLES = 10_000_000
"""Largest trajectory :func:`sample_program` builds (about 0.6 GB of arrays)."""

_MM_PER_MIN_TO_MM_PER_S = 1.0 / 60.0


@dataclass(frozen=True, eq=False)
class SampledTrajectory:
    """Reference trajectory sampled at ``t_k = k * dt``.

    Arrays produced by :func:`sample_program` are read-only.

    Attributes:
        dt: Sample period in s.
        position: Reference position in mm, shape (N, 2).
        velocity: Reference velocity in mm/s, shape (N, 2).
        acceleration: Reference acceleration in mm/s^2, shape (N, 2).
        segment: Index of the active segment per sample, -1 during the final hold, shape (N,).
        cruise: ``True`` where the active profile cruises at its constant ``v_max``, shape (N,).
    """

    dt: float
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    segment: IntArray
    cruise: BoolArray

    def __post_init__(self) -> None:
        """Check that all arrays have matching shapes.

        Raises:
            ParameterError: On a shape mismatch or an invalid ``dt``.
        """
        check_positive(self.dt, name="dt", unit="s")
        count = self.position.shape[0]
        for name in ("position", "velocity", "acceleration"):
            shape = getattr(self, name).shape
            if shape != (count, 2):
                raise ParameterError(f"trajectory {name} has shape {shape}, expected ({count}, 2)")
        for name in ("segment", "cruise"):
            shape = getattr(self, name).shape
            if shape != (count,):
                raise ParameterError(f"trajectory {name} has shape {shape}, expected ({count},)")

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.position.shape[0])

    @property
    def time(self) -> FloatArray:
        """Sample times ``k * dt`` in s, shape (N,)."""
        return np.arange(self.n_samples, dtype=np.float64) * self.dt

    @property
    def duration(self) -> float:
        """Time of the last sample in s."""
        return (self.n_samples - 1) * self.dt


def segment_profile(
    program: Program,
    index: int,
    *,
    normal_accel_fraction: float = NORMAL_ACCEL_FRACTION,
) -> TrapezoidProfile:
    """Return the velocity profile used for segment ``index`` of ``program``.

    Args:
        program: A valid program.
        index: Segment index.
        normal_accel_fraction: Share of the acceleration limit available for centripetal
            acceleration on arcs, in (0, 1).

    Returns:
        The profile: speed ``feedrate / 60`` mm/s (capped on tight arcs) and the tangential
        acceleration in mm/s^2 (see the module docstring).

    Raises:
        ParameterError: If ``normal_accel_fraction`` is not in (0, 1).
    """
    if not 0.0 < normal_accel_fraction < 1.0:
        raise ParameterError(
            f"normal_accel_fraction={format_number(normal_accel_fraction)} must be in (0, 1)"
        )
    segment: Segment = program.segments[index]
    speed = program.segment_feedrate(index) * _MM_PER_MIN_TO_MM_PER_S
    a_max = program.acceleration
    if not isinstance(segment, Arc):
        return TrapezoidProfile(length=segment.length(), v_max=speed, a_max=a_max)
    radius = segment.radius
    speed = min(speed, math.sqrt(normal_accel_fraction * a_max * radius))
    normal = speed**2 / radius
    tangential = math.sqrt(a_max**2 - normal**2)
    return TrapezoidProfile(length=segment.length(), v_max=speed, a_max=tangential)


def _sample_count(total_time: float, dt: float) -> int:
    """Return the number of samples covering ``[0, total_time]`` with period ``dt``."""
    steps = total_time / dt
    if not math.isfinite(steps) or steps + 1 > MAX_SAMPLES:
        raise ParameterError(
            f"dt={format_number(dt)} s over {format_number(total_time)} s gives more than "
            f"MAX_SAMPLES={MAX_SAMPLES} samples"
        )
    return math.ceil(steps) + 1


def _fill_segment(
    segment: Segment,
    profile: TrapezoidProfile,
    local_time: FloatArray,
    out: tuple[FloatArray, FloatArray, FloatArray, BoolArray],
) -> None:
    """Evaluate one segment at its local times and write position/velocity/acceleration/cruise."""
    position, velocity, acceleration, cruise = out
    s, s_dot, s_ddot = profile.evaluate(local_time)
    tangent = segment.tangent_at(s)
    position[:] = segment.point_at(s)
    velocity[:] = tangent * s_dot[:, None]
    acceleration[:] = (
        tangent * s_ddot[:, None] + segment.curvature_normal_at(s) * (s_dot**2)[:, None]
    )
    cruise[:] = profile.cruise_mask(local_time)


def sample_program(
    program: Program,
    *,
    dt: float,
    normal_accel_fraction: float = NORMAL_ACCEL_FRACTION,
) -> SampledTrajectory:
    """Sample a program's reference trajectory at period ``dt``.

    Args:
        program: The program; it is validated first.
        dt: Sample period in s (finite, > 0).
        normal_accel_fraction: Share of the acceleration limit available for centripetal
            acceleration on arcs (see :func:`segment_profile`).

    Returns:
        The sampled trajectory; its last sample lies at or after the end of the settle hold.

    Raises:
        PathError: If the program or ``dt`` is invalid, or the trajectory would exceed
            :data:`MAX_SAMPLES` samples.
    """
    validate_program(program)
    period = check_positive(dt, name="dt", unit="s")
    profiles = [
        segment_profile(program, index, normal_accel_fraction=normal_accel_fraction)
        for index in range(len(program.segments))
    ]
    starts = np.concatenate(([0.0], np.cumsum([profile.duration for profile in profiles])))
    count = _sample_count(float(starts[-1]) + program.settle_time, period)
    time = np.arange(count, dtype=np.float64) * period
    position = np.tile(np.asarray(program.end_point, dtype=np.float64), (count, 1))
    velocity = np.zeros((count, 2))
    acceleration = np.zeros((count, 2))
    segment = np.full(count, -1, dtype=np.int64)
    cruise = np.zeros(count, dtype=bool)
    bounds = np.searchsorted(time, starts, side="left")
    for index, profile in enumerate(profiles):
        chunk = slice(int(bounds[index]), int(bounds[index + 1]))
        segment[chunk] = index
        _fill_segment(
            program.segments[index],
            profile,
            time[chunk] - starts[index],
            (position[chunk], velocity[chunk], acceleration[chunk], cruise[chunk]),
        )
    # The last sample is the end point at rest, whatever the grid round-off.
    position[-1] = program.end_point
    velocity[-1] = acceleration[-1] = 0.0
    segment[-1] = -1
    cruise[-1] = False
    for array in (position, velocity, acceleration, segment, cruise):
        array.setflags(write=False)
    return SampledTrajectory(
        dt=period,
        position=position,
        velocity=velocity,
        acceleration=acceleration,
        segment=segment,
        cruise=cruise,
    )


def steady_state_mask(traj: SampledTrajectory, *, settle_time: float) -> BoolArray:
    """Return ``True`` for samples at least ``settle_time`` into a cruise phase.

    A cruise phase is a run of consecutive cruise samples of the same segment. Elapsed time is
    counted from the first cruise sample of the run, which lies less than one ``dt`` after the
    true start of the phase, so the criterion is conservative by less than one sample.

    Args:
        traj: The sampled trajectory.
        settle_time: Required time in cruise, in s (finite, >= 0).

    Returns:
        Boolean array of shape (N,).

    Raises:
        ParameterError: If ``settle_time`` is negative or not finite.
    """
    settle = check_non_negative(settle_time, name="steady-state settle_time", unit="s")
    cruise = np.asarray(traj.cruise, dtype=bool)
    if not cruise.any():
        return np.zeros(cruise.shape, dtype=bool)
    same_run_as_previous = np.zeros(cruise.shape, dtype=bool)
    same_run_as_previous[1:] = cruise[:-1] & (traj.segment[1:] == traj.segment[:-1])
    run_start = cruise & ~same_run_as_previous
    index = np.arange(cruise.size)
    last_run_start = np.maximum.accumulate(np.where(run_start, index, 0))
    elapsed = (index - last_run_start) * traj.dt
    return cruise & (elapsed >= settle - 1e-9 * traj.dt)
