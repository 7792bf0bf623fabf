"""Switches scheduled for a common sample: the rules of one parameter call (no ROS)."""

import pytest

from cnc_axis_control.settings import node_specs
from cnc_axis_control.switching import AT_SAMPLE, NOW, ScheduledSwitch, due, request_problem


def test_the_node_declares_the_switch_sample_with_now_as_default() -> None:
    spec = node_specs()[AT_SAMPLE]
    assert spec.default == NOW
    assert spec.minimum == NOW
    assert not spec.read_only


@pytest.mark.parametrize("pending", [None, 500])
def test_a_call_for_now_is_taken_with_or_without_a_pending_switch(pending: int | None) -> None:
    assert request_problem("x", requested=NOW, pending=pending, newest=400) is None


def test_a_call_without_the_switch_sample_works_as_before() -> None:
    assert request_problem("x", requested=None, pending=None, newest=400) is None


def test_a_call_without_the_switch_sample_cannot_overtake_a_pending_switch() -> None:
    problem = request_problem("y", requested=None, pending=500, newest=400)
    assert problem is not None
    assert "axis y" in problem
    assert "scheduled for sample 500" in problem
    assert f"{AT_SAMPLE}={NOW}" in problem  # says how to cancel


@pytest.mark.parametrize("requested", [400, 399, 0])
def test_a_sample_the_axis_has_answered_is_refused_naming_both(requested: int) -> None:
    problem = request_problem("x", requested=requested, pending=None, newest=400)
    assert problem is not None
    assert f"{AT_SAMPLE}={requested}" in problem
    assert "sample 400" in problem


@pytest.mark.parametrize("pending", [None, 700])
def test_the_next_sample_or_later_can_be_scheduled(pending: int | None) -> None:
    assert request_problem("x", requested=401, pending=pending, newest=400) is None
    assert request_problem("x", requested=0, pending=pending, newest=-1) is None


def test_a_negative_sample_other_than_now_is_refused() -> None:
    problem = request_problem("x", requested=-2, pending=None, newest=-1)
    assert problem is not None
    assert "-2" in problem


def test_a_switch_is_due_at_its_sample_and_after_a_skipped_one() -> None:
    switch = ScheduledSwitch(500, "change")
    assert [due(switch, k) for k in (498, 499, 500, 503)] == [False, False, True, True]
    assert not due(None, 10**6)
