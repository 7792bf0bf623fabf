"""Experiments on the running graph: the tuning procedures of the thesis on the machine itself.

:class:`GraphExperiment` implements :class:`cnc_axis_control.procedures.Experiment` by
running the ROS graph (plant, axis nodes, interpolator streaming a raw reference, monitor
recording positions and commands), so :func:`~cnc_axis_control.procedures.match_gains`,
:func:`~cnc_axis_control.procedures.measure_breakaway`,
:func:`~cnc_axis_control.procedures.calibrate_u_max` and
:func:`~cnc_axis_control.procedures.measure_feedforward_coefficient` measure whatever plant the
graph runs (simulated, or driver-backed later) instead of a model of it. ``cnc tune`` runs them
all and writes the tuned axis parameters as a params file.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from cnc_axis_control.laws.feedforward import achievable_angular_velocity
from cnc_axis_control.model import AxisModel
from cnc_axis_control.procedures import (
    Measurement,
    calibrate_u_max,
    match_gains,
    measure_breakaway,
    measure_feedforward_coefficient,
)
from cnc_tools.jobs.job import run_scenario
from cnc_tools.launching.scenario import CONFIG, QuotingDumper, node_parameters, scenario_from_dict

if TYPE_CHECKING:
    from collections.abc import Mapping
    from pathlib import Path

__all__ = ["ExperimentError", "GraphExperiment", "tune"]


RADIUS_MM = 10.0  # the standard test circle
TOLERANCE_MM = 0.001  # one BLU


class ExperimentError(RuntimeError):
    """A graph run of an experiment failed."""


class GraphExperiment:
    """Runs references through the ROS graph; one graph run per call of :meth:`run`."""

    def __init__(self, workdir: Path, *, machine: Mapping[str, Any] | None = None,
                 execution: str = "composed") -> None:
        """Run experiments in ``workdir`` on the machine of config/ with ``machine`` overrides."""
        self.workdir = workdir
        self.machine = dict(machine or {})
        self.execution = execution
        self._count = itertools.count()
        probe = node_parameters(scenario_from_dict({"machine": self.machine}), workdir)
        self._axes = tuple(str(a) for a in probe["plant"]["axes"])
        self._ts = float(probe["plant"]["ts"])

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Axes in reference order."""
        return self._axes

    @property
    def ts(self) -> float:
        """Sample time, s."""
        return self._ts

    def run(self, controller: str, params: Mapping[str, Mapping[str, object]],
            reference: np.ndarray) -> Measurement:
        """Run ``reference`` (3, N, axes) under ``controller`` with per-axis ``params``.

        Raises:
            ExperimentError: the graph run failed.
        """
        run_dir = self.workdir / f"run{next(self._count):03d}-{controller}"
        run_dir.mkdir(parents=True, exist_ok=True)
        path = run_dir / "reference.npz"
        np.savez(path, position=reference[0], velocity=reference[1],
                 acceleration=reference[2])
        axis = {a: {k: _plain(v) for k, v in params.get(a, {}).items()} for a in self._axes}
        scenario = scenario_from_dict({"name": run_dir.name, "reference": str(path),
                                       "controller": controller, "machine": self.machine,
                                       "axis": axis})
        code, out = run_scenario(scenario, out=run_dir, execution=self.execution, quiet=True)
        if code != 0:
            raise ExperimentError(f"graph run {out} failed with exit code {code}")
        with np.load(out / "trace.npz") as trace:
            return Measurement(reference, trace["measured"], trace["command"])


def _plain(value: object) -> object:
    return float(value) if isinstance(value, np.floating) else value


def tune(experiment: GraphExperiment, *, loop_gain: float = 100.0,
         friction: bool = True) -> dict[str, dict[str, float]]:
    """Run every tuning procedure on the graph; return the tuned parameters per axis."""
    start = node_parameters(scenario_from_dict({"machine": experiment.machine}),
                            experiment.workdir)
    kp0 = {a: float(start[f"axis_{a}"]["kp"]) for a in experiment.axis_names}
    matched = match_gains(experiment, kp0, loop_gain=loop_gain)
    print(f"tune: matched kp {matched.kp} V/mm after {matched.iterations} ramp runs, "
          f"K = {matched.loop_gain} 1/s")
    models = _models(start, experiment)
    for axis, model in models.items():  # §4.5.1: how fast a circle may go under plain P
        omega = achievable_angular_velocity(model, matched.kp[axis], RADIUS_MM, TOLERANCE_MM)
        print(f"tune: axis {axis}: a {RADIUS_MM} mm circle keeps its radial error within "
              f"{TOLERANCE_MM * 1e3:.1f} um up to {omega:.3f} rad/s "
              f"({omega * RADIUS_MM * 60.0:.0f} mm/min) under matched P")
    feedforward = measure_feedforward_coefficient(experiment, matched.kp)
    print(f"tune: feedforward coefficient {feedforward.coefficient} s^2")
    tuned = {a: {"kp": matched.kp[a], "feedforward.coefficient": feedforward.coefficient[a]}
             for a in experiment.axis_names}
    if friction:
        breakaway = measure_breakaway(experiment, matched.kp)
        u_max = calibrate_u_max(experiment, matched.kp, models, breakaway.d_b)
        print(f"tune: breakaway d_b {breakaway.d_b} mm, stiction u_max {u_max} V")
        for a in experiment.axis_names:
            tuned[a] |= {"stiction.d_b": breakaway.d_b[a], "stiction.u_max": u_max[a]}
    return tuned


def _models(params: Mapping[str, Mapping[str, Any]], experiment: GraphExperiment
            ) -> dict[str, AxisModel]:
    return {a: AxisModel.from_parameters(params[f"axis_{a}"], experiment.ts)
            for a in experiment.axis_names}


def write_tuned(tuned: Mapping[str, Mapping[str, float]], path: Path) -> Path:
    """Write the tuned axis parameters as a params file for the axis nodes."""
    doc = {f"axis_{a}": {"ros__parameters": {k: float(v) for k, v in p.items()}}
           for a, p in tuned.items()}
    path.write_text(f"# Tuned on the running graph by `cnc tune` (machine: {CONFIG}).\n"
                    + yaml.dump(doc, Dumper=QuotingDumper, sort_keys=False))
    return path
