"""Fixtures of the cnc_identification tests (cases and helpers in ident_cases.py)."""

from __future__ import annotations

import sys
from pathlib import Path

# importlib import mode: make the package and the sibling helper module importable
# wherever pytest is started from (the workspace root or the package).
for _path in (Path(__file__).resolve().parent, Path(__file__).resolve().parents[1]):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from typing import TYPE_CHECKING  # noqa: E402

import pytest  # noqa: E402
from ident_cases import AXES, Axis, record  # noqa: E402

if TYPE_CHECKING:
    from cnc_identification import ClosedLoopRecord


@pytest.fixture(scope="session", params=["X", "Y"])
def axis(request) -> Axis:
    return AXES[request.param]


@pytest.fixture(scope="session")
def noisy_records() -> dict[str, ClosedLoopRecord]:
    """The 0.2 um experiment on both axes (seeded)."""
    return {name: record(ax) for name, ax in AXES.items()}
