"""The main job: run a scenario on the graph, print the contour-error summary, keep the results.

``cnc run [SCENARIO.yaml]`` builds the params file, launches the graph (the simulated machine,
one axis node per axis, the interpolator and the contour monitor), waits for the run to end and
prints per segment the max, RMS and mean |contour error| (µm) and the steady-state axial
following errors (µm). The results JSON, the trace and the params file stay in
``results/<name>-<time>/``. A scenario with ``record: true`` (or ``cnc run --record``) also
records the run into ``<run dir>/bag`` and writes its report into ``<run dir>/report``
(:mod:`cnc_tools.job_recording`). A scenario with a ``hal`` machine runs on LinuxCNC HAL: the
machine is loaded before the graph starts and HAL is cleared when it ends
(:mod:`cnc_tools.hal_session`).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import Any

from cnc_tools.bag_read import BagError
from cnc_tools.hal_session import hal_session
from cnc_tools.job_recording import Recording, start_recording, write_job_report
from cnc_tools.launcher import Graph, launch
from cnc_tools.scenario import Scenario, build_graph, node_parameters, write_params_file
from cnc_tools.workspace import ROOT

__all__ = ["format_summary", "run_scenario"]


def _fmt(value: float | None, width: int = 9, digits: int = 3) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:{width}.{digits}f}"


def format_summary(results: Mapping[str, Any]) -> str:
    """Return the per-segment table of a results file's content."""
    axes = results["axes"]
    head = (f"{'segment':<10}{'samples':>8}{'max':>9}{'rms':>9}{'mean|e|':>9}{'ss max':>9}"
            + "".join(f"{'ss e_' + a:>10}" for a in axes))
    lines = [f"scenario {results.get('scenario', '')}: contour error in um "
             "(ss = steady state; e_axis = following error ref - meas)", head]
    for seg in results["segments"]:
        label = f"{seg['index']}:{seg['kind']}" if seg["index"] >= 0 else "end hold"
        lines.append(f"{label:<10}{seg['samples']:>8}{_fmt(seg['max_um'])}{_fmt(seg['rms_um'])}"
                     f"{_fmt(seg['mean_abs_um'])}{_fmt(seg['steady_max_um'])}"
                     + "".join(_fmt(v, 10) for v in seg["steady_following_um"]))
    total = results["overall"]
    lines.append(f"{'overall':<10}{results['n_samples']:>8}{_fmt(total['max_um'])}"
                 f"{_fmt(total['rms_um'])}{_fmt(total['mean_abs_um'])}")
    return "\n".join(lines)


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


def _machine_side(scenario: Scenario, run_dir: Path) -> AbstractContextManager[None]:
    """The HAL machine around the graph (hal_session), or nothing for the simulation."""
    if not scenario.hal_machine:
        return nullcontext()
    print(f"job: loading HAL machine {scenario.hal_machine} (log {run_dir / 'hal.log'})")
    return hal_session(Path(scenario.hal_machine), run_dir / "hal.log")


def run_scenario(scenario: Scenario, *, out: Path | None = None, execution: str | None = None,
                 quiet: bool = False, record: bool | None = None) -> tuple[int, Path]:
    """Run ``scenario`` and return (exit code, run directory); ``quiet`` skips the summary.

    ``record`` (None: the scenario's ``record``) also records the run into <run dir>/bag and
    writes the report into <run dir>/report.
    """
    if record is not None:
        scenario = dataclasses.replace(scenario, record=record)
    run_dir = out or ROOT / "results" / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir.mkdir(parents=True, exist_ok=True)
    params = node_parameters(scenario, run_dir)
    params_file = write_params_file(params, run_dir / "params.yaml")
    graph = build_graph(params, params_file)
    recording = None
    with _machine_side(scenario, run_dir):
        if scenario.record:
            code, recording = _launch_recorded(graph, execution or scenario.execution, run_dir)
        else:
            code = launch(graph, execution=execution or scenario.execution, workdir=run_dir)
    results = run_dir / "results.json"
    if code == 0 and not results.is_file():
        print(f"job: the graph ended but wrote no results file {results}")
        code = 1
    if code == 0 and not quiet:
        data = json.loads(results.read_text())
        if data.get("kind") == "experiment":
            print(f"experiment: {data['n_samples']} samples recorded in {data['trace_file']}")
        else:
            print(format_summary(data))
        print(f"results: {results}")
    if code == 0 and recording is not None:
        data = json.loads(results.read_text())
        if data.get("kind") == "experiment":
            print(f"bag: {recording.bag} (a raw-reference experiment: no report)")
        else:
            code = _report_recording(recording, run_dir, scenario.settle_time)
    return code, run_dir
