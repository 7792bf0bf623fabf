"""The typed settings: one declaration per parameter, the ParamSpec table derived from it."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field

import pytest

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.laws.parameters import LAW_SPECS, LawSettings, law_specs
from cnc_axis_control.registry import LAWS, law_params
from cnc_axis_control.settings import AxisSettings, axis_settings, context_from_values, node_specs
from cnc_axis_control.typed_settings import (
    GROUP,
    declaration_problems,
    replace_values,
    setting,
    settings_from_values,
    specs_of,
    values_of,
)
from cnc_common.errors import ConfigError
from cnc_common.table_a2 import TABLE_A2


def _defaults() -> dict[str, object]:
    return {name: spec.default for name, spec in node_specs().items()}


def _leaves(cls: type, prefix: str = "") -> dict[str, object]:
    """Return the annotation of every parameter field by dotted name, walked independently."""
    out: dict[str, object] = {}
    hints = typing.get_type_hints(cls)
    for item in dataclasses.fields(cls):
        annotation = hints[item.name]
        if dataclasses.is_dataclass(annotation):
            # ``law`` is the law table included under its own names (metadata=INLINE).
            inner = f"{prefix}{item.name}." if item.name != "law" else prefix
            out.update(_leaves(typing.cast("type", annotation), inner))
        else:
            out[f"{prefix}{item.name}"] = annotation
    return out


def test_every_field_agrees_with_its_declared_parameter() -> None:
    assert declaration_problems(AxisSettings) == []


@dataclass(frozen=True)
class _BadInner:
    """A group whose declarations disagree with their fields."""

    gain: float = setting(1, "An int default on a float field.", "1", 0.0, 2.0)
    mode: int = setting(0, "Choices on an int field.", choices=("a", "b"))


@dataclass(frozen=True)
class _BadOuter:
    """A table with a bad group and a field declared without setting()."""

    inner: _BadInner = field(default_factory=_BadInner, metadata=GROUP)
    plain: str = "no setting()"


def test_a_field_whose_default_disagrees_with_its_type_is_reported() -> None:
    problems = declaration_problems(_BadOuter)
    assert any(p.startswith("inner.gain: default 1 is not of type float") for p in problems)
    assert any(p.startswith("inner.mode: choices") for p in problems)
    assert any(p.startswith("plain: declared without setting()") for p in problems)


def test_specs_carry_the_field_types_and_dotted_names() -> None:
    # Each derived spec's default has the ROS type of its field (tuple[float, ...] -> list).
    leaves = _leaves(AxisSettings)
    specs = node_specs()
    assert list(leaves) == [spec.name for spec in specs_of(AxisSettings)]
    assert set(leaves) == set(specs)
    for name, annotation in leaves.items():
        default = specs[name].default
        expected = list if annotation == tuple[float, ...] else annotation
        assert type(default) is expected, name


def test_the_law_table_is_exactly_what_the_registered_laws_read() -> None:
    assert {spec.name for spec in law_params()} == set(LAW_SPECS)
    for name, spec in LAWS.items():
        assert spec.params, name
    assert law_specs("tseec") == tuple(LAW_SPECS[n] for n in LAW_SPECS if n.startswith("tseec."))
    with pytest.raises(KeyError, match="nothing"):
        law_specs("nothing")


def test_default_values_read_back_as_the_default_settings() -> None:
    settings = axis_settings(_defaults())
    assert settings == AxisSettings()
    assert settings.law == LawSettings()
    assert {k: list(v) if isinstance(v, tuple) else v
            for k, v in values_of(settings).items()} == _defaults()


def test_values_are_converted_to_the_field_types() -> None:
    values = _defaults() | {"kp": 3, "tseec.order": 3.0, "model.b": [1, 2]}
    settings = settings_from_values(AxisSettings, values)
    assert type(settings.law.kp) is float
    assert settings.law.kp == 3.0
    assert type(settings.law.tseec.order) is int
    assert settings.law.tseec.order == 3
    assert settings.model.b == (1.0, 2.0)


@pytest.mark.parametrize(("name", "value"), [
    ("kp", "fast"), ("kp", True), ("tseec.order", 2.5), ("model.a", [1.0, "x"]),
    ("exit_at_end", 1), ("controller", 3),
])
def test_a_value_of_the_wrong_type_names_the_parameter(name: str, value: object) -> None:
    with pytest.raises(ConfigError, match=rf"parameter {name}="):
        settings_from_values(AxisSettings, _defaults() | {name: value})


def test_a_missing_parameter_is_named() -> None:
    values = _defaults()
    del values["stiction.tau"]
    with pytest.raises(ConfigError, match=r"stiction.tau .* is missing"):
        settings_from_values(AxisSettings, values)
    with pytest.raises(ControllerError, match=r"stiction\.tau"):
        context_from_values(values)


def test_replace_values_overrides_by_name_and_refuses_unknown_names() -> None:
    settings = replace_values(LawSettings(), {"kp": 2.5, "stiction.variant": "torque_step"})
    assert settings.kp == 2.5
    assert settings.stiction.variant == "torque_step"
    assert settings.tseec == LawSettings().tseec
    with pytest.raises(ConfigError, match=r"unknown parameters model\.delay"):
        replace_values(LawSettings(), {"model.delay": 2})


def test_the_context_carries_the_typed_law_settings_and_the_model() -> None:
    model = {"model.b": list(TABLE_A2["x"]["b"]), "model.a": list(TABLE_A2["x"]["a"])}
    values = _defaults() | model | {"kp": 4.5, "tseec.gain": 0.5}
    context = context_from_values(values)
    assert context.settings.kp == 4.5
    assert context.settings.tseec.gain == 0.5
    assert context.model is not None
    assert context.model.b == tuple(TABLE_A2["x"]["b"])
