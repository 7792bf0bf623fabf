"""The run's fault log: lines appended by several processes, read back in order."""

from __future__ import annotations

import os
import subprocess
import sys
from typing import TYPE_CHECKING

from cnc_common.faults import FAULT_FILE_ENV, append_fault, fault_file, read_faults, record_fault

if TYPE_CHECKING:
    from pathlib import Path


def test_faults_are_read_back_in_order_one_line_each(tmp_path: Path) -> None:
    log = tmp_path / "faults.log"
    append_fault(log, "plant: fault: axis_x missed 250 deadlines in a row")
    append_fault(log, "launcher: node plant died\n(exit code 1)")
    assert read_faults(log) == ["plant: fault: axis_x missed 250 deadlines in a row",
                                "launcher: node plant died (exit code 1)"]


def test_without_a_log_nothing_is_written_or_read(tmp_path: Path) -> None:
    assert fault_file({}) is None
    record_fault("ignored", {})
    assert read_faults(None) == []
    assert read_faults(tmp_path / "missing.log") == []


def test_an_unwritable_log_does_not_hide_the_fault(tmp_path: Path) -> None:
    record_fault("still raised by the caller", {FAULT_FILE_ENV: str(tmp_path / "no" / "dir")})


def test_processes_append_to_the_same_log_without_mixing_lines(tmp_path: Path) -> None:
    log = tmp_path / "faults.log"
    code = ("import sys; from cnc_common.faults import record_fault\n"
            "for i in range(200): record_fault(f'{sys.argv[1]} fault {i} ' + 'x' * 200)")
    writers = [subprocess.Popen([sys.executable, "-c", code, name],
                                env={**os.environ, FAULT_FILE_ENV: str(log)})
               for name in ("a", "b", "c")]
    assert [w.wait(timeout=60) for w in writers] == [0, 0, 0]
    lines = read_faults(log)
    assert len(lines) == 600
    for name in ("a", "b", "c"):
        mine = [line for line in lines if line.startswith(f"{name} fault ")]
        assert mine == [f"{name} fault {i} " + "x" * 200 for i in range(200)]
