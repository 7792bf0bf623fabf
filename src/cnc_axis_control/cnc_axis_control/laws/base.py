"""The one protocol every control law implements, and the record that registers a law.

Per sample k an axis node hands its law an :class:`AxisSample` (the measured position y(k) and
the reference preview r(k..k+P)) and publishes the returned command u(k) in V. Laws never see
ROS: their gains arrive as typed, frozen settings (:class:`~cnc_axis_control.laws.parameters.
LawSettings`) in a :class:`LawContext`.

A switch (or a gain change) builds a fresh law from the new context and calls its
:meth:`AxisController.handover` with the running law's last state, so the new law starts from
the current error, state and last command (bumpless transfer).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Protocol

from cnc_axis_control.laws.parameters import LawSettings
from cnc_axis_control.laws.robustness import Feedback
from cnc_axis_control.model import AxisModel
from cnc_common.interface import ParamSpec

if TYPE_CHECKING:
    import numpy as np

__all__ = ["AxisController", "AxisSample", "Handover", "LawContext", "LawSpec", "no_check"]


class AxisSample(NamedTuple):
    """What a law sees at sample k (immutable; a NamedTuple because one is built per sample).

    Attributes:
        k: Sample index (t = k Ts).
        measured: Measured position y(k) in mm.
        position: Reference positions r(k), ..., r(k+P) in mm (index 0 is the current sample).
        velocity: Reference velocities over the same samples, mm/s.
        acceleration: Reference accelerations over the same samples, mm/s^2.
    """

    k: int
    measured: float
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @property
    def error(self) -> float:
        """Following error e(k) = r(k) - y(k) in mm."""
        return float(self.position[0]) - self.measured


HANDOVER_HISTORY = 64  # samples of command history a handover gets (noise fit, model memory)


class Handover(NamedTuple):
    """The running law's state at a switch, for a bumpless start.

    Attributes:
        k: Last sample the previous law computed.
        last_command: u(k) it sent, V.
        last_error: e(k) it saw, mm.
        last_measured: y(k), mm.
        retune: True when the same law is rebuilt for new parameters (a gain change, which
            takes effect at once) rather than replaced by another law (a switch, blended).
        recent_commands: u(k), u(k-1), ... (V, newest first, at most HANDOVER_HISTORY): what
            the axis was actually driven with, for the handover's model of the axis (a law whose
            command is noisy, such as ISMC on a 1 µm encoder, must not have its last command
            taken as its whole history).
        lag: The previous law's steady lag behind its reference, s (:attr:`AxisController.
            steady_lag`), for a handover that moves the axis along its path.
    """

    k: int = -1
    last_command: float = 0.0
    last_error: float = 0.0
    last_measured: float = 0.0
    retune: bool = False
    recent_commands: tuple[float, ...] = ()
    lag: float = 0.0

    def advanced(self, k: int, command: float, error: float, measured: float) -> Handover:
        """Return the state after sample ``k``: its command, error and measurement."""
        recent = (command, *self.recent_commands[: HANDOVER_HISTORY - 1])
        return Handover(k, command, error, measured, recent_commands=recent)


class AxisController(Protocol):
    """A position-control law of one axis.

    Attributes:
        steady_lag: How far the law's steady path lags its reference in time, s (P: its loop's
            eps_1 = 1/K; a law that cancels the lag: 0). A switch between laws of different
            lags moves the axes along the path (:class:`~cnc_axis_control.laws.handover.
            CommandBlend`).
    """

    @property
    def steady_lag(self) -> float:
        """The law's steady lag behind its reference, s."""
        ...

    def update(self, sample: AxisSample) -> float:
        """Return the command u(k) in V for ``sample``."""
        ...

    def handover(self, previous: Handover) -> None:
        """Initialise internal states from the previous law's last state."""
        ...


@dataclass(frozen=True)
class LawContext:
    """Everything a law is built from.

    Attributes:
        axis: Axis name (for messages).
        ts: Sample time, s.
        settings: Every registered law's parameters, typed (``settings.kp``,
            ``settings.tseec.gain``).
        model: The axis model, or None when none is configured.
        preview: Number of future reference samples available beyond k.
        realtime: True when the plant runs in real time (the axis node's ``mode``), where some
            samples reach the machine one period late (delay d + 1): the law must be stable
            and damped at d and d + 1 (:mod:`cnc_axis_control.laws.robustness`).
    """

    axis: str
    ts: float
    settings: LawSettings
    model: AxisModel | None
    preview: int
    realtime: bool = False


def no_check(context: LawContext) -> str | None:
    """Validator of a law that has no cross-parameter conditions."""
    del context
    return None


@dataclass(frozen=True)
class LawSpec:
    """A registered law: its name, parameters, needs and how to build and check it.

    Attributes:
        name: The value of the axis node's ``controller`` parameter that selects it.
        summary: One line for listings.
        params: Parameters the law reads (from :func:`~cnc_axis_control.laws.parameters.
            law_specs`; declared once each, in :class:`LawSettings`).
        build: Factory from a context to a ready law.
        feedback: The law's linear feedback from y (RST form, a switching term linearized
            in its boundary layer) for a valid context with a model; the registry checks its
            closed-loop poles at delay d, and at d + 1 in real time
            (:func:`~cnc_axis_control.laws.robustness.robustness_problem`).
        needs_model: True when the law cannot run without an axis model.
        validate: Named check over several parameters; returns why the context is unusable.
        min_preview: Future samples the law needs beyond k.
    """

    name: str
    summary: str
    params: tuple[ParamSpec, ...]
    build: Callable[[LawContext], AxisController]
    feedback: Callable[[LawContext], Feedback]
    needs_model: bool = False
    validate: Callable[[LawContext], str | None] = no_check
    min_preview: int = 0
