r"""The identification experiment on the machine: schedule, reference and records (no ROS).

The experiment of section A.6 is run with the P position loop closed (the axis nodes run
``controller: p`` with :math:`K_p` = 1 V/mm, i.e. R = S = T = 1) and the PRBS applied at the
reference input. The axes are identified **one after the other in one run**; for the i-th
identified axis the schedule is

* *settle* (``settle`` samples): every axis holds its start position :math:`y_j(0)`; the
  identified axis must be at standstill (:math:`|y_i - y_i(0)|` below a tolerance);
* *PRBS* (``length`` samples from :math:`k_i`): :math:`r_i(k) = y_i(0) + \mathrm{prbs}(k - k_i)`,
  the other axes held; u(k) and y(k) are recorded for exactly these samples;
* *return* (``return_samples`` samples): :math:`r_i = y_i(0)`, the axis returns to its start;

followed by a final hold of ``tail`` samples (the run's planned end). Only position is
excited: the reference velocity and acceleration columns are zero (a PRBS has no finite
derivative and the P law uses only the position).

When a safety limit is exceeded the reference is *held*: from the first sample that has not
been sent yet, every axis keeps its last sent reference (:meth:`Reference.hold`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .errors import ConfigurationError
from .experiment import AbortReason, SafetyLimits, SafetyViolation, check_plan, check_sample
from .prbs import prbs, prbs_period

if TYPE_CHECKING:
    from collections.abc import Sequence

    from .polynomials import FloatArray

__all__ = ["AxisRecord", "AxisWindow", "ExperimentPlan", "ExperimentSettings", "Reference"]


@dataclass(frozen=True)
class ExperimentSettings:
    """Settings of the identification experiment (units in brackets).

    Attributes:
        ts: Sampling period [s].
        kp: Proportional gain of the axis nodes during the experiment [V/mm].
        bits: PRBS register length n.
        divider: PRBS clock divider p.
        amplitude: PRBS amplitude a [mm].
        length: PRBS samples per axis N [samples].
        settle: Standstill samples before each PRBS [samples].
        return_samples: Samples after each PRBS during which the axis returns [samples].
        tail: Final hold after the last axis [samples].
        limits: Abort limits (following error, command, travel).
        standstill_tolerance: Largest :math:`|y - y(0)|` before the PRBS [mm].
    """

    ts: float = 1e-3
    kp: float = 1.0
    bits: int = 9
    divider: int = 2
    amplitude: float = 0.1
    length: int = 4000
    settle: int = 200
    return_samples: int = 300
    tail: int = 500
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    standstill_tolerance: float = 0.005

    def __post_init__(self) -> None:
        """Validate the schedule and the excitation (PRBS design and the plan's safety)."""
        if not np.isfinite(self.ts) or self.ts <= 0.0:
            raise ConfigurationError("sampling period Ts", self.ts, "> 0", unit="s")
        for name in ("settle", "return_samples", "length"):
            if int(getattr(self, name)) < 1:
                raise ConfigurationError(f"experiment {name}", getattr(self, name), ">= 1",
                                         unit="samples")
        if int(self.tail) < 0:
            raise ConfigurationError("experiment tail", self.tail, ">= 0", unit="samples")
        if not np.isfinite(self.standstill_tolerance) or self.standstill_tolerance <= 0.0:
            raise ConfigurationError("standstill tolerance", self.standstill_tolerance, "> 0",
                                     unit="mm")
        prbs_period(self.bits, divider=self.divider)  # validates n and p
        violation = check_plan(self.limits, amplitude=self.amplitude, kp=self.kp)
        if violation is not None:
            raise ConfigurationError(violation.quantity, violation.value, violation.limit,
                                     relation="exceeds the limit",
                                     hint="lower the PRBS amplitude or raise the limit")

    @property
    def signal(self) -> FloatArray:
        """The PRBS of one axis [mm], ``length`` samples around zero."""
        return prbs(self.bits, divider=self.divider, amplitude=self.amplitude,
                    length=self.length)


@dataclass(frozen=True)
class AxisWindow:
    """Where one identified axis's experiment lies in the run (sample indices).

    Attributes:
        axis: Axis name.
        column: Its column in the reference and joint_states.
        settle: First standstill sample.
        start: First PRBS sample :math:`k_i` (first recorded sample).
        stop: One past the last PRBS sample.
        end: One past the last return sample.
    """

    axis: str
    column: int
    settle: int
    start: int
    stop: int
    end: int

    def phase(self, k: int) -> str:
        """Return "settle", "prbs", "return" or "" (outside this axis's experiment)."""
        if self.settle <= k < self.start:
            return "settle"
        if self.start <= k < self.stop:
            return "prbs"
        if self.stop <= k < self.end:
            return "return"
        return ""


class ExperimentPlan:
    """The schedule of the module docstring for ``identify`` among ``axes``."""

    def __init__(self, axes: Sequence[str], identify: Sequence[str],
                 settings: ExperimentSettings) -> None:
        """Lay the experiments out one after the other.

        Raises:
            ConfigurationError: no axis to identify, an unknown or repeated axis.
        """
        self.axes = tuple(str(a) for a in axes)
        self.settings = settings
        order = [str(a) for a in identify]
        if len(set(self.axes)) != len(self.axes) or not self.axes:
            raise ConfigurationError("machine axes", ", ".join(self.axes), "distinct names",
                                     relation="must be")
        if not order:
            raise ConfigurationError("number of axes to identify", 0, ">= 1")
        unknown = [a for a in order if a not in self.axes]
        if unknown or len(set(order)) != len(order):
            raise ConfigurationError("axes to identify", ", ".join(order),
                                     f"distinct names among {', '.join(self.axes)}",
                                     relation="must be")
        windows, k = [], 0
        for axis in order:
            start = k + settings.settle
            stop = start + settings.length
            end = stop + settings.return_samples
            windows.append(AxisWindow(axis, self.axes.index(axis), k, start, stop, end))
            k = end
        self.windows = tuple(windows)
        self.experiment_end = k
        self.planned_samples = k + settings.tail
        self.signal = settings.signal

    def window(self, axis: str) -> AxisWindow:
        """Return the window of an identified axis.

        Raises:
            KeyError: the axis is not identified.
        """
        for window in self.windows:
            if window.axis == axis:
                return window
        raise KeyError(axis)

    def offsets(self, k0: int, k1: int) -> FloatArray:
        """Reference minus start position for samples [k0, k1), shape (k1 - k0, axes) [mm]."""
        out = np.zeros((max(k1 - k0, 0), len(self.axes)))
        ks = np.arange(k0, k1)
        for w in self.windows:
            inside = (ks >= w.start) & (ks < w.stop)
            out[inside, w.column] = self.signal[ks[inside] - w.start]
        return out

    def reference_of(self, axis: str) -> FloatArray:
        """The recorded reference offsets of an identified axis over its PRBS window [mm]."""
        w = self.window(axis)
        return self.offsets(w.start, w.stop)[:, w.column]

    def describe(self) -> dict[str, object]:
        """Plain-data description of the schedule (for the results file)."""
        s = self.settings
        return {
            "ts": s.ts, "kp": s.kp, "axes": list(self.axes),
            "prbs": {"bits": s.bits, "divider": s.divider, "amplitude": s.amplitude,
                     "length": s.length, "period": prbs_period(s.bits, divider=s.divider)},
            "settle": s.settle, "return_samples": s.return_samples, "tail": s.tail,
            "limits": {"max_following_error": s.limits.max_following_error,
                       "max_command": s.limits.max_command,
                       "max_excursion": s.limits.max_excursion,
                       "standstill_tolerance": s.standstill_tolerance},
            "windows": [{"axis": w.axis, "settle": w.settle, "start": w.start, "stop": w.stop,
                         "end": w.end} for w in self.windows],
            "experiment_end": self.experiment_end, "planned_samples": self.planned_samples,
        }


class Reference:
    """The reference actually sent: plan offsets around the start positions, or the hold."""

    def __init__(self, plan: ExperimentPlan, start: Sequence[float]) -> None:
        """Build the reference of ``plan`` around ``start`` (y(0) of every axis, mm)."""
        if len(start) != len(plan.axes):
            raise ConfigurationError("number of start positions", len(start), len(plan.axes),
                                     relation="differs from the number of axes")
        self.plan = plan
        self.start = np.asarray(start, dtype=np.float64)
        self.hold_from: int | None = None
        self._held = self.start.copy()

    def positions(self, k0: int, k1: int) -> FloatArray:
        """Reference positions of samples [k0, k1), shape (k1 - k0, axes) [mm]."""
        out = self.start + self.plan.offsets(k0, k1)
        if self.hold_from is not None and k1 > self.hold_from:
            out[max(self.hold_from - k0, 0):] = self._held
        return np.asarray(out, dtype=np.float64)

    def at(self, k: int, column: int) -> float:
        """Reference position r(k) of one axis [mm]."""
        return float(self.positions(k, k + 1)[0, column])

    def hold(self, from_k: int) -> None:
        """Hold every axis at its reference of sample ``from_k - 1`` from ``from_k`` on."""
        if self.hold_from is not None:
            return
        self._held = self.positions(from_k - 1, from_k)[0] if from_k > 0 else self.start.copy()
        self.hold_from = from_k

    def check(self, k: int, column: int, *, position: float, command: float
              ) -> SafetyViolation | None:
        """Check sample k of one axis (limits, and standstill during its settle phase)."""
        settings = self.plan.settings
        start = float(self.start[column])
        found = check_sample(settings.limits, reference=self.at(k, column), position=position,
                             command=command, start_position=start, sample=k)
        if found is not None:
            return found
        axis = self.plan.axes[column]
        if axis in {w.axis for w in self.plan.windows} and \
                self.plan.window(axis).phase(k) == "settle":
            moved = abs(position - start)
            if moved > settings.standstill_tolerance:
                return SafetyViolation(AbortReason.TRAVEL_LIMIT,
                                       f"standstill of axis {axis} before the PRBS: "
                                       "|y - y_start| [mm]", moved,
                                       settings.standstill_tolerance, k)
        return None


class AxisRecord:
    """u(k) and y(k) of one axis over its PRBS window, filled sample by sample.

    Also y(k) over the standstill before the PRBS, whose spread is the measurement noise
    measured before the experiment (:attr:`standstill_std`).
    """

    def __init__(self, window: AxisWindow) -> None:
        """Start an empty record of ``window`` (NaN until a sample arrives)."""
        self.window = window
        n = window.stop - window.start
        self.u = np.full(n, np.nan)
        self.y = np.full(n, np.nan)
        self.still = np.full(window.start - window.settle, np.nan)
        self._seen = np.zeros((2, n), dtype=bool)

    @property
    def standstill_std(self) -> float | None:
        """Standard deviation of y over the standstill [mm] (None: samples missing).

        With an encoder coarser than the noise this is the noise as the quantizer lets it
        through (it depends on where in its step the axis rests).
        """
        if self.still.size < 2 or bool(np.isnan(self.still).any()):
            return None
        return float(np.std(self.still, ddof=1))

    def _put(self, row: int, k: int, value: float) -> None:
        i = k - self.window.start
        if 0 <= i < self.u.size:
            (self.u if row == 0 else self.y)[i] = value
            self._seen[row, i] = True

    def offer_command(self, k: int, command: float) -> None:
        """Store u(k) [V] (a repeated sample overwrites; outside the window is ignored)."""
        self._put(0, k, float(command))

    def offer_position(self, k: int, position: float) -> None:
        """Store y(k) [mm] (in the PRBS window, or in the standstill before it)."""
        if self.window.settle <= k < self.window.start:
            self.still[k - self.window.settle] = float(position)
        self._put(1, k, float(position))

    @property
    def missing(self) -> int:
        """Number of u(k) and y(k) values that have not arrived."""
        return int(self._seen.size - np.count_nonzero(self._seen))

    @property
    def complete(self) -> bool:
        """Whether every u(k) and y(k) of the window arrived."""
        return bool(self._seen.all())
