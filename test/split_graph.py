"""Run the contouring graph split over the two hosts of a :class:`netns_helpers.NetnsPair`.

Each node is started as the README's node-by-node commands start it (``install/<pkg>/lib/<pkg>/
<exe> --ros-args -r __node:=<name> --params-file <file>``), inside the namespace of its host,
with the Fast DDS profile that :mod:`cnc_common.dds_profile` generates for that host's
interface. The params file is the one a ``cnc run`` of the same scenario wrote, so the split
graph runs exactly the single-host graph's configuration.
"""

from __future__ import annotations

import os
import subprocess
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from cnc_common.dds_profile import NetworkSetting, write_profile

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from netns_helpers import Host, NetnsPair

__all__ = ["EXECUTABLES", "SplitRun", "start_split", "wait_split"]

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = {
    "plant": ("cnc_sim_plant", "plant"),
    "axis_x": ("cnc_axis_control", "axis_controller"),
    "axis_y": ("cnc_axis_control", "axis_controller"),
    "interpolator": ("cnc_interpolator", "interpolator"),
    "contour_monitor": ("cnc_interpolator", "contour_monitor"),
}
MACHINE_NODES = ("plant", "axis_x", "axis_y")
WORKSTATION_NODES = ("interpolator", "contour_monitor")


@dataclass
class SplitRun:
    """A started split graph.

    Attributes:
        processes: Node name to process.
        logs: Node name to its output file.
        out_dir: Where the monitor writes results.json and trace.npz.
        started: time.monotonic() at start.
    """

    processes: dict[str, subprocess.Popen[str]]
    logs: dict[str, Path]
    out_dir: Path
    started: float

    def log(self, node: str) -> str:
        return self.logs[node].read_text()

    def all_logs(self) -> str:
        return "\n".join(f"--- {n}\n{self.log(n)}" for n in self.logs)


def _command(node: str, params_file: Path, extra: Sequence[str]) -> list[str]:
    package, exe = EXECUTABLES[node]
    return [str(ROOT / "install" / package / "lib" / package / exe), "--ros-args",
            "-r", f"__node:={node}", "--params-file", str(params_file), *extra]


def start_split(
    pair: NetnsPair,
    params_file: Path,
    out_dir: Path,
    *,
    setting: NetworkSetting,
    placement: Mapping[str, Sequence[str]] | None = None,
    overrides: Mapping[str, Sequence[str]] | None = None,
) -> SplitRun:
    """Start every node of ``params_file`` on its host of ``pair``.

    Args:
        pair: The two namespaces.
        params_file: A ``cnc run``'s params.yaml (every node's parameters).
        out_dir: Directory for profiles, logs, results.json and trace.npz.
        setting: The ``lan`` setting; each host gets it with its own interface.
        placement: ``machine`` / ``workstation`` to node names (default: plant and axes on the
            machine, interpolator and monitor on the workstation).
        overrides: Node name to extra ``--ros-args`` (e.g. ``["-p", "peer_timeout:=1.0"]``).
    """
    placement = placement or {"machine": MACHINE_NODES, "workstation": WORKSTATION_NODES}
    hosts: dict[str, Host] = {"machine": pair.machine, "workstation": pair.workstation}
    out_dir.mkdir(parents=True, exist_ok=True)
    processes: dict[str, subprocess.Popen[str]] = {}
    logs: dict[str, Path] = {}
    monitor = ["-p", f"results_file:={out_dir / 'results.json'}",
               "-p", f"trace_file:={out_dir / 'trace.npz'}"]
    for role, nodes in placement.items():
        host = hosts[role]
        profile_dir = out_dir / role
        profile_dir.mkdir(exist_ok=True)
        env = dict(os.environ)
        env.update(write_profile(replace(setting, interfaces=(host.interface,)), profile_dir))
        for node in nodes:
            extra = list((overrides or {}).get(node, ()))
            if node == "contour_monitor":
                extra = monitor + extra
            logs[node] = out_dir / f"{node}.log"
            processes[node] = host.start(_command(node, params_file, extra), env, logs[node])
    return SplitRun(processes, logs, out_dir, time.monotonic())


def wait_split(run: SplitRun, timeout: float) -> dict[str, int | None]:
    """Wait until every node exited or ``timeout`` s passed; return the exit codes."""
    deadline = run.started + timeout
    while time.monotonic() < deadline:
        if all(p.poll() is not None for p in run.processes.values()):
            break
        time.sleep(0.05)
    return {name: p.poll() for name, p in run.processes.items()}
