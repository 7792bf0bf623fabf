"""The registry of control laws: a new law is one module, its settings group and one line here.

The settings group (its parameters, typed) goes into :mod:`cnc_axis_control.laws.parameters`.

The axis node knows no law by name; it looks the ``controller`` parameter up in :data:`LAWS`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.laws import feedforward, ismc, p, stiction, tseec, zpetc
from cnc_axis_control.laws.robustness import robustness_problem
from cnc_common.interface import ParamSpec, merge_specs

if TYPE_CHECKING:
    from cnc_axis_control.laws.base import AxisController, LawContext, LawSpec

__all__ = ["LAWS", "build_law", "law_names", "law_params", "switch_problem"]

LAWS: dict[str, LawSpec] = {
    spec.name: spec
    for spec in (p.SPEC, feedforward.SPEC, stiction.SPEC, tseec.SPEC, zpetc.SPEC, ismc.SPEC)
}


def law_names() -> tuple[str, ...]:
    """Return the registered law names in registration order."""
    return tuple(LAWS)


def law_params() -> list[ParamSpec]:
    """Return every registered law's parameters, each once."""
    return list(merge_specs([spec.params for spec in LAWS.values()]).values())


def switch_problem(name: str, context: LawContext) -> str | None:
    """Return why law ``name`` cannot run in ``context``, or None when it can.

    After the law's own validator, every law with a model passes the one robustness check of
    its linear feedback: stable at delay d, and in real time stable and damped at d and d + 1
    (:func:`~cnc_axis_control.laws.robustness.robustness_problem`).
    """
    spec = LAWS.get(name)
    if spec is None:
        return f"controller {name!r} is unknown; valid controllers: {', '.join(LAWS)}"
    if spec.needs_model and context.model is None:
        return (f"controller {name!r} needs an axis model: set model.b, model.a and model.delay "
                f"of axis {context.axis} first")
    if context.preview < spec.min_preview:
        return (f"controller {name!r} needs a preview of {spec.min_preview} samples, "
                f"the node has {context.preview}")
    problem = spec.validate(context)
    if problem is not None or context.model is None:
        return problem
    return robustness_problem(name, context.axis, context.model, spec.feedback(context),
                              realtime=context.realtime)


def build_law(name: str, context: LawContext) -> AxisController:
    """Build law ``name`` for ``context``.

    Raises:
        ControllerError: the law cannot run in this context (the message says why).
    """
    problem = switch_problem(name, context)
    if problem is not None:
        raise ControllerError(problem)
    return LAWS[name].build(context)
