"""Lockstep bookkeeping and real-time timing statistics, free of ROS.

In lockstep the plant holds sample k until every axis has sent u(k); :class:`CommandGate` keeps
that account. In real time the plant ticks on the wall clock; :class:`TickStats` measures the
period (mean, jitter, p99, max) and the deadline misses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["CommandGate", "RealtimeTick", "TickStats", "TimingSummary"]


class RealtimeTick(NamedTuple):
    """What a real-time tick applies.

    Attributes:
        commands: The newest command of each axis (axis order), V.
        late: Axes whose command for this sample had not arrived (deadline misses).
        stale: Axes whose newest command is older than the previous sample's: they are not
            keeping up (a late axis still answered the previous sample in time).
    """

    commands: list[float]
    late: list[str]
    stale: list[str]


class CommandGate:
    """Collects the commands of sample k from every axis (duplicates and stale ones ignored)."""

    def __init__(self, axes: tuple[str, ...]) -> None:
        """Expect commands from ``axes``, starting with sample 0."""
        self.axes = axes
        self.k = 0
        self._commands: dict[str, float] = {}
        self.latest: dict[str, float] = dict.fromkeys(axes, 0.0)
        self._latest_k: dict[str, int] = dict.fromkeys(axes, -1)

    def offer(self, axis: str, k: int, command: float) -> bool:
        """Record ``axis``'s command for sample ``k``; return True once sample k is complete.

        A late command (k before the current sample, newer than any seen from that axis) does
        not complete a sample, but it becomes the axis's newest command: in real time it is
        applied at the next tick rather than dropped, so an axis that runs a sample behind still
        controls the machine (each such sample still counts as a deadline miss).

        Raises:
            KeyError: ``axis`` is not an axis of the machine.
        """
        if axis not in self.latest:
            raise KeyError(f"command from unknown axis {axis!r}; axes are {', '.join(self.axes)}")
        if k <= self._latest_k[axis] or k > self.k:
            return False  # a resend of an old sample, or a command from a confused peer
        self.latest[axis] = command
        self._latest_k[axis] = k
        if k < self.k:
            return False
        self._commands[axis] = command
        return len(self._commands) == len(self.axes)

    def missing(self) -> list[str]:
        """Return the axes whose command for the current sample has not arrived."""
        return [a for a in self.axes if a not in self._commands]

    def take(self) -> list[float]:
        """Return the complete commands of sample k (axis order) and move on to k+1."""
        commands = [self._commands[a] for a in self.axes]
        self._commands.clear()
        self.k += 1
        return commands

    def take_latest(self) -> RealtimeTick:
        """Real time: return the newest commands, the late and the stale axes; move to k+1."""
        late = self.missing()
        stale = [a for a in late if self._latest_k[a] < self.k - 1]
        commands = [self.latest[a] for a in self.axes]
        self._commands.clear()
        self.k += 1
        return RealtimeTick(commands, late, stale)


@dataclass(frozen=True)
class TimingSummary:
    """Loop timing of a real-time run, in microseconds.

    Attributes:
        ticks: Number of periods measured.
        period_mean_us: Mean period.
        jitter_us: Standard deviation of the period.
        period_p99_us: 99th percentile of the period.
        period_max_us: Longest period.
        deadline_misses: Samples whose command arrived late (the previous command was applied).
        servo_waits: Servo-clocked HAL: ticks that found no new servo period (no sample taken).
        servo_held: Servo-clocked HAL: servo periods beyond one per sample (the thread applied
            the held command again: the plant was late).
    """

    ticks: int
    period_mean_us: float
    jitter_us: float
    period_p99_us: float
    period_max_us: float
    deadline_misses: int
    servo_waits: int = 0
    servo_held: int = 0


class TickStats:
    """Accumulates tick times (ns) and deadline misses of a real-time loop."""

    def __init__(self) -> None:
        """Start with no ticks."""
        self._periods_ns: list[int] = []
        self._last_ns: int | None = None
        self.misses = 0
        self.servo_waits = 0
        self.servo_held = 0

    def tick(self, now_ns: int) -> None:
        """Record a tick at wall-clock time ``now_ns``."""
        if self._last_ns is not None:
            self._periods_ns.append(now_ns - self._last_ns)
        self._last_ns = now_ns

    def summary(self) -> TimingSummary:
        """Return the statistics so far (NaN when fewer than two ticks)."""
        if not self._periods_ns:
            nan = math.nan
            return TimingSummary(0, nan, nan, nan, nan, self.misses, self.servo_waits,
                                 self.servo_held)
        p = np.asarray(self._periods_ns, dtype=float) / 1e3
        return TimingSummary(
            ticks=len(p),
            period_mean_us=float(p.mean()),
            jitter_us=float(p.std()),
            period_p99_us=float(np.percentile(p, 99)),
            period_max_us=float(p.max()),
            deadline_misses=self.misses,
            servo_waits=self.servo_waits,
            servo_held=self.servo_held,
        )
