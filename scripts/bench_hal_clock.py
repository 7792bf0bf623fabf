#!/usr/bin/env python3
"""Benchmark of the plant's sample clock on the HAL machine: the servo thread against the wall.

Runs R10 circles at 1000 mm/min under matched P on config/hal/sim_machine.hal (HAL's own
components reproducing Table A.2), in real time at SCHED_FIFO, composed and isolated, once with
``hal.servo_clock`` true (the plant samples when the servo thread's count has advanced, its
timer locked half a period behind the thread) and once false (the plant's wall-clock timer
alone, free against the thread). The same circles in lockstep on the simulated plant are the
reference. It prints per run the p99 and max contour error, the plant's tick statistics, and
the ratio of each p99 to the lockstep p99 (within this one run of the script). Needs HAL
(``bash scripts/install_hal.sh``) and root (rtapi_app's threads go to SCHED_FIFO 90).

    source scripts/env.sh
    unshare -n bash -c 'ip link set lo up && exec "$@"' _ python scripts/bench_hal_clock.py
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from bench_realtime_laws import Run, run_once, tick_text

HAL = {"machine": "hal/sim_machine.hal", "nets": "hal/plant_nets.hal"}


def _row(label: str, run: Run, lockstep: Run) -> str:
    return (f"{label:34s} p99 {run.p99_um:8.3f} um ({run.p99_um / lockstep.p99_um:5.2f} x "
            f"lockstep)  max {run.max_um:8.3f} um{tick_text(run)}")


def main() -> int:
    """Run the lockstep reference and the four HAL runs; print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--circles", type=int, default=8, help="circles per run (default 8)")
    parser.add_argument("--fifo-priority", type=int, default=60,
                        help="SCHED_FIFO priority of the nodes (default 60)")
    args = parser.parse_args()
    failed = 0
    with tempfile.TemporaryDirectory(prefix="bench_hal_clock_") as tmp:
        lockstep = run_once("p", "lockstep", "composed", Path(tmp) / "lockstep",
                            fifo=args.fifo_priority, circles=args.circles)
        print(f"{'lockstep (simulated plant)':34s} p99 {lockstep.p99_um:8.3f} um  "
              f"max {lockstep.max_um:8.3f} um", flush=True)
        for execution in ("composed", "isolated"):
            for servo in (True, False):
                label = f"hal {execution}, {'servo clock' if servo else 'wall clock'}"
                extra = {"hal": HAL, "machine": {"hal.servo_clock": servo}}
                run = run_once("p", "realtime", execution,
                               Path(tmp) / f"{execution}_{servo}", fifo=args.fifo_priority,
                               circles=args.circles, extra=extra)
                print(_row(label, run, lockstep), flush=True)
                failed += run.code != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
