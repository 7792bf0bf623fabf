"""Benchmark (not a test): closed-loop sample rates against the ping-pong ceiling, in one run.

Prints the 2-axis lockstep closed-loop rate in isolated and composed mode (measured by the
contour monitor from the first to the last sample), the pure-core loop rate without ROS, and a
minimal two-process and one-process ping-pong round-trip rate, with the ratios. Targets
(the targets): isolated >= 2000 samples/s and composed >= 10000 samples/s (2x and 10x real time at
1 kHz), each at least half its ping-pong ceiling.
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.gains import matched_gains
from cnc_axis_control.laws.p import ProportionalLaw
from cnc_axis_control.model import AxisModel
from cnc_common.table_a2 import TABLE_A2
from cnc_interpolator.program_format import program_from_dict
from cnc_interpolator.trajectory import sample_program
from cnc_sim_plant.discrete import DiscreteAxis
from cnc_sim_plant.machine import Machine, MeasurementChain
from cnc_tools.benchmark.pingpong import measure_round_trips
from cnc_tools.jobs.job import run_scenario
from cnc_tools.launching.scenario import scenario_from_dict

__all__ = ["main"]

TARGETS = {"isolated": 2000.0, "composed": 10000.0}


def bench_program(samples: int) -> dict[str, object]:
    """A 45 deg line at 2000 mm/min whose run lasts about ``samples`` samples."""
    length = max(1.0, (samples / 1000.0 - 0.35) * 2000.0 / 60.0)
    end = length / math.sqrt(2.0)
    return {"feedrate": 2000.0, "acceleration": 1000.0, "settle_time": 0.3,
            "segments": [{"type": "line", "start": [0.0, 0.0], "end": [end, end]}]}


def core_rate(program: dict[str, object]) -> float:
    """Samples/s of the same closed loop without ROS (closed_loop.simulate)."""
    traj = sample_program(program_from_dict(program), dt=1e-3)
    models = {a: AxisModel.from_lists(v["b"], v["a"], 3, 1e-3) for a, v in TABLE_A2.items()}
    laws = {a: ProportionalLaw(k) for a, k in matched_gains(models).items()}
    machine = Machine({a: DiscreteAxis(v["b"], v["a"], 3) for a, v in TABLE_A2.items()},
                      chains=dict.fromkeys(TABLE_A2, MeasurementChain()), ts=1e-3)
    start = time.perf_counter()
    simulate(laws, machine, np.stack([traj.position, traj.velocity, traj.acceleration]))
    return traj.n_samples / (time.perf_counter() - start)


def graph_rate(program: dict[str, object], execution: str, out: Path) -> float:
    """Samples/s of the lockstep graph, as the contour monitor measured it."""
    scenario = scenario_from_dict({"name": f"bench-{execution}", "program": program})
    code, run_dir = run_scenario(scenario, out=out / execution, execution=execution,
                                 quiet=True)
    if code != 0:
        raise RuntimeError(f"{execution} graph run failed with exit code {code}")
    return float(json.loads((run_dir / "results.json").read_text())["wall_rate_samples_per_s"])


def main(*, samples: int = 5000, trips: int = 5000) -> int:
    """Run every measurement once and print the table; return 0."""
    program = bench_program(samples)
    with tempfile.TemporaryDirectory(prefix="cnc_bench_") as tmp:
        rates = {e: graph_rate(program, e, Path(tmp)) for e in ("isolated", "composed")}
    ceilings = {"isolated": measure_round_trips(trips, in_process=False),
                "composed": measure_round_trips(trips, in_process=True)}
    core = core_rate(program)
    print(f"benchmark: {samples} samples per closed-loop run, {trips} ping-pong round trips")
    print(f"{'measurement':<44}{'rate /s':>10}{'target':>9}{'vs ceiling':>12}")
    for execution in ("isolated", "composed"):
        ratio = rates[execution] / ceilings[execution]
        print(f"{'lockstep 2-axis loop, ' + execution:<44}{rates[execution]:>10.0f}"
              f"{TARGETS[execution]:>9.0f}{ratio:>12.2f}")
    print(f"{'ping-pong ceiling, 2 processes':<44}{ceilings['isolated']:>10.0f}")
    print(f"{'ping-pong ceiling, 1 process':<44}{ceilings['composed']:>10.0f}")
    print(f"{'pure core loop (no ROS)':<44}{core:>10.0f}")
    print(f"ratios: composed/isolated {rates['composed'] / rates['isolated']:.2f}, "
          f"core/composed {core / rates['composed']:.2f}")
    return 0
