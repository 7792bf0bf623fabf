"""The standard real-time measures of a node process, as options applied at start-up.

A scenario's ``realtime`` mapping (all keys optional; unknown keys are errors)::

    realtime:
      fifo_priority: 80          # SCHED_FIFO 1..98 for every node process (0: keep SCHED_OTHER),
                                 # or a mapping {node: priority}; cyclictest runs at 90, above it
      cpus: {plant: [1], axis_x: [0]}  # CPU affinity by node name (a composed process: the union)
      gc: freeze                 # default | freeze | off: after start-up collect and freeze the
                                 # heap (gc.freeze); freeze also raises the young-generation
                                 # threshold to GC_RAISED_THRESHOLD, off disables collection
      mlockall: true             # lock the process's memory (mlockall(MCL_CURRENT | MCL_FUTURE))

The launcher passes the options to every node process as JSON in ``$CNC_REALTIME``; the node
runner (:func:`cnc_common.ros_interface.run_nodes`) applies them once the nodes are built, to
every thread of the process (the middleware's threads exist by then; later threads inherit),
and logs one line per measure, applied or refused (a missing permission is not an error: the
run goes on without that measure).

Pure: no rclpy (os, gc and ctypes only).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import json
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cnc_common.errors import ConfigError

__all__ = [
    "GC_MODES",
    "GC_RAISED_THRESHOLD",
    "REALTIME_ENV",
    "RealtimeOptions",
    "apply_options",
    "from_environment",
    "options_from_mapping",
    "to_environment",
]

REALTIME_ENV = "CNC_REALTIME"
GC_MODES = ("default", "freeze", "off")
GC_RAISED_THRESHOLD = 100_000  # allocations between young-generation collections (default 700)
MAX_FIFO_PRIORITY = 98  # 99 is the kernel's own (watchdogs, migration threads)
_KEYS = ("fifo_priority", "cpus", "gc", "mlockall")
_MCL_CURRENT, _MCL_FUTURE = 1, 2


@dataclass(frozen=True)
class RealtimeOptions:
    """The measures to apply; the defaults change nothing.

    Attributes:
        fifo_priority: SCHED_FIFO priority by node name (0 or absent: SCHED_OTHER).
        default_priority: The priority of nodes not in ``fifo_priority``.
        cpus: CPU indices by node name (absent: every CPU).
        gc: One of :data:`GC_MODES`.
        mlockall: Lock current and future memory.
    """

    fifo_priority: Mapping[str, int] = field(default_factory=dict)
    default_priority: int = 0
    cpus: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    gc: str = "default"
    mlockall: bool = False

    def priority_of(self, nodes: Iterable[str]) -> int:
        """Return the priority of a process holding ``nodes`` (the highest of theirs)."""
        return max((self.fifo_priority.get(n, self.default_priority) for n in nodes), default=0)

    def cpus_of(self, nodes: Iterable[str]) -> set[int]:
        """Return the CPUs of a process holding ``nodes`` (the union; empty: unrestricted)."""
        return {cpu for n in nodes for cpu in self.cpus.get(n, ())}

    def is_default(self) -> bool:
        """Return True when no measure is asked for."""
        return self == RealtimeOptions()


def _priority(key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) \
            or not 0 <= value <= MAX_FIFO_PRIORITY:
        raise ConfigError(f"{key}={value!r} must be an integer from 0 (SCHED_OTHER) to "
                          f"{MAX_FIFO_PRIORITY}")
    return value


def _cpu_list(key: str, value: Any, cpu_count: int) -> tuple[int, ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{key}={value!r} must be a non-empty list of CPU indices")
    for cpu in value:
        if isinstance(cpu, bool) or not isinstance(cpu, int) or not 0 <= cpu < cpu_count:
            raise ConfigError(f"{key}: CPU {cpu!r} must be an integer from 0 to "
                              f"{cpu_count - 1} (this machine has {cpu_count} CPUs)")
    return tuple(sorted(set(value)))


def _priorities(value: Any) -> tuple[dict[str, int], int]:
    if isinstance(value, Mapping):
        return {str(n): _priority(f"realtime.fifo_priority.{n}", p)
                for n, p in value.items()}, 0
    return {}, _priority("realtime.fifo_priority", value)


def options_from_mapping(data: Any, *, cpu_count: int | None = None) -> RealtimeOptions:
    """Validate a scenario's ``realtime`` mapping (see the module docstring).

    Args:
        data: The mapping (None: no measures).
        cpu_count: CPUs the indices may name (None: this machine's).

    Raises:
        ConfigError: an unknown key or a bad value (the message names key, value and limit).
    """
    if data is None:
        return RealtimeOptions()
    if not isinstance(data, Mapping):
        raise ConfigError(f"realtime={data!r} must be a mapping with keys {', '.join(_KEYS)}")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise ConfigError(f"unknown realtime keys {unknown}; allowed: {', '.join(_KEYS)}")
    count = cpu_count or os.cpu_count() or 1
    cpus = data.get("cpus") or {}
    if not isinstance(cpus, Mapping):
        raise ConfigError(f"realtime.cpus={cpus!r} must be a mapping of node name to CPU list")
    mode = data.get("gc", "default")
    if mode not in GC_MODES:
        raise ConfigError(f"realtime.gc={mode!r} is not one of {', '.join(GC_MODES)}")
    lock = data.get("mlockall", False)
    if not isinstance(lock, bool):
        raise ConfigError(f"realtime.mlockall={lock!r} must be true or false")
    priorities, default = _priorities(data.get("fifo_priority", 0))
    return RealtimeOptions(
        fifo_priority=priorities, default_priority=default,
        cpus={str(n): _cpu_list(f"realtime.cpus.{n}", c, count) for n, c in cpus.items()},
        gc=str(mode), mlockall=lock)


def to_environment(options: RealtimeOptions) -> dict[str, str]:
    """Return the environment that passes ``options`` to node processes ({} for defaults)."""
    if options.is_default():
        return {}
    data = {"fifo_priority": dict(options.fifo_priority) or options.default_priority,
            "cpus": {n: list(c) for n, c in options.cpus.items()}, "gc": options.gc,
            "mlockall": options.mlockall}
    return {REALTIME_ENV: json.dumps(data)}


def from_environment(environ: Mapping[str, str] | None = None) -> RealtimeOptions:
    """Return the options in ``$CNC_REALTIME`` (absent or empty: no measures).

    Raises:
        ConfigError: the variable is not valid JSON options.
    """
    text = (os.environ if environ is None else environ).get(REALTIME_ENV, "")
    if not text:
        return RealtimeOptions()
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError(f"${REALTIME_ENV}={text!r} is not JSON: {error}") from error
    return options_from_mapping(data)


def _threads() -> list[int]:
    """Return the thread ids of this process."""
    return sorted(int(p.name) for p in Path("/proc/self/task").iterdir())


def _apply_fifo(priority: int) -> str:
    threads = _threads()
    try:
        for tid in threads:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as error:
        return f"SCHED_FIFO priority {priority} refused ({error.strerror})"
    return f"SCHED_FIFO priority {priority} applied to {len(threads)} threads"


def _apply_cpus(cpus: set[int]) -> str:
    threads = _threads()
    try:
        for tid in threads:
            os.sched_setaffinity(tid, cpus)
    except OSError as error:
        return f"CPU affinity {sorted(cpus)} refused ({error.strerror})"
    return f"CPU affinity {sorted(cpus)} applied to {len(threads)} threads"


def _apply_mlockall() -> str:
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        return f"mlockall refused ({os.strerror(ctypes.get_errno())})"
    return "mlockall(MCL_CURRENT | MCL_FUTURE) applied"


def _apply_gc(mode: str) -> str:
    gc.collect()
    gc.freeze()
    if mode == "off":
        gc.disable()
        return f"gc: {gc.get_freeze_count()} objects frozen, collection disabled"
    gc.set_threshold(GC_RAISED_THRESHOLD, *gc.get_threshold()[1:])
    return (f"gc: {gc.get_freeze_count()} objects frozen, young-generation threshold "
            f"{GC_RAISED_THRESHOLD}")


def apply_options(options: RealtimeOptions, nodes: Iterable[str],
                  log: Callable[[str], None]) -> list[str]:
    """Apply ``options`` to this process, which holds ``nodes``; log and return one line each.

    Call once the nodes are built (start-up done): every thread gets the scheduling and the
    affinity, the heap built so far is frozen. A refused measure (no permission) is logged
    and skipped.
    """
    names = sorted(nodes)
    lines: list[str] = []
    priority, cpus = options.priority_of(names), options.cpus_of(names)
    if priority > 0:
        lines.append(_apply_fifo(priority))
    if cpus:
        lines.append(_apply_cpus(cpus))
    if options.mlockall:
        lines.append(_apply_mlockall())
    if options.gc != "default":
        lines.append(_apply_gc(options.gc))
    for line in lines:
        log(f"realtime ({', '.join(names)}): {line}")
    return lines
