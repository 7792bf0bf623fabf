"""The axis node's settings (its parameter table, typed) and the law context built from them.

:class:`AxisSettings` declares every parameter of the axis node once: its own (axis, sample
time, controller, preview, the axis model ``model.*``, timeouts) and every law's
(:class:`~cnc_axis_control.laws.parameters.LawSettings`, included without a prefix). The node
declares :func:`node_specs`, reads its parameter values into :class:`AxisSettings` with
:func:`axis_settings`, and builds laws from :func:`context_of`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cnc_axis_control.errors import ControllerError, ModelError
from cnc_axis_control.laws.base import LawContext
from cnc_axis_control.laws.parameters import LawSettings
from cnc_axis_control.model import AxisModel
from cnc_axis_control.registry import law_names, law_params
from cnc_axis_control.switching import NOW
from cnc_axis_control.typed_settings import GROUP, INLINE, setting, settings_from_values, specs_of
from cnc_common.errors import ConfigError
from cnc_common.interface import ParamSpec, merge_specs
from cnc_common.table_a2 import TABLE_A2_TS

if TYPE_CHECKING:
    from collections.abc import Mapping

__all__ = [
    "MODES",
    "AxisSettings",
    "ModelSettings",
    "SwitchSettings",
    "axis_settings",
    "context_from_values",
    "context_of",
    "node_specs",
]

MODES = ("lockstep", "realtime")
"""The values of the axis node's ``mode`` (the plant's execution mode)."""


@dataclass(frozen=True)
class ModelSettings:
    """The axis model y/u = q^-d B/A (``model.*``); empty ``a`` and ``b`` mean no model."""

    b: tuple[float, ...] = setting(
        (), "Numerator B of the axis model y/u = q^-d B/A, coefficients of q^0..q^-nb after "
        "the delay; empty means no model.", "mm/V",
    )
    a: tuple[float, ...] = setting(
        (), "Monic denominator A of the axis model (with the integrator), coefficients of "
        "q^0..q^-na; empty means no model.",
    )
    delay: int = setting(3, "Input delay d of the axis model.", "samples", 1, 100)


@dataclass(frozen=True)
class SwitchSettings:
    """When a change takes effect (``switch.*``; see :mod:`cnc_axis_control.switching`)."""

    at_sample: int = setting(
        NOW, "Sample from which a change set in the same call takes effect, the same on every "
        "axis (cnc switch sets it); -1 means from the next sample and cancels a scheduled "
        "switch.", "samples", NOW, 2**62,
    )


@dataclass(frozen=True)
class AxisSettings:
    """Every parameter of the axis node, typed; the laws' parameters are ``law``."""

    axis: str = setting("x", "Name of the controlled axis (its joint in joint_states).",
                        read_only=True)
    ts: float = setting(TABLE_A2_TS, "Sample time of the position loop.", "s", 1e-5, 1.0,
                        read_only=True)
    controller: str = setting("p", "Control law; can be switched live.", choices=law_names())
    mode: str = setting(
        "lockstep", "Execution mode of the plant, set by the launcher: in lockstep every "
        "command is applied at its sample; in realtime some reach the machine one period late "
        "(delay d + 1), so every law is checked stable and damped at d and d + 1 and ISMC runs "
        "its real-time design.", choices=MODES, read_only=True,
    )
    preview: int = setting(20, "Future reference samples the node waits for beyond k.",
                           "samples", 0, 10000, read_only=True)
    model: ModelSettings = field(default_factory=ModelSettings, metadata=GROUP)
    display_rate: float = setting(
        50.0, "Rate of the display topic /cnc/<axis>/display (the command of every "
        "round(1/(ts * display_rate))-th sample, for live views); 0 turns it off.", "Hz", 0.0,
        1.0e5, read_only=True,
    )
    peer_timeout: float = setting(5.0, "Fault when joint_states stop for this long mid-run.",
                                  "s", 0.01, 3600.0)
    exit_at_end: bool = setting(True, "Exit cleanly after the last sample of the program.")
    law: LawSettings = field(default_factory=LawSettings, metadata=INLINE)
    switch: SwitchSettings = field(default_factory=SwitchSettings, metadata=GROUP)


def node_specs() -> dict[str, ParamSpec]:
    """Return every parameter of the axis node (its own and all registered laws'), by name.

    Raises:
        ConfigError: the law table and the laws' declared parameters disagree.
    """
    return merge_specs([specs_of(AxisSettings), law_params()])


def axis_settings(values: Mapping[str, object]) -> AxisSettings:
    """Return the typed settings of a full set of axis-node parameter values.

    Raises:
        ControllerError: a parameter is missing or has the wrong type.
    """
    try:
        return settings_from_values(AxisSettings, values)
    except ConfigError as error:
        raise ControllerError(f"axis {values.get('axis')}: {error}") from error


def model_of(settings: ModelSettings, ts: float) -> AxisModel | None:
    """Return the axis model set by ``model.*``, or None when model.a and model.b are empty.

    Raises:
        ModelError: only one of model.a, model.b is given, or the model is malformed.
    """
    b, a = list(settings.b), list(settings.a)
    if not a and not b:
        return None
    if not a or not b:
        raise ModelError(f"model.a ({len(a)} coefficients) and model.b ({len(b)} coefficients) "
                         "must be set together")
    return AxisModel.from_lists(b, a, settings.delay, ts)


def context_of(settings: AxisSettings) -> LawContext:
    """Return the law context of the axis node's settings.

    Raises:
        ControllerError: the model parameters are inconsistent.
    """
    try:
        model = model_of(settings.model, settings.ts)
    except ModelError as error:
        raise ControllerError(f"axis {settings.axis}: {error}") from error
    return LawContext(axis=settings.axis, ts=settings.ts, settings=settings.law, model=model,
                      preview=settings.preview, realtime=settings.mode == "realtime")


def context_from_values(values: Mapping[str, object]) -> LawContext:
    """Return the law context of a full set of axis-node parameter values.

    Raises:
        ControllerError: a parameter has the wrong type or the model parameters are
            inconsistent.
    """
    return context_of(axis_settings(values))
