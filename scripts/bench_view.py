#!/usr/bin/env python3
"""Benchmark of the live view: its CPU cost and the deadline misses it adds to a real-time run.

An 8-circle program (radius 5 mm, 1000 mm/min, about 16 s) runs in real time with ``cnc run``,
three times without the view and three times with the view and a Foxglove WebSocket client
subscribed to every channel. For each run it prints the plant's deadline misses and period
statistics; for the runs with the view, the view's CPU time while the graph ran, as a share of
one core. Ratios and spreads are measured in this one session (machines differ 2x in speed).

Run it in a private network namespace (DDS and the WebSocket stay inside it)::

    source scripts/env.sh
    unshare -n bash -c 'ip link set lo up && exec "$@"' _ python scripts/bench_view.py
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import websockets
from websockets.typing import Subprotocol

ROOT = Path(__file__).resolve().parents[1]
CNC = ROOT / "scripts" / "cnc"
VIEW = ROOT / "install" / "cnc_view" / "lib" / "cnc_view" / "view"
CLK_TCK = os.sysconf("SC_CLK_TCK")
START_TEXT = "running in real time"
_MISSES = re.compile(r"deadline misses (\d+)")
_PERIOD = re.compile(r"period mean ([\d.]+) us, jitter ([\d.]+) us, p99 ([\d.]+) us, "
                     r"max ([\d.]+) us")


def eight_circles(radius: float = 5.0, feedrate: float = 1000.0,
                  fifo_priority: int = 0) -> dict[str, object]:
    """Scenario of 8 full counter-clockwise circles in real time.

    The nodes run at SCHED_FIFO ``fifo_priority`` (0: the plain scheduler).
    """
    start = [0.0, 0.0]
    circle = {"type": "arc", "start": start, "end": start, "center": [radius, 0.0],
              "direction": "ccw"}
    # Following-error limits raised (10 mm): a stall of this shared machine must not trip the
    # run; this measures the view, not the machine's safety.
    limits = {f"{axis}.{name}": 10.0 for axis in "xy" for name in ("min_ferror", "ferror")}
    scenario: dict[str, object] = {
        "name": "eight_circles", "mode": "realtime", "machine": limits,
        "program": {"feedrate": feedrate, "acceleration": 1000.0, "settle_time": 0.3,
                    "segments": [circle] * 8}}
    if fifo_priority:
        scenario["realtime"] = {"fifo_priority": fifo_priority}
    return scenario


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime


def _threads_cpu_s(pid: int) -> dict[str, float]:
    """CPU seconds of each of ``pid``'s threads, by thread name (names repeat: summed)."""
    totals: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = (task / "comm").read_text().strip()
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # the thread ended
        totals[name] = totals.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / CLK_TCK
    return totals


@dataclass
class RunResult:
    """One real-time run (``fault``: why it ended early, e.g. a following-error trip)."""

    misses: int
    period: tuple[float, float, float, float]
    view_cpu_share: float | None
    fault: str = ""
    view_threads: dict[str, float] | None = None
    client_cpu_s: float | None = None


class CpuSampler(threading.Thread):
    """Reads a process's CPU time every 50 ms; keeps the first and last (time, cpu) pairs."""

    def __init__(self, pid: int) -> None:
        """Sample process ``pid`` once ``running`` is set, until ``done`` is."""
        super().__init__(daemon=True)
        self.pid = pid
        self.first: tuple[float, float] | None = None
        self.last: tuple[float, float] | None = None
        self.threads_first: dict[str, float] = {}
        self.threads_last: dict[str, float] = {}
        self.running = threading.Event()
        self.done = threading.Event()

    def run(self) -> None:
        """The sampling loop (the thread's body)."""
        while not self.done.is_set():
            if self.running.is_set():
                try:
                    sample = (time.monotonic(), _cpu_s(self.pid))
                    threads = _threads_cpu_s(self.pid)
                except OSError:
                    return  # the process ended
                if self.first is None:
                    self.first, self.threads_first = sample, threads
                self.last, self.threads_last = sample, threads
            time.sleep(0.05)

    def share(self) -> float | None:
        """CPU seconds per wall second between the first and last readings."""
        if self.first is None or self.last is None or self.last[0] <= self.first[0]:
            return None
        return (self.last[1] - self.first[1]) / (self.last[0] - self.first[0])

    def thread_shares(self) -> dict[str, float]:
        """Each thread name's CPU seconds per wall second, as :meth:`share` (largest first)."""
        if self.first is None or self.last is None or self.last[0] <= self.first[0]:
            return {}
        wall = self.last[0] - self.first[0]
        shares = {name: (cpu - self.threads_first.get(name, 0.0)) / wall
                  for name, cpu in self.threads_last.items()}
        return dict(sorted(shares.items(), key=lambda item: -item[1]))


async def _client(port: int, stop: threading.Event) -> float:
    """Subscribe to every channel until ``stop``; return the client's CPU time, s."""
    started = time.thread_time()
    async with websockets.connect(f"ws://127.0.0.1:{port}",
                                  subprotocols=[Subprotocol("foxglove.sdk.v1"),
                                                Subprotocol("foxglove.websocket.v1")],
                                  max_size=None) as socket:
        subscribed: set[int] = set()
        while not stop.is_set():
            try:
                raw = await asyncio.wait_for(socket.recv(), 0.5)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                break
            if isinstance(raw, str):
                message = json.loads(raw)
                if message.get("op") == "advertise":
                    fresh = [c["id"] for c in message["channels"] if c["id"] not in subscribed]
                    subscribed.update(fresh)
                    await socket.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": i, "channelId": i} for i in fresh]}))
    return time.thread_time() - started


