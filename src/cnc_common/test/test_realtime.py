"""The real-time options: validation, the environment round trip, and what apply_options does.

Applying changes the calling process, so it runs in a child process, which reports what the
kernel says afterwards (scheduler and affinity of every thread, locked memory, the collector).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from cnc_common.errors import ConfigError
from cnc_common.realtime import (
    GC_MODES,
    REALTIME_ENV,
    RealtimeOptions,
    from_environment,
    options_from_mapping,
    to_environment,
)


def test_no_mapping_means_no_measures() -> None:
    assert options_from_mapping(None).is_default()
    assert to_environment(RealtimeOptions()) == {}
    assert from_environment({}).is_default()


@pytest.mark.parametrize("mode", GC_MODES)
def test_options_round_trip_through_the_environment(mode: str) -> None:
    data = {"fifo_priority": {"plant": 80, "axis_x": 70}, "cpus": {"plant": [1, 0]},
            "gc": mode, "mlockall": True}
    options = options_from_mapping(data, cpu_count=2)
    assert from_environment(to_environment(options)) == options
    assert options.cpus["plant"] == (0, 1)
    assert options.priority_of(["plant", "axis_x"]) == 80  # a composed process: the highest
    assert options.priority_of(["interpolator"]) == 0
    assert options.cpus_of(["axis_x", "plant"]) == {0, 1}


def test_one_priority_applies_to_every_node() -> None:
    options = options_from_mapping({"fifo_priority": 42})
    assert options.priority_of(["anything"]) == 42


@pytest.mark.parametrize(("data", "words"), [
    ({"fifo": 80}, ["unknown realtime keys ['fifo']", "fifo_priority"]),
    ({"fifo_priority": 99}, ["realtime.fifo_priority=99", "0 (SCHED_OTHER) to 98"]),
    ({"fifo_priority": {"plant": -1}}, ["realtime.fifo_priority.plant=-1"]),
    ({"fifo_priority": True}, ["realtime.fifo_priority=True"]),
    ({"cpus": {"plant": [2]}}, ["realtime.cpus.plant: CPU 2", "0 to 1", "has 2 CPUs"]),
    ({"cpus": {"plant": []}}, ["realtime.cpus.plant=[]", "non-empty list"]),
    ({"cpus": [1]}, ["realtime.cpus=[1]", "mapping"]),
    ({"gc": "never"}, ["realtime.gc='never'", "default, freeze, off"]),
    ({"mlockall": "yes"}, ["realtime.mlockall='yes'", "true or false"]),
    ([1, 2], ["realtime=[1, 2]", "must be a mapping"]),
])
def test_bad_options_are_refused_naming_key_value_and_limit(data: object,
                                                            words: list[str]) -> None:
    with pytest.raises(ConfigError) as error:
        options_from_mapping(data, cpu_count=2)
    for word in words:
        assert word in str(error.value)


def test_a_malformed_environment_is_refused() -> None:
    with pytest.raises(ConfigError, match=REALTIME_ENV):
        from_environment({REALTIME_ENV: "{not json"})


_CHILD = """
import gc, json, os, sys
from pathlib import Path
from cnc_common.realtime import apply_options, from_environment
import threading, time
worker = threading.Thread(target=time.sleep, args=(2.0,), daemon=True)
worker.start()  # a thread that exists before: it must get the measures too
lines = apply_options(from_environment(), ["plant"], lambda line: print(line, file=sys.stderr))
tids = [int(p.name) for p in Path("/proc/self/task").iterdir()]
status = Path("/proc/self/status").read_text()
locked_kb = int(next(l for l in status.splitlines() if l.startswith("VmLck")).split()[1])
print(json.dumps({
    "lines": lines,
    "policies": [os.sched_getscheduler(t) for t in tids],
    "priorities": [os.sched_getparam(t).sched_priority for t in tids],
    "affinities": [sorted(os.sched_getaffinity(t)) for t in tids],
    "threads": len(tids), "locked_kb": locked_kb, "gc_enabled": gc.isenabled(),
    "frozen": gc.get_freeze_count(), "threshold": gc.get_threshold()[0]}))
"""


def _apply_in_child(options: dict[str, object]) -> dict[str, object]:
    env = {**os.environ, REALTIME_ENV: json.dumps(options)}
    done = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True,
                          text=True, check=True, timeout=60)
    result: dict[str, object] = json.loads(done.stdout)
    return result


def test_every_measure_is_applied_to_every_thread_or_refused_with_a_reason() -> None:
    cpu = min(os.sched_getaffinity(0))
    got = _apply_in_child({"fifo_priority": 1, "cpus": {"plant": [cpu]}, "gc": "off",
                           "mlockall": True})
    lines = got["lines"]
    assert isinstance(lines, list)
    assert len(lines) == 4
    fifo, affinity, lock, collector = lines
    assert got["threads"] == 2
    if "applied" in fifo:  # as root: what the kernel says now
        assert fifo == "SCHED_FIFO priority 1 applied to 2 threads"
        assert got["policies"] == [os.SCHED_FIFO] * 2
        assert got["priorities"] == [1, 1]
    else:
        assert fifo.startswith("SCHED_FIFO priority 1 refused (")
    assert affinity == f"CPU affinity [{cpu}] applied to 2 threads"
    assert got["affinities"] == [[cpu], [cpu]]
    if "applied" in lock:
        assert int(str(got["locked_kb"])) > 0
    else:
        assert lock.startswith("mlockall refused (")
    assert collector.startswith("gc: ")
    assert collector.endswith("collection disabled")
    assert got["gc_enabled"] is False
    assert int(str(got["frozen"])) > 0


def test_gc_freeze_keeps_the_collector_with_a_raised_threshold() -> None:
    got = _apply_in_child({"gc": "freeze"})
    assert got["gc_enabled"] is True
    assert got["threshold"] == 100_000
    assert got["policies"] == [os.SCHED_OTHER] * 2  # nothing else asked for, nothing done
