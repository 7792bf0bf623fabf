"""Benchmark (not a test): the plant's sample clock beside the machine's latency floor, in one run.

``cnc rt-check`` runs the real-time graph (R10 circles at 1000 mm/min) once per variant of the
real-time measures (:mod:`cnc_common.realtime`) and execution, and, while each run's samples
flow, cyclictest (``cyclictest -m -p 90 -i 1000 -q -h MAX``, Debian package rt-tests) under the
same load. It prints one row per run: the plant's tick period (p99, max, over Ts) and deadline
misses next to cyclictest's wake-up latency (p99, p99.9, max). The plant's figures are its own
(the timing it reports at the end of a run or in its fault); cyclictest's come from its
histogram. Both are measured in the same seconds, so the gap between them is the stack's.

On a machine shared with other work the figures are noisy: compare rows of one run of the
command, and re-run it on a quiet machine for figures worth quoting.
"""

from __future__ import annotations

import math
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import yaml

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence
    from pathlib import Path

__all__ = ["VARIANTS", "Floor", "Tick", "circles_program", "floor_from_histogram", "main",
           "parse_cyclictest", "parse_plant_timing", "quantile_from_histogram"]

TS_US = 1000.0
RUNNING_TEXT = "every axis answered sample 0, running"
CYCLICTEST_PRIORITY = 90
# The measures one by one, then composed (the scenario key `realtime`, cnc_common.realtime).
# The plant gets its own CPU (CPU 1 of 2): the other nodes share the rest.
VARIANTS: dict[str, dict[str, Any]] = {
    "none": {},
    "gc-freeze": {"gc": "freeze"},
    "gc-off": {"gc": "off"},
    "fifo": {"fifo_priority": 80},
    "affinity": {"cpus": {"plant": [1]}},
    "mlockall": {"mlockall": True},
    "all": {"fifo_priority": 80, "cpus": {"plant": [1]}, "gc": "off", "mlockall": True},
}
_TIMING = re.compile(r"period mean (?P<mean>[\d.]+) us, jitter (?P<jitter>[\d.]+) us, "
                     r"p99 (?P<p99>[\d.]+) us, max (?P<max>[\d.]+) us, "
                     r"deadline misses (?P<misses>\d+)")
_SAMPLES = re.compile(r"(?:after|at) (?:sample )?(?P<k>\d+)(?: samples)?")


@dataclass(frozen=True)
class Floor:
    """cyclictest's wake-up latency, µs (inf: beyond the histogram's range)."""

    samples: int
    p99_us: float
    p999_us: float
    max_us: float
    overflows: int


@dataclass(frozen=True)
class Tick:
    """The plant's tick period statistics, µs, and its deadline misses."""

    samples: int
    mean_us: float
    p99_us: float
    max_us: float
    misses: int

    @property
    def miss_percent(self) -> float:
        """Deadline misses in percent of the samples."""
        return 100.0 * self.misses / self.samples if self.samples else math.nan


def circles_program(circles: int) -> dict[str, Any]:
    """``circles`` full R10 circles (center (10, 0), from the origin, ccw) at 1000 mm/min."""
    arc = {"type": "arc", "start": [0.0, 0.0], "end": [0.0, 0.0], "center": [10.0, 0.0],
           "direction": "ccw"}
    return {"feedrate": 1000.0, "acceleration": 1000.0, "settle_time": 0.3,
            "segments": [dict(arc) for _ in range(circles)]}


def quantile_from_histogram(counts: Mapping[int, int], overflows: int, q: float) -> float:
    """Return the ``q`` quantile (0..1) of a latency histogram (µs bins); inf in the overflow.

    The quantile is the smallest bin whose cumulative count reaches ``q`` of all samples
    (overflows included, above every bin).
    """
    total = sum(counts.values()) + overflows
    if total == 0:
        return math.nan
    need = q * total
    running = 0
    for latency in sorted(counts):
        running += counts[latency]
        if running >= need:
            return float(latency)
    return math.inf


def floor_from_histogram(counts: Mapping[int, int], overflows: int, max_us: float) -> Floor:
    """Return the :class:`Floor` of a histogram and its reported maximum."""
    return Floor(sum(counts.values()) + overflows,
                 quantile_from_histogram(counts, overflows, 0.99),
                 quantile_from_histogram(counts, overflows, 0.999), max_us, overflows)


def parse_cyclictest(text: str) -> Floor:
    """Parse the output of ``cyclictest -q -h MAX`` (one thread).

    Raises:
        ValueError: the output holds no histogram.
    """
    counts: dict[int, int] = {}
    overflows, max_us, seen = 0, math.nan, False
    for line in text.splitlines():
        fields = line.split()
        if line.strip() == "# Histogram":
            seen = True
        elif line.startswith("# Max Latencies:"):
            max_us = float(fields[-1])
        elif line.startswith("# Histogram Overflows:"):
            overflows = int(fields[-1])
        elif len(fields) == 2 and all(f.isdigit() for f in fields) and int(fields[1]):
            counts[int(fields[0])] = int(fields[1])
    if not seen:
        raise ValueError(f"cyclictest printed no histogram:\n{text[-2000:]}")
    return floor_from_histogram(counts, overflows, max_us)


def parse_plant_timing(text: str) -> Tick | None:
    """Return the plant's last reported tick statistics in a run's output (None: none)."""
    lines = [line for line in text.splitlines() if _TIMING.search(line)]
    if not lines:
        return None
    timing = _TIMING.search(lines[-1])
    assert timing is not None
    counted = _SAMPLES.search(lines[-1])
    return Tick(samples=int(counted["k"]) if counted else 0, mean_us=float(timing["mean"]),
                p99_us=float(timing["p99"]), max_us=float(timing["max"]),
                misses=int(timing["misses"]))


