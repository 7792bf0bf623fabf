"""The recorder's stop: what had already arrived goes into the bag (no ROS: fakes)."""

from __future__ import annotations

import time
from typing import Any

from cnc_tools.bags.record import drain_received


class _Sink:
    def __init__(self) -> None:
        self.counts = {"/cnc/joint_states": 0}


class _Executor:
    """Delivers ``backlog`` queued messages, ``per_spin`` at each spin, then none (or forever)."""

    def __init__(self, sink: _Sink, backlog: int, per_spin: int, *, endless: bool = False):
        self.sink, self.backlog, self.per_spin, self.endless = sink, backlog, per_spin, endless

    def spin_once(self, timeout_sec: float) -> None:
        taken = self.per_spin if self.endless else min(self.per_spin, self.backlog)
        self.backlog -= taken
        self.sink.counts["/cnc/joint_states"] += taken
        if not taken:
            time.sleep(timeout_sec)  # nothing pending: spin_once waits its timeout


def test_a_stopped_recorder_writes_its_backlog_then_stops() -> None:
    sink = _Sink()
    executor: Any = _Executor(sink, backlog=321, per_spin=7)
    start = time.monotonic()
    drain_received(executor, sink, quiet=0.1, longest=5.0)  # type: ignore[arg-type]
    assert sink.counts["/cnc/joint_states"] == 321  # every message that had arrived
    assert time.monotonic() - start < 2.0  # and then it stops: 0.1 s after the last one


def test_a_stop_during_a_live_run_still_ends() -> None:
    sink = _Sink()
    executor: Any = _Executor(sink, backlog=0, per_spin=1, endless=True)
    start = time.monotonic()
    drain_received(executor, sink, quiet=0.1, longest=0.3)  # type: ignore[arg-type]
    assert 0.3 <= time.monotonic() - start < 1.5
