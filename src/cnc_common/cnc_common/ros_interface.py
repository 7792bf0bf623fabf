"""The machine's interface on ROS 2: QoS profiles, parameter declaration and the node runner.

This is the only shared module that imports rclpy; the pure contract is
:mod:`cnc_common.interface`.
"""

from __future__ import annotations

import difflib
import os
import signal
import sys
import threading
import time
from typing import TYPE_CHECKING, Any

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.utilities import ok, try_shutdown

from cnc_common.faults import record_fault
from cnc_common.interface import JOINT_STATES_TOPIC, ParamSpec, check_in_range
from cnc_common.realtime import apply_options, from_environment

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Mapping, Sequence

    from rclpy.context import Context

__all__ = [
    "ACK_TIMEOUT",
    "DISPLAY_QOS",
    "LATCHED_QOS",
    "NEWEST_QOS",
    "REFERENCE_QOS",
    "STREAM_QOS",
    "GraphNode",
    "check_overrides_declared",
    "declare_specs",
    "make_executor",
    "parameter_values",
    "run_nodes",
    "undeclared_overrides",
]

# How long tearing a finished node down may take before the process exits regardless.
TEARDOWN_TIMEOUT_S = 3.0
# How long a finishing node waits for its last messages to be acknowledged.
ACK_TIMEOUT = Duration(seconds=1.0)
# Per-sample streams: reliable, and deep enough (seconds of samples) that a subscriber whose side
# of discovery completes late still gets every sample from the writer's history.
STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE
)
# The axis nodes' joint_states: only the newest sample matters. In lockstep one sample is
# outstanding at a time, so nothing is lost; in real time an axis that fell behind (a stall)
# answers the newest sample next instead of working through a backlog of stale ones.
NEWEST_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
)
# The axes' display topics: best effort, so a slow view never holds a writer back; a few seconds
# of displayed samples deep.
DISPLAY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=256, reliability=ReliabilityPolicy.BEST_EFFORT
)
# Reference chunks: late subscribers get the recent chunks (the interpolator stays a few ahead).
REFERENCE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=64,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# Programs, models: one message that every late joiner must see.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

_PARAMETER_TYPES: dict[type, Parameter.Type] = {
    bool: Parameter.Type.BOOL,
    int: Parameter.Type.INTEGER,
    float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING,
}


def _parameter_type(spec: ParamSpec) -> Parameter.Type:
    if isinstance(spec.default, list):
        if spec.default and isinstance(spec.default[0], str):
            return Parameter.Type.STRING_ARRAY
        return Parameter.Type.DOUBLE_ARRAY
    return _PARAMETER_TYPES[type(spec.default)]


def descriptor_of(spec: ParamSpec) -> ParameterDescriptor:
    """Build the ROS descriptor (description with unit, range, read-only) of a spec."""
    descriptor = ParameterDescriptor(
        name=spec.name,
        type=_parameter_type(spec).value,
        description=spec.full_description(),
        read_only=spec.read_only,
    )
    if spec.choices:
        descriptor.additional_constraints = "one of: " + ", ".join(spec.choices)
    has_range = spec.minimum is not None and spec.maximum is not None
    if has_range and isinstance(spec.default, float):
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=spec.minimum, to_value=spec.maximum, step=0.0)
        ]
    elif has_range and isinstance(spec.default, int) and not isinstance(spec.default, bool):
        descriptor.integer_range = [
            IntegerRange(
                from_value=int(spec.minimum or 0), to_value=int(spec.maximum or 0), step=1
            )
        ]
    return descriptor


def declare_specs(node: Node, specs: Iterable[ParamSpec]) -> None:
    """Declare every spec on ``node`` with its descriptor; overrides come from the command line.

    Raises:
        ValueError: an override is outside its spec's range or choices.
    """
    for spec in specs:
        if isinstance(spec.default, list) and not spec.default:
            # An empty list has no type of its own: declare the type; unset reads as [].
            node.declare_parameter(spec.name, _parameter_type(spec), descriptor_of(spec))
            continue
        node.declare_parameter(spec.name, spec.default, descriptor=descriptor_of(spec))
        reason = check_in_range(spec, node.get_parameter(spec.name).value)
        if reason is not None:
            raise ValueError(f"{node.get_name()}: {reason}")


