"""Start a graph of nodes, isolated (one process per node) or composed (one process).

The launcher supervises the graph: Ctrl-C or the death of any node shuts everything down, and
the exit code says whether the run succeeded. Every fault (a node's own, or a node's death seen
here) goes to the run's fault log ``<workdir>/faults.log`` (:mod:`cnc_common.faults`), which the
nodes still running read as they keep what they have.

Isolated mode runs ``install/<pkg>/lib/<pkg>/<exe> --ros-args -r __node:=<name> --params-file
<file>``, exactly what ``ros2 run`` does. Composed mode runs
:mod:`cnc_tools.launching.composed`, which builds every node in one process on one EventsExecutor.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from cnc_common.faults import FAULT_FILE_ENV, append_fault
from cnc_tools.launching.workspace import executable, node_environment

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ["EXECUTIONS", "FAULT_LOG", "Graph", "NodeLaunch", "Supervisor", "launch", "subset"]

EXECUTIONS = ("isolated", "composed")
_POLL_S = 0.02
# Per escalation step (SIGINT, SIGTERM, SIGKILL) after a node died. The nodes still running
# keep what they have (the monitor's results and trace up to the fault, tens of ms) right
# after SIGINT, ignoring SIGINT and SIGTERM meanwhile (cnc_common.ros_interface.run_nodes).
FAULT_STOP_S = 0.4
FAULT_LOG = "faults.log"


@dataclass(frozen=True)
class NodeLaunch:
    """One node of a graph.

    Attributes:
        name: Node name (remapped with ``__node``).
        package: ROS package that installs the executable.
        executable: Console script name in install/<package>/lib/<package>/.
        factory: ``module:Class`` building the node in composed mode.
        params_files: ROS params files passed with ``--params-file``.
    """

    name: str
    package: str
    executable: str
    factory: str
    params_files: tuple[Path, ...] = ()

    def ros_args(self) -> list[str]:
        """Return the ``--ros-args`` part of the node's command line."""
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        for path in self.params_files:
            args += ["--params-file", str(path)]
        return args


@dataclass(frozen=True)
class Graph:
    """The nodes to start together."""

    nodes: tuple[NodeLaunch, ...]
    extra_env: dict[str, str] = field(default_factory=dict)


def subset(graph: Graph, names: Sequence[str]) -> Graph:
    """Return the part of ``graph`` with the nodes ``names`` (the rest runs on another host).

    Raises:
        ValueError: a name is not a node of the graph, or none is given.
    """
    known = [node.name for node in graph.nodes]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise ValueError(f"--nodes {','.join(names)}: {', '.join(unknown) or 'nothing'} is not "
                         f"a node of this graph; its nodes are {', '.join(known)}")
    return Graph(tuple(n for n in graph.nodes if n.name in names), graph.extra_env)


