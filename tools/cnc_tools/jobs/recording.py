"""Recording a job's run: the recorder process beside the graph, and the report at the end.

The recorder (:mod:`cnc_tools.bags.record`) starts before the graph and records
``JOB_TOPICS`` into ``<run dir>/bag``; the scenario counts it among the plant's joint_states
subscribers (:func:`cnc_tools.launching.scenario.node_parameters`), so the plant does not start
before it listens. After the graph ends the recorder is stopped with SIGINT (it closes the
bag) and the report (:mod:`cnc_tools.bags.report`) goes to ``<run dir>/report``.
"""

from __future__ import annotations

import select
import signal
import subprocess
import sys
import time
from typing import TYPE_CHECKING

from cnc_tools.bags.read import read_run
from cnc_tools.bags.report import compute_report, write_report
from cnc_tools.launching.workspace import node_environment

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["JOB_TOPICS", "Recording", "start_recording"]

JOB_TOPICS = ("/cnc/program", "/cnc/joint_states", "/cnc/reference")
READY_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 20.0
READY_TEXT = "recording to"


class Recording:
    """A running recorder process writing ``bag``."""

    def __init__(self, process: subprocess.Popen[str], bag: Path, log: Path) -> None:
        """Wrap the started recorder ``process`` that writes ``bag`` and logs to ``log``."""
        self.process = process
        self.bag = bag
        self.log = log

    def wait_ready(self, timeout: float = READY_TIMEOUT_S) -> None:
        """Wait until the recorder listens (its ready line).

        Raises:
            RuntimeError: it exited or did not get ready within ``timeout`` s.
        """
        assert self.process.stdout is not None
        deadline = time.monotonic() + timeout
        while (remaining := deadline - time.monotonic()) > 0:
            readable, _, _ = select.select([self.process.stdout], [], [], remaining)
            line = self.process.stdout.readline() if readable else ""
            if READY_TEXT in line:
                return
            if readable and not line:
                break  # end of file: the recorder exited
        self.stop()
        raise RuntimeError(f"recorder not ready within {timeout} s (see {self.log})")

    def stop(self) -> int:
        """Stop the recorder with SIGINT (it closes the bag); return its exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            output, _ = self.process.communicate(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.process.kill()
            output, _ = self.process.communicate()
        with self.log.open("a") as log:
            log.write(output or "")
        return int(self.process.returncode)


def start_recording(run_dir: Path) -> Recording:
    """Start the recorder of ``JOB_TOPICS`` into ``run_dir/bag`` (mcap); log in record.log."""
    bag = run_dir / "bag"
    log = run_dir / "record.log"
    with log.open("w") as stderr:
        process = subprocess.Popen(
            [sys.executable, "-m", "cnc_tools.bags.record", "--out", str(bag), "--topics",
             *JOB_TOPICS], stdout=subprocess.PIPE, stderr=stderr, text=True,
            env=node_environment(), start_new_session=True)
    return Recording(process, bag, log)


def write_job_report(bag: Path, out: Path, *, settle_time: float) -> list[Path]:
    """Write the report of the job's bag into ``out``; return the files written.

    Raises:
        BagError: the bag does not hold a complete run.
    """
    return write_report(compute_report(read_run(bag), settle_time=settle_time), out)