def parameter_values(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Return the current value of every spec (an unset list parameter reads as [])."""
    values = {}
    for spec in specs:
        value = node.get_parameter_or(spec.name).value
        values[spec.name] = [] if value is None and isinstance(spec.default, list) else value
    return values


def range_check(
    specs: Mapping[str, ParamSpec], params: Sequence[Parameter]
) -> SetParametersResult | None:
    """Return a rejection for the first parameter outside its spec's range or choices."""
    for param in params:
        spec = specs.get(param.name)
        if spec is None:
            continue
        reason = check_in_range(spec, param.value)
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
    return None


def undeclared_overrides(overrides: Iterable[str], declared: Iterable[str]) -> str | None:
    """Return the error naming start-up overrides (``-p``, params file) no spec declares.

    ROS keeps such overrides silently (a typo like ``min_subscriber:=4`` would surface much
    later as another fault); the runner refuses them instead. Close matches are suggested.
    """
    known = sorted(set(declared))
    unknown = sorted(set(overrides) - set(known))
    if not unknown:
        return None
    parts = []
    for name in unknown:
        close = difflib.get_close_matches(name, known, n=1)
        parts.append(f"{name!r} (did you mean {close[0]!r}?)" if close else repr(name))
    return (f"undeclared parameter override(s) {', '.join(parts)}: the node declares no such "
            "parameter (see its declaration table or `cnc param list`)")


def check_overrides_declared(node: Node) -> None:
    """Refuse the node's start-up overrides that it has not declared (after its constructor).

    Raises:
        ValueError: names every undeclared override.
    """
    # rclpy keeps the command line's and params files' values for this node in
    # _parameter_overrides (no public accessor); declared ones are in _parameters.
    reason = undeclared_overrides(node._parameter_overrides, node._parameters)
    if reason is not None:
        raise ValueError(f"{node.get_name()}: {reason}")


class GraphNode(Node):
    """A node of the contouring graph: it can finish (cleanly or with a fault) on its own.

    ``finished`` completes with None on a clean end and with the fault text otherwise; the runner
    turns that into the process exit code.
    """

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        """Create the node; ``kwargs`` go to :class:`rclpy.node.Node`."""
        super().__init__(node_name, **kwargs)
        self.finished: Future = Future()

    def declare_table(self, specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
        """Declare ``specs`` and refuse later changes outside their ranges or choices.

        Returns:
            The specs by name.
        """
        table = {spec.name: spec for spec in specs}
        declare_specs(self, table.values())
        self.add_on_set_parameters_callback(
            lambda params: range_check(table, params) or SetParametersResult(successful=True)
        )
        return table

    def fault_if_plant_silent(self, who: str, last: float, timeout: float, k: int) -> None:
        """Finish with a fault naming the plant when no sample arrived since ``last`` (monotonic).

        Args:
            who: The node, for the message.
            last: time.monotonic() of the last joint_states sample.
            timeout: Allowed silence, s.
            k: The last sample index seen, for the message.
        """
        if time.monotonic() - last > timeout:
            self.finish(f"{who}: fault: no {JOINT_STATES_TOPIC} from the plant for {timeout} s "
                        f"after sample {k}")

    def finish(self, fault: str | None = None) -> None:
        """Mark the node finished, with ``fault`` describing a failure (None: clean end).

        A fault also goes to the run's fault log (:mod:`cnc_common.faults`).
        """
        if not self.finished.done():
            if fault is not None:
                self.get_logger().error(fault)
                record_fault(fault)
            self.finished.set_result(fault)

    def interrupted(self, reason: str) -> None:
        """Called by the runner when the run ends before this node finished; default: nothing.

        The context is shut down by then: keep what the node has (files), publish nothing.

        Args:
            reason: Why the run ended (another node's fault in this process, or a signal).
        """


def make_executor(
    kind: str | None = None, *, context: Context | None = None
) -> rclpy.executors.Executor:
    """Return the executor ``kind`` or $CNC_EXECUTOR: ``events`` (default) or ``single``."""
    kind = kind or os.environ.get("CNC_EXECUTOR", "events")
    if kind == "single":
        return rclpy.executors.SingleThreadedExecutor(context=context)
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor  # noqa: PLC0415

        return EventsExecutor(context=context)
    raise ValueError(f"executor {kind!r} is unknown; use 'events' or 'single'")


def spin_until_finished(executor: rclpy.executors.Executor, nodes: Sequence[GraphNode]) -> int:
    """Spin until every node finished or one failed; return the process exit code."""
    for node in nodes:
        executor.add_node(node)
    while True:
        faults = [n.finished.result() for n in nodes if n.finished.done()]
        if any(f is not None for f in faults):
            return 1
        if len(faults) == len(nodes):
            return 0
        if not ok():  # SIGINT/SIGTERM shut the context down
            return 130
        pending = next(n for n in nodes if not n.finished.done())
        executor.spin_until_future_complete(pending.finished, timeout_sec=0.1)


def run_nodes(factories: Sequence[Callable[[], GraphNode]], args: list[str] | None = None) -> int:
    """Init rclpy, build the nodes, spin them to the end and shut down; return the exit code.

    This is the body of every executable's ``main`` (as ``ros2 run`` starts it) and of the
    composed launcher, which passes several factories.
    """
    rclpy.init(args=args)
    nodes: list[GraphNode] = []
    code = 1
    try:
        nodes = [factory() for factory in factories]
        for node in nodes:
            check_overrides_declared(node)
        apply_options(from_environment(), [n.get_name() for n in nodes],
                      nodes[0].get_logger().info)
        code = spin_until_finished(make_executor(), nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    except ValueError as error:  # configuration errors: one clear line, no traceback
        print(f"error: {error}", file=sys.stderr)
        code = 2
    finally:
        _interrupt_unfinished(nodes, code)
        _exit_if_teardown_hangs(code)
        for node in nodes:
            node.destroy_node()
        try_shutdown()
    return code


def _interrupt_unfinished(nodes: Sequence[GraphNode], code: int) -> None:
    """Let every node that has not finished keep what it has (:meth:`GraphNode.interrupted`).

    SIGINT and SIGTERM are ignored meanwhile: the launcher's next signal (it escalates every
    0.4 s after a fault) must not cut the files short; SIGKILL still ends a hung process.
    Afterwards they take their default actions again.
    """
    unfinished = [n for n in nodes if not n.finished.done()]
    if not unfinished:
        return
    faults = [n.finished.result() for n in nodes if n.finished.done()]
    reason = next((f for f in faults if f is not None),
                  "stopped by a signal before the end of the run" if code == 130
                  else f"the process ended with exit code {code} before the end of the run")
    _set_stop_signals(signal.SIG_IGN, signal.SIG_IGN)
    for node in unfinished:
        try:
            node.interrupted(reason)
        except Exception as error:  # one failure must not stop the others keeping theirs
            print(f"error: {node.get_name()}: keeping what it has failed: {error!r}",
                  file=sys.stderr, flush=True)
    _set_stop_signals(signal.default_int_handler, signal.SIG_DFL)


def _set_stop_signals(on_int: Any, on_term: Any) -> None:
    """Set the SIGINT and SIGTERM handlers (only the main thread may; elsewhere: nothing)."""
    try:
        signal.signal(signal.SIGINT, on_int)
        signal.signal(signal.SIGTERM, on_term)
    except ValueError:
        pass


def _exit_if_teardown_hangs(code: int, *, seconds: float = TEARDOWN_TIMEOUT_S) -> None:
    """Exit with ``code`` anyway if tearing down the middleware takes longer than ``seconds``.

    The run's outcome is decided by then; a teardown stuck in the middleware must not turn a
    finished node into one the launcher has to kill.
    """
    def force() -> None:
        print(f"warning: middleware teardown took over {seconds} s; exiting", file=sys.stderr,
              flush=True)
        os._exit(code)

    timer = threading.Timer(seconds, force)
    timer.daemon = True
    timer.start()
