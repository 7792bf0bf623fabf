"""Fixtures of the graph tests (helpers live in graph_helpers.py), and which tests are graph tests.

Every test under test/ is a graph test (marked ``graph``: it starts ROS node processes, runs
real time or races live calls against a lockstep graph) unless its module or the test itself
is marked ``ros_free``. ``scripts/test.sh`` runs the tests not marked ``graph`` on several
pytest-xdist workers first, then the graph tests in one process.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from graph_helpers import isolated_network, ros_context

__all__ = ["isolated_network", "pytest_collection_modifyitems", "ros_context"]

_HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every test of this directory ``graph`` unless it is marked ``ros_free``."""
    for item in items:
        if item.path.resolve().parent == _HERE and item.get_closest_marker("ros_free") is None:
            item.add_marker(pytest.mark.graph)
