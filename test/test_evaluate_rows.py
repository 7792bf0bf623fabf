"""The evaluation matrix's rows: every registered law, plus the stiction law's torque_step row."""

from __future__ import annotations

import pytest

from cnc_axis_control.registry import law_names
from cnc_tools.evaluation.evaluate import (
    CONDITIONS,
    TESTS,
    Case,
    base_contexts,
    row_labels,
    run_case,
)

pytestmark = pytest.mark.ros_free

CIRCLE = next(t for t in TESTS if t.name == "circle@1000")
LINEAR = CONDITIONS[0]
STEPS = {"stiction.variant": "torque_step", "stiction.u_static": 0.03, "stiction.u_max": 0.045,
         "stiction.tau": 0.0087}


def test_the_variant_row_follows_its_law() -> None:
    assert row_labels(("p", "stiction")) == ["p", "stiction", "stiction:torque_step"]
    assert row_labels(("p",)) == ["p"]
    labels = row_labels()
    assert set(labels) == {*law_names(), "stiction:torque_step"}
    assert labels.index("stiction:torque_step") == labels.index("stiction") + 1


def test_the_variant_row_runs_the_law_with_its_variant() -> None:
    thesis = run_case(Case("stiction:torque_step", CIRCLE, LINEAR), base_contexts())
    steps = run_case(Case("stiction:torque_step", CIRCLE, LINEAR),
                     base_contexts(dict.fromkeys(("x", "y"), STEPS)))
    assert steps.law == "stiction:torque_step"
    # Same law, other variant: the contour differs (um), so the variant did reach the law.
    assert abs(steps.max_um - thesis.max_um) > 0.1


def test_an_unknown_law_is_refused() -> None:
    with pytest.raises(ValueError, match="pid"):
        run_case(Case("pid", CIRCLE, LINEAR), base_contexts())
