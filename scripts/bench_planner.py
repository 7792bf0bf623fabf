#!/usr/bin/env python3
"""Benchmark of the G-code feed planner: planning rate, streaming rate and peak memory.

Writes a CAM-style program of N short G1 segments (default 100,000: a zig-zag raster of
0.2-0.6 mm chords of a wavy contour, G64 P0.01, F3000) to a temporary file, then measures in
one run, ROS-free:

* reading: the G-code reader alone, lines per second (reported, no target);
* planning: blend -> look-ahead plan of the blocks read, segments per second (target
  >= 20,000/s), and the same including the reader;
* streaming: read -> blend -> plan -> sample at Ts, as the interpolator streams it in
  lockstep, in multiples of real time (program duration / wall time, target >= 20x);
* memory: the peak traced by ``tracemalloc`` while streaming the whole program, and the same
  for a program a tenth as long (bounded memory: the two peaks are about equal), plus the
  process's peak resident set size.

Usage: ``python scripts/bench_planner.py [--segments N] [--ts 0.001]``.
"""

from __future__ import annotations

import argparse
import math
import resource
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import TYPE_CHECKING

from cnc_interpolator.blending import blend_moves
from cnc_interpolator.gcode import Block, iter_gcode_file
from cnc_interpolator.limits import MachineLimits
from cnc_interpolator.part_program import stream_reference
from cnc_interpolator.planner import FeedPlanner

if TYPE_CHECKING:
    from collections.abc import Iterable

PLAN_TARGET = 20_000.0  # segments/s
STREAM_TARGET = 20.0  # x real time


def write_program(path: Path, segments: int) -> None:
    """Write a raster of short chords of a wavy contour, ``segments`` G1 blocks."""
    with path.open("w") as out:
        out.write("%\n(bench: CAM-style raster of short chords)\nG21 G90 G17 G94\n")
        out.write("G64 P0.01\nG0 X0 Y0\nG1 F3000\n")
        x, row, direction = 0.0, 0, 1.0
        for i in range(segments):
            step = 0.2 + 0.4 * (0.5 + 0.5 * math.sin(0.37 * i))
            x += direction * step
            if not 0.0 <= x <= 40.0:
                x = min(max(x, 0.0), 40.0)
                row += 1
                direction = -direction
            y = 1.5 * row + 0.3 * math.sin(0.8 * x)
            out.write(f"X{x:.4f} Y{y:.4f}\n")
        out.write("M2\n%\n")


class Clock:
    """Wall and CPU time of a block of code, in s (the machine may be shared)."""

    def __enter__(self) -> Clock:
        """Start both clocks."""
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        """Keep the elapsed times."""
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.process_time() - self.cpu


def bench_read(path: Path) -> tuple[list[Block], Clock]:
    """Return the blocks of the file and the time of reading them."""
    with Clock() as clock:
        blocks = list(iter_gcode_file(path))
    return blocks, clock


def bench_plan(blocks: Iterable[Block], limits: MachineLimits, ts: float) -> tuple[int, Clock]:
    """Return (commanded pieces planned, time) of blending and planning."""
    planner = FeedPlanner(limits, ts=ts)
    pieces = 0
    with Clock() as clock:
        for planned in planner.plan(blend_moves(blocks)):
            pieces += len(planned.span.pieces)
    return pieces, clock


def bench_stream(path: Path, limits: MachineLimits, ts: float) -> tuple[int, Clock]:
    """Return (samples streamed, time) of reading, planning and sampling."""
    samples = 0
    with Clock() as clock:
        for block in stream_reference(blend_moves(iter_gcode_file(path)), ts=ts,
                                      limits=limits):
            samples += block.count
    return samples, clock


def traced_peak(path: Path, limits: MachineLimits, ts: float) -> float:
    """Return the peak traced Python memory (MiB) of streaming the program."""
    tracemalloc.start()
    bench_stream(path, limits, ts)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    """Run the benchmark and print rates, ratios to the targets and memory."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=100_000)
    parser.add_argument("--ts", type=float, default=1e-3, help="sample time, s")
    args = parser.parse_args()
    limits = MachineLimits()
    with tempfile.TemporaryDirectory() as tmp:
        big, small = Path(tmp) / "big.ngc", Path(tmp) / "small.ngc"
        write_program(big, args.segments)
        write_program(small, max(args.segments // 10, 1))
        blocks, read = bench_read(big)
        planned, plan = bench_plan(blocks, limits, args.ts)
        del blocks
        _, plan_read = bench_plan(iter_gcode_file(big), limits, args.ts)
        samples, stream = bench_stream(big, limits, args.ts)
        peak_big = traced_peak(big, limits, args.ts)
        peak_small = traced_peak(small, limits, args.ts)
    n, duration = args.segments, samples * args.ts
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"program: {n} G1 segments -> {planned} commanded pieces, "
          f"{samples} samples at Ts = {args.ts * 1e3:g} ms ({duration:.1f} s)")
    print("rates by wall time (and by CPU time of this process, for a shared machine):")
    print(f"read:      {n / read.wall:9.0f} lines/s     ({n / read.cpu:.0f} by CPU)")
    print(f"plan:      {n / plan.wall:9.0f} segments/s  ({n / plan.cpu:.0f} by CPU)  ratio to "
          f"target {n / plan.wall / PLAN_TARGET:.2f} ({n / plan.cpu / PLAN_TARGET:.2f} by CPU)"
          f"  (target {PLAN_TARGET:.0f}/s)")
    print(f"read+plan: {n / plan_read.wall:9.0f} segments/s  ({n / plan_read.cpu:.0f} by CPU)  "
          f"ratio to target {n / plan_read.wall / PLAN_TARGET:.2f}")
    print(f"stream:    {duration / stream.wall:9.1f} x real time ({duration / stream.cpu:.1f} "
          f"by CPU)  ratio to target {duration / stream.wall / STREAM_TARGET:.2f} "
          f"({duration / stream.cpu / STREAM_TARGET:.2f} by CPU)  (target {STREAM_TARGET:.0f}x)")
    print(f"memory: traced peak {peak_big:.2f} MiB for {args.segments} segments, "
          f"{peak_small:.2f} MiB for {max(args.segments // 10, 1)}; "
          f"peak RSS of the process {rss:.0f} MiB")


if __name__ == "__main__":
    main()
