"""The axis node's parameter table and the pure logic of choosing and switching laws."""

from __future__ import annotations

from collections.abc import Mapping

from cnc_axis_control.errors import ControllerError, ModelError
from cnc_axis_control.laws.base import LawContext
from cnc_axis_control.model import AxisModel
from cnc_axis_control.registry import law_names, law_params
from cnc_common.interface import ParamSpec, merge_specs
from cnc_common.table_a2 import TABLE_A2_TS

__all__ = ["context_from_values", "node_specs"]


def node_specs() -> dict[str, ParamSpec]:
    """Return every parameter of the axis node (its own and all registered laws'), by name."""
    own = [
        ParamSpec("axis", "x", "Name of the controlled axis (its joint in joint_states).",
                  read_only=True),
        ParamSpec("ts", TABLE_A2_TS, "Sample time of the position loop.", "s", 1e-5, 1.0,
                  read_only=True),
        ParamSpec("controller", "p", "Control law; can be switched live.", choices=law_names()),
        ParamSpec("preview", 20, "Future reference samples the node waits for beyond k.",
                  "samples", 0, 10000, read_only=True),
        ParamSpec("model.b", [], "Numerator B of the axis model y/u = q^-d B/A, coefficients "
                  "of q^0..q^-nb after the delay; empty means no model.", "mm/V"),
        ParamSpec("model.a", [], "Monic denominator A of the axis model (with the integrator), "
                  "coefficients of q^0..q^-na; empty means no model."),
        ParamSpec("model.delay", 3, "Input delay d of the axis model.", "samples", 1, 100),
        ParamSpec("peer_timeout", 5.0, "Fault when joint_states stop for this long mid-run.",
                  "s", 0.01, 3600.0),
        ParamSpec("exit_at_end", True, "Exit cleanly after the last sample of the program."),
    ]
    return merge_specs([own, law_params()])


def model_from_values(values: Mapping[str, object], ts: float) -> AxisModel | None:
    """Return the axis model set by ``model.*``, or None when model.a and model.b are empty.

    Raises:
        ModelError: only one of model.a, model.b is given, or the model is malformed.
    """
    b = list(values["model.b"])  # type: ignore[call-overload]
    a = list(values["model.a"])  # type: ignore[call-overload]
    if not a and not b:
        return None
    if not a or not b:
        raise ModelError(f"model.a ({len(a)} coefficients) and model.b ({len(b)} coefficients) "
                         "must be set together")
    return AxisModel.from_lists(b, a, int(values["model.delay"]), ts)  # type: ignore[call-overload]


def context_from_values(values: Mapping[str, object]) -> LawContext:
    """Return the law context of a full set of axis-node parameter values.

    Raises:
        ControllerError: the model parameters are inconsistent.
    """
    ts = float(values["ts"])  # type: ignore[arg-type]
    try:
        model = model_from_values(values, ts)
    except ModelError as error:
        raise ControllerError(f"axis {values['axis']}: {error}") from error
    return LawContext(axis=str(values["axis"]), ts=ts, params=dict(values), model=model,
                      preview=int(values["preview"]))  # type: ignore[call-overload]
