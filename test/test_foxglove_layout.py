"""The shipped Foxglove layout names only channels and fields the view serves (no ROS)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

pytest.importorskip("foxglove", reason="the view needs foxglove-sdk (requirements.txt)")

from cnc_view.view_node import CHANNEL_PREFIX, SCHEMAS

pytestmark = pytest.mark.ros_free

if TYPE_CHECKING:
    from collections.abc import Iterator

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "config" / "foxglove" / "cnc_view_layout.json"
AXES = ("x", "y")


def _message_paths(node: Any) -> Iterator[str]:
    """Every message path of the layout (Plot/StateTransitions paths and raw topic paths)."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key in ("value", "topicPath") and isinstance(value, str):
                yield value
            else:
                yield from _message_paths(value)
    elif isinstance(node, list):
        for item in node:
            yield from _message_paths(item)


def _schema_of(topic: str) -> dict[str, Any]:
    suffix = topic.removeprefix(CHANNEL_PREFIX)
    assert topic.startswith(CHANNEL_PREFIX), f"{topic} is not a channel of the view"
    kind = suffix.split("/", 1)[0]
    if kind == "axis":
        assert suffix.split("/", 1)[1] in AXES, f"{topic}: no such axis"
    assert kind in SCHEMAS, f"{topic}: the view serves no such channel"
    return SCHEMAS[kind]


def _check_field(schema: dict[str, Any], fields: list[str], path: str) -> None:
    for i, name in enumerate(fields):
        if schema.get("type") == "object" and "properties" not in schema:
            return  # a free-form object (the law of each axis): any key
        properties = schema.get("properties", {})
        assert name in properties, f"{path}: field {'.'.join(fields[:i + 1])} does not exist"
        schema = properties[name]


def test_layout_paths_exist_in_the_views_channels() -> None:
    layout = json.loads(LAYOUT.read_text())
    paths = list(_message_paths(layout["configById"]))
    assert len(paths) >= 10
    for path in paths:
        topic, _, field = path.partition(".")
        _check_field(_schema_of(topic), field.split(".") if field else [], path)


def test_layout_places_every_panel_it_configures() -> None:
    layout = json.loads(LAYOUT.read_text())

    def leaves(node: Any) -> Iterator[str]:
        if isinstance(node, str):
            yield node
        else:
            yield from leaves(node["first"])
            yield from leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])
