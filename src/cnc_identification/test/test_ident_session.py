"""The identification session (pure state machine) driven by a fake clock and a fake plant.

The plant here is an ideal one-sample lag, y(k) = r(k - 1), and the P law u = Kp (r - y);
the session is fed the samples the node would decode, in the node's order: joint_states of
sample k, then the command sample k of every axis. Every fault path the graph tests take
(a limit abort with the reference held, an identification error, a refused push) is here,
plus those the graph cannot provoke on purpose (lost samples, a second error report).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from cnc_identification import SafetyLimits
from cnc_identification.plan import ExperimentPlan, ExperimentSettings
from cnc_identification.session import (
    ENDING_MARGIN,
    PLANT_EXIT_WAIT,
    Action,
    Announce,
    AxisOutcome,
    Command,
    Exit,
    IdentificationSession,
    Identified,
    JointStates,
    Log,
    Phase,
    PublishModel,
    PushAnswered,
    RequestPush,
    Result,
    SendReference,
    SessionConfig,
    StartIdentification,
    Tick,
    WriteResults,
)

TS = 1e-3
SMALL = ExperimentSettings(length=100, settle=10, return_samples=20, tail=30)
START = (1.0, -2.0)
MODEL = {"method": "fcloe", "delay": 3, "r0": 0.5, "rn_max": 0.01, "a": [1.0, -0.5],
         "b": [0.1]}


@dataclass
class Rig:
    """The session with a fake clock, a fake plant and the log of everything it asked for."""

    session: IdentificationSession
    now: float = 0.0
    k: int = 5  # the plant starts at run sample 5 (not 0: the end is re-announced)
    y: list[float] = field(default_factory=lambda: list(START))
    sent: dict[int, np.ndarray] = field(default_factory=dict)
    actions: list[Action] = field(default_factory=list)
    offset: float = 0.0  # added to the measured position of axis 0 (a drifting axis)

    def feed(self, event: Any) -> tuple[Action, ...]:
        step = self.session.update(self.now, event)
        for action in step.actions:
            if isinstance(action, SendReference):
                for i, row in enumerate(action.positions):
                    self.sent[action.first + i] = row.copy()
        self.actions += step.actions
        return step.actions

    def sample(self, *, drop_command: bool = False, dt: float = TS) -> None:
        """One plant sample: joint_states, then the commands; then the clock advances."""
        measured = [self.y[0] + self.offset, self.y[1]]
        self.feed(JointStates(self.k, tuple(measured)))
        reference = self.sent[self.k]
        for column in range(2):
            if not drop_command:
                command = reference[column] - measured[column]
                self.feed(Command(column, self.k, float(command), measured[column]))
        self.y = [float(v) for v in reference]
        self.k += 1
        self.now += dt

    def run_until(self, phase: Phase, *, limit: int = 10000) -> None:
        for _ in range(limit):
            if self.session.phase is phase:
                return
            self.sample()
        raise AssertionError(f"phase {phase} not reached: {self.session.phase}")

    def of(self, kind: type) -> list[Any]:
        return [a for a in self.actions if isinstance(a, kind)]


def _rig(settings: ExperimentSettings = SMALL, *, push: bool = True) -> Rig:
    plan = ExperimentPlan(["x", "y"], ["x", "y"], settings)
    session = IdentificationSession(SessionConfig(axes=("x", "y"), plan=plan, lookahead=50,
                                                  hold_lookahead=100, push=push), chunk=25)
    rig = Rig(session)
    rig.actions += session.initial_actions()
    return rig


def test_the_planned_end_is_announced_first_and_again_at_the_start():
    rig = _rig()
    assert rig.of(Announce) == [Announce(rig.session.plan.planned_samples)]
    rig.sample()
    assert rig.session.phase is Phase.RUNNING
    assert rig.of(Announce)[-1] == Announce(5 + rig.session.plan.planned_samples)
    assert min(rig.sent) == 5
    assert max(rig.sent) >= 5 + 50 - 1  # lookahead ahead of y(k)


def test_a_clean_run_goes_through_every_phase_and_exits_without_fault():
    rig = _rig()
    rig.run_until(Phase.COMPUTING)
    [start] = rig.of(StartIdentification)
    assert [j.axis for j in start.jobs] == ["x", "y"]
    for job, column in zip(start.jobs, range(2), strict=True):
        window = rig.session.plan.window(job.axis)
        # The record is what the plant did over the PRBS window (the fake plant: r(k - 1)).
        ks = 5 + np.arange(window.start, window.stop)
        np.testing.assert_array_equal(job.y, [rig.sent[k - 1][column] for k in ks])
        np.testing.assert_allclose(job.r, START[column] + rig.session.plan.reference_of(job.axis))
    assert {a: s.status for a, s in rig.session.status.items()} == {
        "x": AxisOutcome.COMPUTING, "y": AxisOutcome.COMPUTING}
    for axis in ("x", "y"):
        actions = rig.feed(Identified(axis, {"model": MODEL}, None))
        assert PublishModel(axis, MODEL) in actions
        assert RequestPush(axis, MODEL) in actions
    assert rig.session.phase is Phase.COMPUTING  # the pushes are still open
    rig.feed(PushAnswered("x", "axis_x", True, ""))
    actions = rig.feed(PushAnswered("y", "axis_y", True, ""))
    assert WriteResults() in actions
    assert rig.session.phase is Phase.ENDING
    rig.run_until(Phase.ENDED)
    assert rig.k == rig.session.end  # every axis answered the last sample
    step = rig.session.update(rig.now, Tick(plant_gone=False))
    assert step.result is Result.WORKING  # the plant may still be leaving
    step = rig.session.update(rig.now + 0.1, Tick(plant_gone=True))
    assert step.result is Result.FINISHED
    assert Exit(None) in step.actions
    document = rig.session.document(time="now")
    assert document["ok"]
    assert document["abort"] is None
    assert document["axes"]["x"]["push"] == {"node": "axis_x", "accepted": True, "reason": ""}
    assert document["axes"]["y"]["return_error_mm"] == pytest.approx(0.0, abs=1e-12)
    assert rig.session.models() == {"x": MODEL, "y": MODEL}


def test_exit_waits_for_the_plant_at_most_the_exit_wait():
    rig = _rig(push=False)
    rig.run_until(Phase.COMPUTING)
    for axis in ("x", "y"):
        rig.feed(Identified(axis, {"model": MODEL}, None))
    rig.run_until(Phase.ENDED)
    ended = rig.now
    assert rig.session.update(ended + 0.9 * PLANT_EXIT_WAIT, Tick()).result is Result.WORKING
    step = rig.session.update(ended + 1.1 * PLANT_EXIT_WAIT, Tick())
    assert step.result is Result.FINISHED
    assert any(isinstance(a, Log) and "done after" in a.text for a in step.actions)
    assert rig.session.update(ended + 5.0, Tick()).actions == ()  # exits once


def test_while_computing_the_hold_is_sent_in_real_time_and_the_end_extended():
    rig = _rig(push=False)
    rig.run_until(Phase.COMPUTING)
    first_held, k_c = rig.session.published, rig.k - 1
    # A lockstep plant, much faster than real time, gets no more than the paced hold:
    # it waits for the reference at the pacing origin plus the hold lookahead.
    while rig.k < rig.session.published:
        rig.sample(dt=0.0)
    assert k_c + 100 <= rig.session.published <= k_c + 100 + 25  # + at most one chunk
    # 0.3 s of wall time later the hold has advanced in real time, up to the newest sample
    # seen plus the hold lookahead.
    rig.now += 0.3
    rig.feed(Tick())
    latest = rig.k - 1
    assert latest + 100 <= rig.session.published <= latest + 100 + 25
    # The announced end keeps ahead of the reference sent by the announce margin.
    assert rig.session.end > rig.session.published
    assert rig.of(Announce)[-1].n_samples == rig.session.end
    held = np.array([rig.sent[k] for k in range(first_held, rig.session.published)])
    np.testing.assert_array_equal(held, np.tile(START, (len(held), 1)))


def test_a_limit_aborts_holds_the_reference_and_skips_the_axes_not_run():
    settings = ExperimentSettings(length=100, settle=10, return_samples=20, tail=30,
                                  amplitude=0.1, limits=SafetyLimits(max_excursion=0.05))
    rig = _rig(settings)
    rig.run_until(Phase.ENDING)  # nothing complete to identify: computing ends at once
    abort = rig.session.abort
    assert abort is not None
    assert abort.axis == "x"
    assert abort.reason == "travel_limit"
    assert 0 < abort.hold_from - abort.sample <= 50 + 25  # lookahead + one chunk
    assert "not run: axis y" in abort.message
    assert rig.session.status["x"].status is AxisOutcome.ABORTED
    assert rig.session.status["y"].status is AxisOutcome.SKIPPED
    assert rig.of(StartIdentification) == []  # nothing complete to identify
    assert rig.session.phase is Phase.ENDING
    assert rig.session.end == abort.hold_from + settings.return_samples  # the shortened run
    rig.run_until(Phase.ENDED)
    held = [rig.sent[k] for k in range(abort.hold_from, rig.session.end)]
    np.testing.assert_array_equal(held, np.tile(rig.sent[abort.hold_from - 1], (len(held), 1)))
    step = rig.session.update(rig.now, Tick(plant_gone=True))
    [exit_action] = [a for a in step.actions if isinstance(a, Exit)]
    assert exit_action.fault == f"identification: {abort.message}"
    assert rig.session.document(time="t")["abort"]["hold_from"] == abort.hold_from


def test_moving_before_the_prbs_aborts_as_a_standstill_violation():
    rig = _rig()
    rig.offset = 0.01  # axis x drifts 10 um away from its start (tolerance 5 um)
    rig.sample()
    rig.sample()
    abort = rig.session.abort
    assert abort is not None
    assert abort.axis == "x"
    assert "standstill of axis x before the PRBS" in abort.message


def test_an_identification_error_is_the_node_fault():
    rig = _rig()
    rig.run_until(Phase.COMPUTING)
    rig.feed(Identified("x", None, "span of the output variation too small"))
    rig.feed(Identified("x", None, "internal error: second report"))  # ignored
    rig.feed(Identified("y", {"model": MODEL}, None))
    rig.feed(PushAnswered("y", "axis_y", True, ""))
    assert rig.session.phase is Phase.ENDING
    assert rig.session.status["x"].status is AxisOutcome.FAILED
    assert rig.session.fault() == "identification: axis x: span of the output variation too small"
    assert rig.session.models() == {"y": MODEL}


def test_a_refused_push_is_reported_with_its_reason():
    rig = _rig()
    rig.run_until(Phase.COMPUTING)
    for axis in ("x", "y"):
        rig.feed(Identified(axis, {"model": MODEL}, None))
    rig.feed(PushAnswered("x", "axis_x", False, "model.a: unstable"))
    rig.feed(PushAnswered("y", "axis_y", True, ""))
    assert rig.session.status["x"].push is not None
    assert rig.session.fault() == (
        "identification: axis x: pushing the model into axis_x failed: model.a: unstable")
    assert rig.session.status["x"].status is AxisOutcome.IDENTIFIED


def test_lost_samples_fail_the_axis_after_the_last_window():
    rig = _rig()
    rig.sample()
    rig.sample(drop_command=True)  # during x's settle phase: outside every record
    for _ in range(20):
        rig.sample()
    rig.sample(drop_command=True)  # inside x's PRBS window
    rig.run_until(Phase.COMPUTING)
    assert rig.session.status["x"].status is AxisOutcome.FAILED
    # u(k) of one PRBS sample of x is missing (the settle-phase sample is not recorded).
    assert rig.session.status["x"].error == "axis x: 1 samples of u or y never arrived"
    [start] = rig.of(StartIdentification)
    assert [j.axis for j in start.jobs] == ["y"]
    assert rig.k - 1 - 5 == rig.session.plan.experiment_end  # given up right after the end


def test_the_run_ends_the_ending_margin_after_the_models():
    rig = _rig(push=False)
    rig.run_until(Phase.COMPUTING)
    for _ in range(300):  # a long identification: the hold runs past the planned end
        rig.sample()
    rig.feed(Identified("x", {"model": MODEL}, None))
    published = rig.session.published
    assert published + ENDING_MARGIN < rig.session.end
    rig.feed(Identified("y", {"model": MODEL}, None))
    assert rig.session.end == published + ENDING_MARGIN
    assert rig.of(Announce)[-1] == Announce(published + ENDING_MARGIN)
    rig.run_until(Phase.ENDED)
    assert rig.k == published + ENDING_MARGIN


def test_a_model_whose_band_is_unsafe_is_not_pushed():
    plan = ExperimentPlan(["x", "y"], ["x", "y"], SMALL)
    refused = {"x": "the model at +3 sigma along the direction of a2 has an unstable A1"}
    session = IdentificationSession(SessionConfig(
        axes=("x", "y"), plan=plan, lookahead=50, hold_lookahead=100, push=True,
        push_check=lambda axis, _summary: refused.get(axis)), chunk=25)
    rig = Rig(session)
    rig.run_until(Phase.COMPUTING)
    spread = {"theta": [0.1]}
    actions = rig.feed(Identified("x", {"model": MODEL, "uncertainty": spread}, None))
    assert PublishModel("x", MODEL | {"uncertainty": spread}) in actions  # published anyway
    assert not any(isinstance(a, RequestPush) for a in actions)
    assert rig.session.status["x"].error == f"axis x: model not pushed: {refused['x']}"
    assert RequestPush("y", MODEL) in rig.feed(Identified("y", {"model": MODEL}, None))


def test_the_noise_is_measured_at_standstill_before_each_prbs():
    rig = _rig()
    noise = np.random.default_rng(7).normal(0.0, 2e-4, 100)  # mm (seeded)
    window = rig.session.plan.window("x")
    seen = []
    for i in range(window.start + 1):
        rig.offset = float(noise[i])
        if window.settle <= i < window.start:
            seen.append(rig.y[0] + rig.offset)  # what the session measures at plan sample i
        rig.sample()
    rig.offset = 0.0
    status = rig.session.status["x"]
    assert status.standstill_noise_mm == pytest.approx(float(np.std(seen, ddof=1)), rel=1e-12)
    assert any("axis x: noise at standstill" in a.text for a in rig.of(Log))
    rig.run_until(Phase.COMPUTING)
    document = rig.session.document(time="now")
    assert document["axes"]["x"]["standstill_noise_mm"] == status.standstill_noise_mm
    assert document["axes"]["y"]["standstill_noise_mm"] == pytest.approx(0.0, abs=1e-15)