@dataclass(frozen=True)
class Outcome:
    """One run of the graph beside cyclictest."""

    label: str
    code: int
    tick: Tick | None
    floor: Floor | None
    notes: list[str]


def _cyclictest(max_us: int) -> subprocess.Popen[str]:
    return subprocess.Popen(["cyclictest", "-m", "-p", str(CYCLICTEST_PRIORITY), "-i", "1000",
                             "-q", "-h", str(max_us)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _pump(process: subprocess.Popen[str], log: Path, running: threading.Event,
          lines: list[str]) -> None:
    """Copy the job's output into ``log`` and ``lines``; set ``running`` at its running line."""
    assert process.stdout is not None
    with log.open("w") as out:
        for line in process.stdout:
            out.write(line)
            lines.append(line)
            if RUNNING_TEXT in line:
                running.set()


def run_one(label: str, scenario: Mapping[str, Any], out: Path, *, max_us: int,
            timeout: float) -> Outcome:
    """Run ``scenario`` with cyclictest beside its samples; return both figures."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scenario.yaml"
    path.write_text(yaml.safe_dump(dict(scenario), sort_keys=False))
    job = subprocess.Popen([sys.executable, "-m", "cnc_tools", "run", str(path), "--out",
                            str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True, start_new_session=True)
    running, lines = threading.Event(), list[str]()
    pump = threading.Thread(target=_pump, args=(job, out / "run.log", running, lines))
    pump.start()
    deadline = time.monotonic() + timeout
    while not running.wait(0.05) and job.poll() is None and time.monotonic() < deadline:
        pass
    floor_process = _cyclictest(max_us) if running.is_set() else None
    try:
        job.wait(max(1.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        job.send_signal(signal.SIGINT)
        job.wait(30.0)
    pump.join()
    floor = None
    if floor_process is not None:
        floor_process.send_signal(signal.SIGINT)
        text, _ = floor_process.communicate(timeout=30.0)
        (out / "cyclictest.txt").write_text(text)
        floor = parse_cyclictest(text)
    text = "".join(lines)
    notes = sorted({line.split("]: ", 1)[-1].strip() for line in lines
                    if "realtime (" in line and "refused" in line})
    if job.returncode != 0:
        notes.append(f"run ended with exit code {job.returncode}; see {out / 'run.log'}")
    return Outcome(label, job.returncode, parse_plant_timing(text), floor, notes)


def _us(value: float | None) -> str:
    if value is None or math.isnan(value):
        return f"{'-':>8}"
    return f"{'>hist':>8}" if math.isinf(value) else f"{value:8.0f}"


def format_table(outcomes: Sequence[Outcome]) -> str:
    """Return the side-by-side table: plant tick period vs cyclictest latency, µs."""
    head = (f"{'run':<22}{'ticks':>7}{'p99':>8}{'max':>8}{'p99-Ts':>8}{'misses':>8}{'miss%':>7}"
            f" |{'ct p99':>8}{'p99.9':>8}{'ct max':>8}{'ct n':>7}")
    lines = ["plant tick period (us) and deadline misses | cyclictest latency (us), same "
             "seconds", head]
    for o in outcomes:
        t, f = o.tick, o.floor
        plant = (f"{t.samples:>7}{_us(t.p99_us)}{_us(t.max_us)}{_us(t.p99_us - TS_US)}"
                 f"{t.misses:>8}{t.miss_percent:>7.2f}" if t else f"{'no plant timing':>46}")
        floor = (f"{_us(f.p99_us)}{_us(f.p999_us)}{_us(f.max_us)}{f.samples:>7}" if f
                 else f"{'no cyclictest':>31}")
        lines.append(f"{o.label:<22}{plant} |{floor}")
        lines += [f"    {note}" for note in o.notes]
    return "\n".join(lines)


def scenarios(base: Mapping[str, Any], variants: Sequence[str],
              executions: Sequence[str]) -> list[tuple[str, dict[str, Any]]]:
    """Return (label, scenario) per execution and variant: ``base`` with its realtime replaced.

    Raises:
        ValueError: a variant is unknown.
    """
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ValueError(f"rt-check: variant(s) {', '.join(unknown)} unknown; use "
                         f"{', '.join(VARIANTS)}")
    return [(f"{execution}/{variant}", {**base, "name": f"rt-{execution}-{variant}",
                                         "mode": "realtime", "execution": execution,
                                         "realtime": VARIANTS[variant]})
            for execution in executions for variant in variants]


def main(*, variants: Sequence[str], executions: Sequence[str], circles: int, out: Path,
         scenario: Mapping[str, Any] | None = None, max_us: int = 20000,
         timeout: float = 300.0) -> int:
    """Run every (execution, variant) beside cyclictest and print the table; return 0 or 2."""
    if shutil.which("cyclictest") is None:
        print("rt-check: cyclictest not found; install it with scripts/install_rt_tools.sh "
              "(Debian: apt-get install rt-tests)", file=sys.stderr)
        return 2
    base = dict(scenario or {"program": circles_program(circles)})
    runs = scenarios(base, variants, executions)
    outcomes = []
    for label, entry in runs:
        print(f"rt-check: {label} ...", flush=True)
        outcomes.append(run_one(label, entry, out / label.replace("/", "-"), max_us=max_us,
                                timeout=timeout))
    print(format_table(outcomes))
    print(f"rt-check: runs in {out}")
    return 0