def _start_view() -> tuple[subprocess.Popen[str], int]:
    view = subprocess.Popen([str(VIEW), "--ros-args", "-p", "port:=0"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    assert view.stdout is not None
    for line in view.stdout:
        if "ws://127.0.0.1:" in line:
            # Keep reading its output, so that a full pipe never blocks it.
            threading.Thread(target=view.stdout.read, daemon=True).start()
            return view, int(line.rsplit(":", 1)[1])
    raise RuntimeError("the view did not start its server")


def _stop_view(view: subprocess.Popen[str], *, early: bool) -> None:
    """Wait for the view to end with the run (interrupt it when the run ended early)."""
    if view.poll() is None and early:
        view.send_signal(signal.SIGINT)  # a run that ended early never reaches its end
    try:
        view.wait(timeout=30.0)
    except subprocess.TimeoutExpired:
        view.kill()
        view.wait()


def run_once(scenario: Path, out: Path, *, with_view: bool) -> RunResult:
    """One real-time run of ``scenario``, with or without the view and a client."""
    view = sampler = client = None
    stop = threading.Event()
    client_cpu: list[float] = []  # the client thread's result
    if with_view:
        view, port = _start_view()
        sampler = CpuSampler(view.pid)
        sampler.start()
        client = threading.Thread(
            target=lambda: client_cpu.append(asyncio.run(_client(port, stop))))
        client.start()
    job = subprocess.Popen([str(CNC), "run", str(scenario), "--out", str(out)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert job.stdout is not None
    output = []
    for line in job.stdout:
        output.append(line)
        if sampler is not None and START_TEXT in line:
            sampler.running.set()  # the view's CPU counts from the start of the real-time run
        if sampler is not None and ("program complete" in line or "trip:" in line
                                    or "fault:" in line):
            sampler.done.set()
    job.wait()
    stop.set()
    for thread in (sampler, client):
        if thread is not None:
            thread.join(timeout=10.0)
    if view is not None:
        _stop_view(view, early=job.returncode != 0)
    text = "".join(output)
    misses = _MISSES.findall(text)
    period = _PERIOD.search(text)
    if not misses or period is None:
        raise RuntimeError(f"no timing line in the run's output:\n{text}")
    mean, jitter, p99, longest = (float(v) for v in period.groups())
    fault = next((line.split("plant: ", 2)[-1].split(";")[0] for line in output
                  if "plant: trip:" in line or "plant: fault:" in line), "")
    return RunResult(int(misses[0]), (mean, jitter, p99, longest),
                     None if sampler is None else sampler.share(), fault,
                     None if sampler is None else sampler.thread_shares(),
                     client_cpu[0] if client_cpu else None)


def main() -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=3, help="runs of each kind (default 3)")
    parser.add_argument("--fifo-priority", type=int, default=0,
                        help="run the graph's nodes at this SCHED_FIFO priority, as the real-time "
                        "deployment does (docs/deployment.md; needs root); default 0: the plain "
                        "scheduler. The view always runs at the plain scheduler.")
    args = parser.parse_args()
    interfaces = [line.split(":")[0].strip()
                  for line in Path("/proc/self/net/dev").read_text().splitlines()[2:]]
    if interfaces != ["lo"]:
        print(f"error: run in a loopback-only network namespace (interfaces {interfaces})",
              file=sys.stderr)
        return 2
    results: dict[bool, list[RunResult]] = {False: [], True: []}
    with tempfile.TemporaryDirectory(prefix="bench_view_") as tmp:
        scenario = Path(tmp) / "eight_circles.yaml"
        scenario.write_text(json.dumps(eight_circles(fifo_priority=args.fifo_priority)))
        for i in range(args.runs):
            for with_view in (False, True):  # interleaved: a load change hits both alike
                result = run_once(scenario, Path(tmp) / f"run{i}_{int(with_view)}",
                                  with_view=with_view)
                results[with_view].append(result)
                cpu = "" if result.view_cpu_share is None else \
                    f", view CPU {100 * result.view_cpu_share:.1f} % of a core"
                cpu += f"; ENDED EARLY: {result.fault}" if result.fault else ""
                if result.client_cpu_s is not None:
                    cpu += f"; the client (this process) took {result.client_cpu_s:.2f} CPU s"
                if result.view_threads:
                    cpu += " (threads: " + ", ".join(
                        f"{name} {100 * share:.1f}" for name, share in
                        result.view_threads.items() if share > 0.0) + ")"
                print(f"run {i + 1} {'with view+client' if with_view else 'without view    '}: "
                      f"deadline misses {result.misses}, period mean/jitter/p99/max "
                      f"{'/'.join(f'{v:.0f}' for v in result.period)} us{cpu}", flush=True)
    without = [r.misses for r in results[False]]
    with_ = [r.misses for r in results[True]]
    shares = [r.view_cpu_share for r in results[True] if r.view_cpu_share is not None]
    print(f"deadline misses without the view: {without} (spread {min(without)}-{max(without)})")
    print(f"deadline misses with view+client: {with_} (spread {min(with_)}-{max(with_)})")
    if shares:
        print(f"view CPU while running: mean {100 * statistics.mean(shares):.1f} %, "
              f"max {100 * max(shares):.1f} % of one core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