def _describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class Supervisor:
    """Watches named child processes; the first failure stops them all."""

    def __init__(self, processes: dict[str, subprocess.Popen[bytes]], *, grace: float,
                 fault_log: Path | None = None) -> None:
        """Supervise ``processes`` (by name); stragglers get ``grace`` s after a clean end.

        A node's death is appended to ``fault_log`` (None: nowhere) before the graph stops.
        """
        self.processes = processes
        self.grace = grace
        self.fault_log = fault_log
        self.exit_codes: dict[str, int] = {}

    def _fault(self, text: str) -> None:
        print(text, file=sys.stderr, flush=True)
        if self.fault_log is not None:
            append_fault(self.fault_log, text)

    def _alive(self) -> list[str]:
        return [n for n, p in self.processes.items() if n not in self.exit_codes]

    def stop(self, *, timeout: float = 2.0) -> None:
        """Stop every live child: SIGINT, then SIGTERM, then SIGKILL, each after ``timeout``."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [self.processes[n] for n in self._alive() if self.processes[n].poll() is None]
            for process in alive:
                process.send_signal(sig)
            deadline = time.monotonic() + timeout
            while alive and time.monotonic() < deadline:
                alive = [p for p in alive if p.poll() is None]
                time.sleep(_POLL_S)
            if not alive:
                break
        for name, process in self.processes.items():
            self.exit_codes.setdefault(name, process.wait())

    def run(self) -> int:
        """Wait for the graph to end; return 0 when every node finished cleanly."""
        first_clean: float | None = None
        try:
            while True:
                for name in self._alive():
                    code = self.processes[name].poll()
                    if code is None:
                        continue
                    self.exit_codes[name] = code
                    if code != 0:
                        self._fault(f"launcher: node {name} died ({_describe_exit(code)}); "
                                    "stopping the graph")
                        # The graph is already broken: stop it fast rather than politely.
                        self.stop(timeout=FAULT_STOP_S)
                        return 1
                    first_clean = first_clean or time.monotonic()
                if not self._alive():
                    return 0
                if first_clean is not None and time.monotonic() - first_clean > self.grace:
                    self._fault(f"launcher: nodes {', '.join(self._alive())} did not finish "
                                f"within {self.grace} s of the others; stopping the graph")
                    self.stop()
                    return 1
                time.sleep(_POLL_S)
        except KeyboardInterrupt:
            print("launcher: interrupted; stopping the graph", file=sys.stderr, flush=True)
            self.stop()
            return 130


def _interrupt(signum: int, frame: object) -> None:
    """Treat SIGTERM like Ctrl-C, so the graph is shut down in order."""
    del signum, frame
    raise KeyboardInterrupt


def _spawn(command: Sequence[str], env: dict[str, str]) -> subprocess.Popen[bytes]:
    # A session of its own: the terminal's Ctrl-C reaches only the launcher, which forwards it.
    return subprocess.Popen(list(command), env=env, start_new_session=True)


def start_isolated(graph: Graph, env: dict[str, str]) -> dict[str, subprocess.Popen[bytes]]:
    """Start one process per node, as ``ros2 run`` would."""
    return {
        node.name: _spawn([str(executable(node.package, node.executable)), *node.ros_args()], env)
        for node in graph.nodes
    }


def start_composed(
    graph: Graph, env: dict[str, str], workdir: Path
) -> dict[str, subprocess.Popen[bytes]]:
    """Start every node in one process (one executor)."""
    spec = [{"factory": n.factory, "args": n.ros_args()} for n in graph.nodes]
    path = workdir / "composed_graph.json"
    path.write_text(json.dumps(spec, indent=1))
    name = "composed(" + ",".join(n.name for n in graph.nodes) + ")"
    return {name: _spawn([sys.executable, "-m", "cnc_tools.launching.composed", str(path)], env)}


def launch(graph: Graph, *, execution: str = "isolated", grace: float = 10.0,
           workdir: Path | None = None) -> int:
    """Run ``graph`` to its end and return the exit code (0 success, 1 fault, 130 Ctrl-C).

    Raises:
        ValueError: ``execution`` is not one of :data:`EXECUTIONS`.
    """
    if execution not in EXECUTIONS:
        raise ValueError(f"execution {execution!r} is unknown; use one of {', '.join(EXECUTIONS)}")
    env = node_environment()
    env.update(graph.extra_env)
    with tempfile.TemporaryDirectory(prefix="cnc_launch_") as tmp:
        where = workdir or Path(tmp)
        fault_log = where / FAULT_LOG
        fault_log.unlink(missing_ok=True)
        env[FAULT_FILE_ENV] = str(fault_log)
        if execution == "isolated":
            processes = start_isolated(graph, env)
        else:
            processes = start_composed(graph, env, where)
        supervisor = Supervisor(processes, grace=grace, fault_log=fault_log)
        # SIGINT explicitly too: a process started in the background of a script (or by a
        # pytest-xdist worker) inherits SIGINT ignored, and Ctrl-C or `kill -INT` would then
        # not stop the graph.
        previous = {sig: signal.signal(sig, handler) for sig, handler in (
            (signal.SIGTERM, _interrupt), (signal.SIGINT, signal.default_int_handler))}
        try:
            return supervisor.run()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            supervisor.stop()
