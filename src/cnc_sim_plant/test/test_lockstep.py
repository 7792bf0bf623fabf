"""Lockstep bookkeeping (the command gate) and timing statistics of the plant."""

import math

import numpy as np
import pytest

from cnc_sim_plant.lockstep import CommandGate, TickStats


def test_gate_completes_only_with_every_axis() -> None:
    gate = CommandGate(("x", "y"))
    assert not gate.offer("x", 0, 1.0)
    assert gate.missing() == ["y"]
    assert not gate.offer("y", 1, 2.0)  # a command for another sample does not count
    assert gate.offer("y", 0, 2.0)
    assert gate.take() == [1.0, 2.0]
    assert gate.k == 1
    with pytest.raises(KeyError, match="unknown axis 'z'"):
        gate.offer("z", 1, 0.0)


def test_late_command_is_the_newest_but_completes_nothing() -> None:
    # Real time: the tick for sample 0 passed without y's command; it arrives during sample 1.
    gate = CommandGate(("x", "y"))
    gate.offer("x", 0, 1.0)
    assert gate.take_latest() == ([1.0, 0.0], ["y"], [])  # late; nothing older to go stale
    assert not gate.offer("y", 0, 2.0)  # late: sample 1 is not complete ...
    assert gate.missing() == ["x", "y"]
    assert gate.latest == {"x": 1.0, "y": 2.0}  # ... but the next tick applies it
    assert not gate.offer("y", 0, 9.0)  # a resend of the same sample changes nothing
    assert gate.latest["y"] == 2.0
    gate.offer("x", 1, 3.0)
    assert gate.take_latest() == ([3.0, 2.0], ["y"], [])  # one sample late, not stale
    assert not gate.offer("y", 1, 4.0)
    gate.offer("x", 2, 5.0)
    assert gate.take_latest() == ([5.0, 4.0], ["y"], [])  # a sample behind, every sample
    gate.offer("x", 3, 6.0)
    assert gate.take_latest() == ([6.0, 4.0], ["y"], ["y"])  # nothing new since sample 1


def test_tick_stats_against_numpy() -> None:
    stats = TickStats()
    periods = np.random.default_rng(1).integers(900_000, 1_100_000, 500)  # ns
    t = 0
    stats.tick(t)
    for p in periods:
        t += int(p)
        stats.tick(t)
    summary = stats.summary()
    assert summary.ticks == 500
    assert summary.period_mean_us == pytest.approx(periods.mean() / 1e3, rel=1e-12)
    assert summary.jitter_us == pytest.approx(periods.std() / 1e3, rel=1e-9)
    assert summary.period_max_us == pytest.approx(periods.max() / 1e3)
    assert math.isnan(TickStats().summary().period_mean_us)
