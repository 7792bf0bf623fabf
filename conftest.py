"""Test-session set-up shared by every package's tests: one DDS domain per pytest-xdist worker.

``scripts/test.sh`` runs the packages' tests (src/*/test) on several pytest-xdist workers in
one loopback-only network namespace. Some of them start real node processes, which all use the
same topic names, so two workers' graphs would meet on DDS and cross-talk. Each worker
therefore gets its own ``ROS_DOMAIN_ID`` (its RTPS ports differ; participants of different
domains never match), set before any test creates an rclpy context or starts a node, which
inherits it. Tests that set their own domain (the two-host network tests, in namespaces of
their own) are not affected; the ``timing`` tests run in a pytest process of their own beside
the workers, in the default domain.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pytest

#: Domain of worker gw0; worker gwN uses FIRST_WORKER_DOMAIN + N (20 and up are the tests' own).
FIRST_WORKER_DOMAIN = 40


def worker_domain(worker: str) -> int:
    """Return the ROS_DOMAIN_ID of the xdist worker named ``worker`` (``gw0``, ``gw1``, ...)."""
    if not worker.startswith("gw") or not worker[2:].isdigit():
        raise ValueError(f"pytest-xdist worker name {worker!r} is not gw<N>")
    return FIRST_WORKER_DOMAIN + int(worker[2:])


def pytest_configure(config: pytest.Config) -> None:
    """Give an xdist worker its own ROS_DOMAIN_ID (the controller and serial runs keep theirs)."""
    del config
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker is not None:
        os.environ["ROS_DOMAIN_ID"] = str(worker_domain(worker))
