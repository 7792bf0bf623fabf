#!/usr/bin/env python3
"""Benchmark: parameter calls from new processes against the per-sample path.

Runs the 8-circle real-time scenario (R10, 1000 mm/min, sim backend, 1 µm encoder; the program
of config/scenarios/hal_sim_circles_30s.yaml without HAL) in pairs, back to back: once quiet,
once while ``--calls`` parameter calls (``cnc param get``, ``set``, ``list``, each a new
process that must discover the graph first) are fired at the axis nodes, one started every
``--every`` seconds from ``--start`` s after launch, at most three at a time. The quiet and
the busy run alternate their order from pair to pair, so a load change on the machine hits
both alike. For each run it
prints the plant's tick statistics (p99, max period, deadline misses: the plant prints them at
exit), the max contour error, the exit code and how many calls succeeded; then the busy/quiet
ratios of the misses, measured in this one invocation.

``--rt-priority N`` starts the graph under ``chrt -f N`` (SCHED_FIFO, root only) while the
calls keep the normal policy: on a machine loaded by other work that separates what the calls
do to the graph from the load itself.

The ``set`` calls write ``peer_timeout`` with its current value (5.0 s): accepted, and no law
is rebuilt. The comparison is only meaningful for runs made back to back on the same machine.

Usage (the graph's DDS traffic stays inside the namespace)::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unshare -n bash -c 'ip link set lo up && exec "$@"' \\
        _ python scripts/bench_param_calls.py [--pairs 2] [--calls 20] [--execution isolated]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
CNC = ROOT / "scripts" / "cnc"
SOURCE = ROOT / "config" / "scenarios" / "hal_sim_circles_30s.yaml"
CALLS = (
    ("get", "/axis_x", "kp", "controller"),
    ("set", "/axis_y", "peer_timeout", "5.0"),
    ("list", "/axis_x"),
    ("get", "/axis_y", "controller"),
    ("set", "/axis_x", "peer_timeout", "5.0"),
    ("list", "/axis_y"),
)
_TIMING = re.compile(r"p99 ([\d.]+) us, max ([\d.]+) us, deadline misses (\d+)")


@dataclass
class RunResult:
    """One real-time run's figures."""

    label: str
    code: int
    p99_us: float
    max_us: float
    misses: int
    samples: int
    max_contour_um: float
    calls_ok: int
    calls: int
    fault: str

    def line(self) -> str:
        """Return the table row of this run."""
        share = 100.0 * self.misses / max(self.samples, 1)
        return (f"{self.label:<6} exit {self.code:<3} p99 {self.p99_us:8.1f} us  max "
                f"{self.max_us:9.1f} us  misses {self.misses:6d} ({share:5.2f} %)  max contour "
                f"{self.max_contour_um:8.2f} um  calls ok {self.calls_ok}/{self.calls}"
                + (f"  fault: {self.fault[:90]}" if self.fault else ""))


