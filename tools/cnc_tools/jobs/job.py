"""The main job: run a scenario on the graph, print the contour-error summary, keep the results.

``cnc run [SCENARIO.yaml]`` builds the params file, launches the graph (the simulated machine,
one axis node per axis, the interpolator and the contour monitor), waits for the run to end and
prints per segment the max, RMS and mean |contour error| (µm) and the steady-state axial
following errors (µm). The results JSON, the trace and the params file stay in
``results/<name>-<time>/``. A scenario with ``record: true`` (or ``cnc run --record``) also
records the run into ``<run dir>/bag`` and writes its report into ``<run dir>/report``
(:mod:`cnc_tools.jobs.recording`). A scenario with a ``hal`` machine runs on LinuxCNC HAL: the
machine is loaded before the graph starts and HAL is cleared when it ends
(:mod:`cnc_tools.launching.hal_session`). The scenario's network setting (or the environment's)
picks the Fast DDS profile, written into the run directory; ``nodes`` starts only part of the
graph, the rest running on another host (docs/deployment.md). A run that faults still keeps
its results and trace up to the fault (marked ``faulted``), its bag and its fault log
(``faults.log``); the job prints the fault, the partial summary and where the files are, and
exits non-zero.
"""

from __future__ import annotations

import dataclasses
import json
import time
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING

from cnc_common.dds_profile import write_profile
from cnc_common.faults import read_faults
from cnc_common.realtime import to_environment
from cnc_tools.bags.read import BagError
from cnc_tools.jobs.recording import Recording, start_recording, write_job_report
from cnc_tools.launching.hal_session import hal_session
from cnc_tools.launching.launcher import FAULT_LOG, Graph, launch, subset
from cnc_tools.launching.scenario import Scenario, build_graph, node_parameters, write_params_file
from cnc_tools.launching.workspace import ROOT
from cnc_tools.summary import format_summary

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["run_scenario"]


def _launch_recorded(graph: Graph, execution: str, run_dir: Path) -> tuple[int, Recording]:
    recording = start_recording(run_dir)
    try:
        recording.wait_ready()
        code = launch(graph, execution=execution, workdir=run_dir)
    finally:
        stopped = recording.stop()
    if stopped != 0:
        print(f"job: the recorder ended with exit code {stopped} (see {recording.log})")
    return code, recording


def _report_recording(recording: Recording, run_dir: Path, settle_time: float) -> int:
    print(f"bag: {recording.bag}")
    try:
        paths = write_job_report(recording.bag, run_dir / "report", settle_time=settle_time)
    except BagError as error:
        print(f"job: no report: {error}")
        return 1
    print(f"report: {paths[0].parent} ({', '.join(p.name for p in paths)})")
    return 0


def _machine_side(scenario: Scenario, run_dir: Path) -> AbstractContextManager[str | None]:
    """The HAL machine around the graph (hal_session), or nothing for the simulation."""
    if not scenario.hal_machine:
        return nullcontext()
    print(f"job: loading HAL machine {scenario.hal_machine} (log {run_dir / 'hal.log'})")
    return hal_session(Path(scenario.hal_machine), run_dir / "hal.log")


def _network_graph(graph: Graph, scenario: Scenario, run_dir: Path,
                   nodes: Sequence[str] | None) -> Graph:
    """The graph (or its ``nodes``) with the environment of the scenario's network setting.

    The localhost setting keeps today's environment (the shipped loopback profile, or the
    caller's own FASTRTPS_DEFAULT_PROFILES_FILE) and only passes a non-default domain id.
    """
    network = scenario.network
    if network.mode == "localhost":
        env = {"ROS_DOMAIN_ID": str(network.domain_id)} if network.domain_id else {}
    else:
        env = write_profile(network, run_dir)
    env |= to_environment(scenario.realtime)
    graph = dataclasses.replace(graph, extra_env={**graph.extra_env, **env})
    return graph if nodes is None else subset(graph, nodes)


def _print_fault(code: int, run_dir: Path, recording: Recording | None, *, quiet: bool) -> None:
    """Print what a faulted run kept: the fault, the partial summary, the files' paths."""
    faults = read_faults(run_dir / FAULT_LOG)
    what = "was interrupted" if code == 130 else "faulted"
    print(f"job: the run {what} (exit code {code}): {'; '.join(faults) or 'no fault logged'}")
    results = run_dir / "results.json"
    if not results.is_file():
        print(f"job: no results file {results} (the monitor had no samples, or did not run)")
    else:
        data = json.loads(results.read_text())
        if not quiet and data.get("kind") != "experiment" and data.get("n_samples"):
            print(format_summary(data))
        print(f"results (faulted: {data.get('n_samples', 0)} of "
              f"{data.get('n_samples_expected', '?')} samples): {results}")
        if data.get("trace_file"):
            print(f"trace: {data['trace_file']}")
    if recording is not None:
        print(f"bag: {recording.bag} (every message received up to the fault)")
    if faults:
        print(f"fault log: {run_dir / FAULT_LOG}")


def run_scenario(scenario: Scenario, *, out: Path | None = None, execution: str | None = None,
                 quiet: bool = False, record: bool | None = None,
                 nodes: Sequence[str] | None = None) -> tuple[int, Path]:
    """Run ``scenario`` and return (exit code, run directory); ``quiet`` skips the summary.

    ``record`` (None: the scenario's ``record``) also records the run into <run dir>/bag and
    writes the report into <run dir>/report. ``nodes`` (None: all) starts only those nodes;
    without the contour monitor among them there is no results file to expect.

    Raises:
        ValueError: a name in ``nodes`` is not a node of the graph.
    """
    if record is not None:
        scenario = dataclasses.replace(scenario, record=record)
    run_dir = out or ROOT / "results" / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir.mkdir(parents=True, exist_ok=True)
    params = node_parameters(scenario, run_dir)
    params_file = write_params_file(params, run_dir / "params.yaml")
    graph = _network_graph(build_graph(params, params_file), scenario, run_dir, nodes)
    if nodes is not None and "contour_monitor" not in nodes:
        quiet = True  # the monitor runs elsewhere: its host prints the summary
    recording = None
    with _machine_side(scenario, run_dir) as hal_note:
        if hal_note:
            print(f"job: {hal_note}")
        if scenario.record:
            code, recording = _launch_recorded(graph, execution or scenario.execution, run_dir)
        else:
            code = launch(graph, execution=execution or scenario.execution, workdir=run_dir)
    if nodes is not None and "contour_monitor" not in nodes:
        print(f"job: nodes {', '.join(nodes)} ended with exit code {code}")
        return code, run_dir
    if code != 0:
        _print_fault(code, run_dir, recording, quiet=quiet)
        return code, run_dir
    return _print_outcome(run_dir, recording, scenario.settle_time, quiet=quiet), run_dir


def _print_outcome(run_dir: Path, recording: Recording | None, settle_time: float, *,
                   quiet: bool) -> int:
    """Print a clean run's summary and files (the bag's report too); return the exit code."""
    results = run_dir / "results.json"
    if not results.is_file():
        print(f"job: the graph ended but wrote no results file {results}")
        return 1
    data = json.loads(results.read_text())
    if not quiet:
        if data.get("kind") == "experiment":
            print(f"experiment: {data['n_samples']} samples recorded in {data['trace_file']}")
        else:
            print(format_summary(data))
        print(f"results: {results}")
    if recording is None:
        return 0
    if data.get("kind") == "experiment":
        print(f"bag: {recording.bag} (a raw-reference experiment: no report)")
        return 0
    return _report_recording(recording, run_dir, settle_time)
