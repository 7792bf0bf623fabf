"""A fault loses nothing: the run still writes its results, trace and bag up to the fault.

After a node dies (lockstep, SIGKILL) or an axis stalls (real time, SIGSTOP: the plant's
deadline-miss fault), the contour monitor, stopped by the launcher, writes results.json marked
faulted with the fault text and the samples up to the fault, and trace.npz; the recorder's bag
holds every sample the monitor saw; the job exits non-zero naming the fault and the files.
"""

from __future__ import annotations

import os
import signal
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
from graph_helpers import JobRun, node_pid, read_until, run_job, start_job

from cnc_tools.bags.read import read_run

pytestmark = pytest.mark.timing

if TYPE_CHECKING:
    from pathlib import Path

TS = 0.001
# A 60 mm line at 1000 mm/min: about 4 s of samples, long enough to fault mid-run.
LONG = {"feedrate": 1000.0, "acceleration": 1000.0, "settle_time": 0.3,
        "segments": [{"type": "line", "start": [0.0, 0.0], "end": [60.0, 0.0]}]}
RUNNING = "every axis answered sample 0, running"


def _fault_mid_run(scenario: dict[str, Any], run_dir: Path, node: str, sig: int) -> JobRun:
    """Start ``scenario``, send ``sig`` to ``node`` 0.5 s into the run; return the finished job."""
    start = time.monotonic()
    process = start_job(scenario, run_dir)
    head = read_until(process, RUNNING, timeout=60.0)
    time.sleep(0.5)
    os.kill(node_pid(run_dir, node), sig)
    output, _ = process.communicate(timeout=60.0)
    return JobRun(process.returncode, head + output, run_dir, time.monotonic() - start)


def _check_kept(run: JobRun, fault: str) -> dict[str, Any]:
    """The files and the output every faulted run must have; return the results."""
    assert run.code != 0, run.output
    results = run.results
    assert results["faulted"] is True
    assert fault in results["fault"]
    n = results["n_samples"]
    assert 0 < n < results["n_samples_expected"]  # cut short, with the samples up to the fault
    trace = run.trace()
    assert trace["measured"].shape == (n, 2)
    assert np.all(np.isfinite(trace["measured"]))
    assert results["overall"]["max_um"] >= 0.0
    for text in (f"job: the run faulted (exit code {run.code})", fault,
                 f"results (faulted: {n} of {results['n_samples_expected']} samples): "
                 f"{run.run_dir / 'results.json'}", f"trace: {run.run_dir / 'trace.npz'}",
                 f"fault log: {run.run_dir / 'faults.log'}"):
        assert text in run.output, f"{text!r} not in the output:\n{run.output}"
    return results


def test_a_killed_axis_keeps_results_trace_and_bag(tmp_path: Path) -> None:
    run = _fault_mid_run({"name": "kill", "program": LONG, "record": True,
                          "execution": "isolated"}, tmp_path / "run",
                         "axis_x", signal.SIGKILL)
    results = _check_kept(run, "launcher: node axis_x died (killed by SIGKILL)")
    assert f"bag: {run.run_dir / 'bag'}" in run.output
    recorded = read_run(run.run_dir / "bag")
    k = np.rint(recorded.stamp_ns * 1e-9 / TS).astype(int)
    n = results["n_samples"]
    # Every sample up to the fault, none missing, each once but sample 0 (the plant repeats it
    # until every axis answered); at least the monitor's samples.
    samples, first = np.unique(k, return_index=True)
    np.testing.assert_array_equal(samples, np.arange(samples.size))
    assert np.count_nonzero(k > 0) == samples.size - 1
    assert samples.size >= n
    names = [recorded.names[i] for i in first[:n]]
    positions = [recorded.position[i] for i in first[:n]]
    measured = np.array([[position[row.index(a)] for a in results["axes"]]
                         for row, position in zip(names, positions, strict=True)])
    np.testing.assert_allclose(run.trace()["measured"], measured, atol=1e-12)


def test_a_stalled_axis_in_real_time_keeps_results_naming_the_fault(tmp_path: Path) -> None:
    run = _fault_mid_run({"name": "stall", "program": LONG, "mode": "realtime"},
                         tmp_path / "run", "axis_y", signal.SIGSTOP)
    # The plant's own fault names the silent axis (deadline misses or its command timeout,
    # whichever trips first), then the launcher's line: both in the order they happened.
    results = _check_kept(run, "launcher: node plant died (exit code 1)")
    assert results["fault"].startswith("plant: fault:")
    assert "axis_y" in results["fault"].split(";")[0]
    print(f"stall: kept {results['n_samples']} of {results['n_samples_expected']} samples; "
          f"fault: {results['fault']}")


def test_a_trip_in_a_composed_run_keeps_results_naming_it(tmp_path: Path) -> None:
    # One process: the plant's trip ends the spin, and the runner lets the monitor, in the
    # same process, keep what it has (GraphNode.interrupted) with the trip as the reason.
    # Lockstep, so the trip is the same every run: x's law made unstable (plant gain x3).
    scenario = {"name": "trip", "program": LONG, "execution": "composed",
                "gains": {"x": 8.0, "y": 8.0},
                "machine": {"x.gain_scale": 3.0, "quantization": 0.0}}
    run = run_job(scenario, tmp_path / "run")
    results = _check_kept(run, "plant: trip: axis x following error")
    assert results["fault"].startswith("plant: trip: axis x following error")