def scenario_file(folder: Path, execution: str) -> Path:
    """Write the 8-circle real-time sim scenario into ``folder`` and return its path."""
    data = yaml.safe_load(SOURCE.read_text())
    data.pop("hal", None)
    data.update(name="bench_param_calls", mode="realtime", execution=execution,
                machine={"quantization": 0.001})
    path = folder / "circles8_realtime.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def fire_calls(count: int, start: float, every: float, results: list[tuple[int, str]], *,
               parallel: int = 3) -> None:
    """Start ``count`` parameter calls as new processes, one each ``every`` s.

    At most ``parallel`` run at once (on a loaded machine twenty processes discovering the
    graph at once each take longer than their timeout). Records (exit code, last line of
    stderr) of each.
    """
    time.sleep(start)
    running: list[subprocess.Popen[str]] = []
    for i in range(count):
        while sum(p.poll() is None for p in running) >= parallel:
            time.sleep(0.05)
        verb, node, *rest = CALLS[i % len(CALLS)]
        running.append(subprocess.Popen(
            [str(CNC), "param", "--timeout", "60", verb, node, *rest],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        time.sleep(every)
    for process in running:
        _, err = process.communicate()
        results.append((process.returncode, (err.strip().splitlines() or [""])[-1]))


def run_once(label: str, scenario: Path, out: Path, *, calls: int, start: float,
             every: float, priority: int) -> RunResult:
    """Run the scenario once, with ``calls`` parameter calls fired during it (0: quiet)."""
    codes: list[tuple[int, str]] = []
    caller = threading.Thread(target=fire_calls, args=(calls, start, every, codes))
    command = [str(CNC), "run", str(scenario), "--out", str(out)]
    if priority > 0:
        command = ["chrt", "-f", str(priority), *command]
    process = subprocess.run(command, check=False, capture_output=True,
                             text=True) if calls == 0 else None
    if process is None:
        job = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
        caller.start()
        output, _ = job.communicate()
        caller.join()
        code = job.returncode
    else:
        output, code = process.stdout + process.stderr, process.returncode
    return _result(label, code, output, out, codes=codes, calls=calls)


def _result(label: str, code: int, output: str, out: Path, *, codes: list[tuple[int, str]],
            calls: int) -> RunResult:
    timing = _TIMING.findall(output)
    p99, peak, misses = (float(timing[-1][0]), float(timing[-1][1]), int(timing[-1][2])) \
        if timing else (float("nan"), float("nan"), -1)
    contour, samples = float("nan"), 0
    results = out / "results.json"
    if results.is_file():
        data = json.loads(results.read_text())
        contour = float(data["overall"].get("max_um", data["overall"].get("max", float("nan"))))
        samples = int(data.get("n_samples", 0))
    faults = [line for line in output.splitlines() if "fault" in line or "trip:" in line]
    failed = [text for c, text in codes if c != 0]
    fault = faults[0] if faults else (f"first failed call: {failed[0]}" if failed else "")
    return RunResult(label, code, p99, peak, misses, samples, contour,
                     len(codes) - len(failed), calls, fault)


def main() -> int:
    """Run the pairs and print every run and the busy/quiet ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=2, help="quiet/busy pairs (default 2)")
    parser.add_argument("--calls", type=int, default=20, help="calls per busy run (default 20)")
    parser.add_argument("--start", type=float, default=4.0,
                        help="seconds after launch of the first call (default 4)")
    parser.add_argument("--every", type=float, default=1.2,
                        help="seconds between call starts (default 1.2)")
    parser.add_argument("--execution", choices=("isolated", "composed"), default="isolated")
    parser.add_argument("--rt-priority", type=int, default=0, metavar="N",
                        help="run the graph under chrt -f N (default 0: normal policy)")
    args = parser.parse_args()
    rows: list[tuple[RunResult, RunResult]] = []
    with tempfile.TemporaryDirectory(prefix="bench_param_calls_") as tmp:
        folder = Path(tmp)
        scenario = scenario_file(folder, args.execution)
        for pair in range(args.pairs):
            order = (0, args.calls) if pair % 2 == 0 else (args.calls, 0)
            done = {}
            for calls in order:
                label = "busy" if calls else "quiet"
                result = run_once(label, scenario, folder / f"{label}{pair}", calls=calls,
                                  start=args.start, every=args.every,
                                  priority=args.rt_priority)
                print(f"pair {pair} {result.line()}", flush=True)
                done[label] = result
            rows.append((done["quiet"], done["busy"]))
    for pair, (quiet, busy) in enumerate(rows):
        ratio = busy.misses / quiet.misses if quiet.misses > 0 else float("inf")
        print(f"pair {pair}: misses busy/quiet = {busy.misses}/{quiet.misses} = {ratio:.2f}; "
              f"max period busy/quiet = {busy.max_us / quiet.max_us:.2f}; max contour "
              f"{busy.max_contour_um:.2f} / {quiet.max_contour_um:.2f} um")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
