#!/usr/bin/env python3
"""Benchmark of every law in real time against lockstep: 8 R10 circles at 1000 mm/min.

For each law it runs the program three times with ``cnc run``: in lockstep (the reference), and
in real time composed and isolated, the real-time runs at SCHED_FIFO (``--fifo-priority``). It
prints, per run, the p99 and max contour error over the whole run, the plant's tick statistics
(p99 and max period, deadline misses), and for the real-time runs the acceptance figures of the
real-time issue: p99 against 2 x (lockstep p99) + 1 µm, and the max against the stall bound
(v t_stall)^2 / 2R of the largest tick period (the path a stalled axis cuts across the circle).
Ratios are taken within this one run of the script (machines differ 2x in speed).

Run it in a private network namespace (DDS stays inside it)::

    source scripts/env.sh
    unshare -n bash -c 'ip link set lo up && exec "$@"' _ python scripts/bench_realtime_laws.py
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cnc_axis_control.registry import law_names
from cnc_tools.benchmark.rtcheck import circles_program, parse_plant_timing

if TYPE_CHECKING:
    from collections.abc import Mapping

ROOT = Path(__file__).resolve().parents[1]
CNC = ROOT / "scripts" / "cnc"
RADIUS_MM = 10.0
FEED_MM_S = 1000.0 / 60.0
TS_US = 1000.0


@dataclass(frozen=True)
class Run:
    """One run's figures (``code``: the job's exit code)."""

    code: int
    p99_um: float
    max_um: float
    tick_p99_us: float | None
    tick_max_us: float | None
    misses: int | None


def run_once(law: str, mode: str, execution: str, out: Path, *, fifo: int,
             circles: int, extra: Mapping[str, object] | None = None) -> Run:
    """Run the circles under ``law`` in ``mode`` / ``execution``; return the run's figures.

    ``extra``: further scenario keys (a HAL machine, plant parameters).
    """
    scenario: dict[str, object] = {"name": f"{law}_{mode}_{execution}", "controller": law,
                                   "mode": mode, "execution": execution,
                                   "program": circles_program(circles), **(extra or {})}
    if mode == "realtime" and fifo:
        scenario["realtime"] = {"fifo_priority": fifo}
    out.mkdir(parents=True)
    path = out / "scenario.yaml"
    path.write_text(json.dumps(scenario))
    job = subprocess.run([str(CNC), "run", str(path), "--out", str(out / "run")],
                         capture_output=True, text=True, check=False)
    tick = parse_plant_timing(job.stdout + job.stderr)
    trace = out / "run" / "trace.npz"
    if not trace.exists():
        return Run(job.returncode, float("nan"), float("nan"), None, None, None)
    with np.load(trace) as data:
        error = data["contour_error_um"][np.isfinite(data["contour_error_um"])]
    return Run(job.returncode, float(np.percentile(error, 99)), float(error.max()),
               None if tick is None else tick.p99_us, None if tick is None else tick.max_us,
               None if tick is None else tick.misses)


def stall_bound_um(tick_max_us: float | None) -> float:
    """The chord deviation (v t)^2 / 2R of the longest tick, beyond one period, in µm."""
    if tick_max_us is None:
        return float("nan")
    stall_s = max(0.0, tick_max_us - TS_US) * 1e-6
    return (FEED_MM_S * stall_s) ** 2 / (2.0 * RADIUS_MM) * 1000.0


def tick_text(run: Run) -> str:
    """Return the run's tick statistics and, when it failed, its exit code, for a table row."""
    tick = ("" if run.tick_p99_us is None else
            f"  tick p99 {run.tick_p99_us:7.0f} us max {run.tick_max_us:8.0f} us "
            f"misses {run.misses}")
    return tick + ("" if run.code == 0 else f"  EXIT {run.code}")


def _row(law: str, label: str, run: Run, lockstep: Run | None) -> str:
    verdict = ""
    if lockstep is not None:
        limit = 2.0 * lockstep.p99_um + 1.0
        bound = 10.0 + stall_bound_um(run.tick_max_us)
        verdict = (f"  p99 {'<=' if run.p99_um <= limit else '>'} {limit:.3f}"
                   f"  max {'<=' if run.max_um <= bound else '>'} 10 + stall bound "
                   f"{bound - 10.0:.3f}")
    return (f"{law:12s} {label:20s} p99 {run.p99_um:8.3f} um  max {run.max_um:8.3f} um"
            f"{verdict}{tick_text(run)}")


def main() -> int:
    """Run every law (or the chosen ones) and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--laws", nargs="+", default=list(law_names()), choices=law_names(),
                        help="laws to run (default: all)")
    parser.add_argument("--circles", type=int, default=8, help="circles per run (default 8)")
    parser.add_argument("--fifo-priority", type=int, default=60,
                        help="SCHED_FIFO priority of the real-time runs' nodes (0: the plain "
                        "scheduler; default 60)")
    args = parser.parse_args()
    failed = 0
    with tempfile.TemporaryDirectory(prefix="bench_rt_laws_") as tmp:
        for law in args.laws:
            lockstep = run_once(law, "lockstep", "composed", Path(tmp) / law / "lockstep",
                                fifo=args.fifo_priority, circles=args.circles)
            print(_row(law, "lockstep", lockstep, None), flush=True)
            for execution in ("composed", "isolated"):
                run = run_once(law, "realtime", execution, Path(tmp) / law / execution,
                               fifo=args.fifo_priority, circles=args.circles)
                print(_row(law, f"realtime {execution}", run, lockstep), flush=True)
                failed += run.code != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
