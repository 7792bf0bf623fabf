"""Helpers of the graph tests: they start the real node processes of the built workspace.

The graph tests must run inside a private network namespace with loopback only (scripts/test.sh
does ``unshare -n``), so DDS never leaves the process tree; they refuse to run otherwise.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.context import Context

if TYPE_CHECKING:
    from collections.abc import Iterator

ROOT = Path(__file__).resolve().parents[1]
CNC = ROOT / "scripts" / "cnc"


def _interfaces() -> list[str]:
    # /proc/self/net/dev shows this process's network namespace (sysfs shows the host's).
    lines = Path("/proc/self/net/dev").read_text().splitlines()[2:]
    return sorted(line.split(":")[0].strip() for line in lines)


@pytest.fixture(scope="session", autouse=True)
def isolated_network() -> None:
    """Refuse to start DDS participants outside a loopback-only namespace."""
    if _interfaces() != ["lo"] or os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        pytest.exit(f"graph tests need a loopback-only network namespace and "
                    f"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (interfaces: {_interfaces()}); "
                    "run scripts/test.sh", returncode=3)
    if not (ROOT / "install" / "cnc_sim_plant").is_dir():
        pytest.exit("the workspace is not built; run scripts/setup.sh", returncode=3)


@dataclass
class JobRun:
    """A finished ``cnc run``."""

    code: int
    output: str
    run_dir: Path
    elapsed: float

    @property
    def results(self) -> dict[str, Any]:
        return json.loads((self.run_dir / "results.json").read_text())

    def trace(self) -> dict[str, np.ndarray]:
        with np.load(self.run_dir / "trace.npz") as data:
            return {k: data[k] for k in data.files}


def write_scenario(path: Path, scenario: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(scenario))
    return path


#: SCHED_FIFO priority of the node processes of a real-time test run (the deployment's measure,
#: docs/deployment.md): without it any other load on the machine (another job, the package
#: tests' workers when run at the same time) stalls a real-time loop for tens of milliseconds
#: and trips its following-error limit. Below cyclictest's 90.
TEST_FIFO_PRIORITY = 60

#: Execution of the lockstep runs that do not choose one: composed (one process) takes about
#: 40 % less CPU than isolated and is bit-identical to it (test_graph_determinism). Tests that
#: signal a node's process, or observe the graph from a test-side node (which the plant does
#: not wait for: in one process the graph starts before the observer has matched), say
#: ``execution: isolated``; real-time runs keep the launcher's default (isolated).
TEST_EXECUTION = "composed"


def runs_in_real_time(scenario: dict[str, Any], extra: tuple[str, ...]) -> bool:
    """True when ``cnc run`` with ``scenario`` and the options ``extra`` runs on the wall clock."""
    if "--mode" in extra:
        return extra[extra.index("--mode") + 1] == "realtime"
    return scenario.get("mode") == "realtime" or bool(scenario.get("hal"))


def start_job(scenario: dict[str, Any], run_dir: Path, *extra: str) -> subprocess.Popen[str]:
    """Start ``cnc run`` of ``scenario`` in ``run_dir``; real time at SCHED_FIFO (see above).

    A scenario with its own ``realtime`` key keeps it (a test of the plain scheduler says so).
    A lockstep scenario without an ``execution`` key runs composed (see ``TEST_EXECUTION``).
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    if "execution" not in scenario and "--execution" not in extra and \
            not runs_in_real_time(scenario, extra):
        scenario = {**scenario, "execution": TEST_EXECUTION}
    if runs_in_real_time(scenario, extra) and "realtime" not in scenario:
        scenario = {**scenario, "realtime": {"fifo_priority": TEST_FIFO_PRIORITY}}
    path = write_scenario(run_dir / "scenario.yaml", scenario)
    return subprocess.Popen([str(CNC), "run", str(path), "--out", str(run_dir), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def run_job(
    scenario: dict[str, Any], run_dir: Path, *extra: str, timeout: float = 120.0
) -> JobRun:
    start = time.monotonic()
    process = start_job(scenario, run_dir, *extra)
    output = finish(process, timeout)
    return JobRun(process.returncode, output, run_dir, time.monotonic() - start)


def stop_job(process: subprocess.Popen[str]) -> str:
    """Kill a started job's whole session and return what it printed."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
    output, _ = process.communicate()
    return output


def finish(process: subprocess.Popen[str], timeout: float) -> str:
    """Wait for ``process`` (its session is killed after ``timeout`` s); return its output."""
    try:
        output, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        output = stop_job(process)
        pytest.fail(f"{process.args} did not finish within {timeout} s:\n{output}")
    return output


def processes_mentioning(text: str) -> list[int]:
    """PIDs of live processes whose command line contains ``text``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (entry / "stat").read_text().split()[2]
        except OSError:
            continue
        if text in cmdline and state != "Z" and int(entry.name) != os.getpid():
            pids.append(int(entry.name))
    return pids


def node_pid(run_dir: Path, node: str) -> int:
    """The PID of ``node``'s process in the run writing to ``run_dir`` (other runs may exist)."""
    pids = [p for p in processes_mentioning(f"__node:={node} ")
            if str(run_dir) in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")]
    assert len(pids) == 1, f"expected one process for {node}, found {pids}"
    return pids[0]


@pytest.fixture
def ros_context() -> Iterator[Any]:
    """A private rclpy context for test-side nodes (never a global init)."""
    context = Context()
    rclpy.init(context=context, args=[])
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def python() -> str:
    return sys.executable


def read_until(process: subprocess.Popen[str], text: str, timeout: float) -> str:
    """Read a process's output until a line contains ``text``; return what was read."""
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    assert process.stdout is not None
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return "".join(lines)
    pytest.fail(f"no line with {text!r} within {timeout} s:\n{''.join(lines)}")
