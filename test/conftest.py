"""Fixtures of the graph tests (helpers live in graph_helpers.py), and which tests are graph tests.

Every test under test/ is a graph test (marked ``graph``: it starts ROS node processes) unless
its module or the test itself is marked ``ros_free``. The graph tests that run on the wall clock
(real time, HAL, a live call raced against a run, a measured rate or stop time) are marked
``timing`` in their modules. ``scripts/test.sh`` runs the ``timing`` tests one after another in
one process while every other test runs on pytest-xdist workers; a real-time run's nodes are at
SCHED_FIFO (graph_helpers.TEST_FIFO_PRIORITY), above the workers' load.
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
