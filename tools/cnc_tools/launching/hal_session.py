"""The HAL side of a run with ``backend: hal``: load the machine, tear it down, clear stale state.

Order (what :func:`hal_session` does around the graph):

1. ``halrun -U``: clears whatever a crashed run left (a stale ``cnc_plant`` component, a wedged
   rtapi_app, HAL's shared memory), so a restart after a crash starts clean;
2. ``halcmd -f <machine>.hal`` with its exit code checked; rtapi output goes to a log file (a pipe
   would hang until rtapi_app exits);
3. rtapi_app's threads to SCHED_FIFO :data:`SERVO_PRIORITY`, above every node: as root with a
   fallback user, rtapi_app says "Using POSIX non-realtime" and its servo thread would run at
   the ordinary priority, below the graph's SCHED_FIFO nodes, and stall behind them (the sim
   machine's axes stand still while the reference moves on). A LinuxCNC install's setuid
   rtapi_app runs its threads at SCHED_FIFO by itself; this does the same here;
4. the graph runs; the plant node creates its component and loads the nets file itself;
5. ``halrun -U`` again when the graph has ended, however it ended.

As root, rtapi_app refuses to run unless ``RTAPI_UID`` names an unprivileged user and
``RTAPI_FIFO_PATH`` points into a folder that user owns; :func:`rtapi_environment` sets both
(user ``nobody``).
"""

from __future__ import annotations

import os
import pwd
import shutil
import subprocess
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from cnc_sim_plant.hal_backend import HAL_INSTALL_HINT, load_hal_file

if TYPE_CHECKING:
    from collections.abc import Iterator

__all__ = ["SERVO_PRIORITY", "HalSessionError", "clear_hal", "hal_missing_reason", "hal_session",
           "raise_servo_priority", "rtapi_environment"]

FIFO_DIR = Path("/tmp/cnc_rtapi")
CLEAR_TIMEOUT_S = 60.0
SERVO_PRIORITY = 90  # SCHED_FIFO of rtapi_app's threads; scenarios' nodes use 1..80


class HalSessionError(ValueError):
    """The HAL side could not be started or cleared; the message says which step and why."""


def hal_missing_reason() -> str | None:
    """Return why HAL cannot run here (halcmd/halrun missing), or None."""
    missing = [tool for tool in ("halcmd", "halrun") if shutil.which(tool) is None]
    if missing:
        return f"{', '.join(missing)} not found: {HAL_INSTALL_HINT}"
    return None


def rtapi_environment() -> dict[str, str]:
    """Set (and return) what rtapi_app needs to start as root: RTAPI_UID and RTAPI_FIFO_PATH."""
    if os.geteuid() != 0:
        return {}
    user = pwd.getpwnam("nobody")
    FIFO_DIR.mkdir(mode=0o700, exist_ok=True)
    os.chown(FIFO_DIR, user.pw_uid, user.pw_gid)
    env = {"RTAPI_UID": str(user.pw_uid), "RTAPI_FIFO_PATH": str(FIFO_DIR / "rtapi_fifo")}
    os.environ.update(env)
    return env


def clear_hal(log: Path) -> None:
    """Run ``halrun -U`` (tear down HAL and its shared memory); output appended to ``log``.

    Raises:
        HalSessionError: halrun is missing or does not finish within CLEAR_TIMEOUT_S.
    """
    reason = hal_missing_reason()
    if reason is not None:
        raise HalSessionError(reason)
    rtapi_environment()
    try:
        with log.open("ab") as sink:
            subprocess.run(["halrun", "-U"], stdout=sink, stderr=subprocess.STDOUT,
                           stdin=subprocess.DEVNULL, timeout=CLEAR_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired as error:
        raise HalSessionError(f"halrun -U did not finish within {CLEAR_TIMEOUT_S} s "
                              f"(see {log})") from error


def raise_servo_priority(priority: int = SERVO_PRIORITY, proc: Path = Path("/proc")) -> str:
    """Put every thread of every ``rtapi_app`` process at SCHED_FIFO ``priority``.

    Returns:
        What was done, one line: how many threads got the priority, or why none did (not
        root, no rtapi_app running).
    """
    threads = [task for pid in _rtapi_pids(proc) for task in (proc / pid / "task").iterdir()]
    if not threads:
        return "rtapi_app: no process found, its threads keep their scheduling"
    try:
        for task in threads:
            os.sched_setscheduler(int(task.name), os.SCHED_FIFO, os.sched_param(priority))
    except OSError as error:
        return f"rtapi_app: SCHED_FIFO priority {priority} refused ({error.strerror})"
    return f"rtapi_app: SCHED_FIFO priority {priority} applied to {len(threads)} threads"


def _rtapi_pids(proc: Path) -> list[str]:
    pids = []
    for entry in proc.iterdir():
        if entry.name.isdigit():
            try:
                if (entry / "comm").read_text().strip() == "rtapi_app":
                    pids.append(entry.name)
            except OSError:  # the process ended while we looked
                continue
    return pids


@contextmanager
def hal_session(machine_file: Path, log: Path) -> Iterator[str]:
    """Load the HAL machine ``machine_file`` for the duration of the block (module docstring).

    Yields:
        The line of :func:`raise_servo_priority` (also appended to ``log``).

    Raises:
        HalSessionError: HAL is missing, or the machine file failed to load (the message has
            halcmd's failing line; HAL is cleared again before raising).
    """
    log.parent.mkdir(parents=True, exist_ok=True)
    clear_hal(log)
    try:
        load_hal_file(machine_file, log=log)
    except ValueError as error:
        clear_hal(log)
        raise HalSessionError(str(error)) from error
    note = raise_servo_priority()
    with log.open("a") as sink:
        sink.write(f"{note}\n")
    try:
        yield note
    finally:
        clear_hal(log)
