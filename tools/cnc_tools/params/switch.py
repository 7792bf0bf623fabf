"""Switch every axis to a law at one common future sample: ``cnc switch``.

::

    cnc switch tseec                          every axis of the machine
    cnc switch zpetc --axes x y
    cnc switch tseec --set tseec.gain=0.9     with law parameters, on every axis
    cnc switch p --margin 0.5                 schedule further ahead (a loaded machine)

Either every axis switches at the same sample k_s, each with its bumpless handover, or none
does. The protocol (the node side is :mod:`cnc_axis_control.switching`):

1. Discover: the plant's ``joint_states`` give the machine's axes and the newest sample; each
   axis node's parameter services give the declared types and the current values.
2. Validate every axis first, with the node's own code (ranges, typed settings, the law's
   build against the axis's model and gains); if any axis refuses, nothing is sent.
3. Commit: k_s = newest sample + ceil(margin x the sample rate measured on the stream, which
   lockstep runs need: they go faster or slower than the wall clock). One
   ``set_parameters_atomically([switch.at_sample=k_s, controller=LAW, ...])`` per axis node,
   all sent before any answer is awaited.
4. If an axis refuses (k_s already passed there, or its values changed since step 2) or does
   not answer, the axes that took it are cancelled (``switch.at_sample=-1`` with their old
   values, before k_s). When every refusal is a k_s that came too late, the switch is sent
   again with the margin doubled (up to ``LATE_RETRIES`` times); otherwise the command exits 1
   naming the axis and the reason. Once every axis took it, it waits until the plant's samples
   pass k_s and exits 0.

Per-axis ``cnc param set`` keeps working as before (effective from the next sample).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import try_shutdown
from sensor_msgs.msg import JointState

from cnc_axis_control.errors import ControllerError
from cnc_axis_control.registry import build_law
from cnc_axis_control.settings import axis_settings, context_of, node_specs
from cnc_axis_control.switching import AT_SAMPLE, LATE, NOW
from cnc_common.cdr import decode_joint_state
from cnc_common.interface import JOINT_STATES_TOPIC, check_in_range
from cnc_tools.params.tool import (
    CLI_TIMEOUT_S,
    ParamToolError,
    get_parameters,
    list_parameters,
    parameter_client,
    wait_for,
)
from cnc_tools.params.values import ParamValueError, unknown_names, value_for

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from rclpy.node import Node

__all__ = ["DEFAULT_MARGIN_S", "SwitchOutcome", "local_problem", "main", "switch_axes",
           "switch_sample", "switch_sequence"]

DEFAULT_MARGIN_S = 0.25
"""Default time from the newest sample to k_s, s: the requests' way to every axis node."""
MIN_MARGIN_SAMPLES = 5
LATE_RETRIES = 3
"""Times a switch that reached an axis after k_s is cancelled and sent again, the margin doubled
each time (a loaded machine; lockstep runs go faster than the wall clock)."""
_RATE_SPAN_S = 0.05  # the sample rate is measured over at least this long
_PROBE_S = 1.0  # wait for one probe answer before sending the next


@dataclass
class SwitchOutcome:
    """What ``cnc switch`` did.

    Attributes:
        at_sample: k_s, or None when nothing was sent.
        refused: axis -> the node's (or the local check's) reason; empty when all switched.
        cancelled: axes whose accepted switch was cancelled again.
    """

    at_sample: int | None
    refused: dict[str, str] = field(default_factory=dict)
    cancelled: list[str] = field(default_factory=list)

    @property
    def switched(self) -> bool:
        """True when every axis took the switch."""
        return self.at_sample is not None and not self.refused


def switch_sample(newest: int, rate: float, margin: float) -> int:
    """Return k_s: ``margin`` seconds (at ``rate`` samples/s) after sample ``newest``.

    Raises:
        ValueError: the margin or the rate is not positive and finite.
    """
    if not math.isfinite(margin) or margin <= 0.0:
        raise ValueError(f"switch margin={margin} s must be positive and finite")
    if not math.isfinite(rate) or rate <= 0.0:
        raise ValueError(f"sample rate={rate} samples/s must be positive and finite")
    return newest + max(math.ceil(margin * rate), MIN_MARGIN_SAMPLES)


def local_problem(axis: str, values: Mapping[str, object],
                  changes: Mapping[str, object]) -> str | None:
    """Return why axis ``axis`` (current parameter ``values``) refuses ``changes``, or None.

    The same checks as the axis node's own: ranges and choices, typed settings, the law's
    build (its model, preview and stability checks).
    """
    specs = node_specs()
    for name, value in changes.items():
        spec = specs.get(name)
        reason = None if spec is None else check_in_range(spec, value)
        if reason is not None:
            return f"axis {axis}: {reason}"
    try:
        settings = axis_settings({**values, **changes})
        build_law(settings.controller, context_of(settings))
    except ControllerError as error:
        return str(error)
    return None


class _SampleWatch:
    """The plant's joint_states: the machine's axes and (stamp s, monotonic s) of the samples."""

    def __init__(self, node: Node) -> None:
        self.first: tuple[float, float] | None = None
        self.newest: tuple[float, float] | None = None
        self.axes: list[str] = []
        # Best effort: a reader that adds no acknowledgements to the plant's per-sample writer.
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_sample, qos, raw=True)

    def _on_sample(self, data: bytes) -> None:
        msg = decode_joint_state(data)
        self.axes = list(msg.name)
        self.newest = (msg.sec + 1e-9 * msg.nanosec, time.monotonic())
        self.first = self.first or self.newest

    def restart(self) -> None:
        """Forget the samples seen so far (measure the rate from now on)."""
        self.first = self.newest = None

    def sample(self, ts: float) -> int | None:
        """Return the newest sample index at sample time ``ts`` (s), or None before any."""
        return None if self.newest is None else round(self.newest[0] / ts)

    def rate(self, ts: float) -> float | None:
        """Samples per second over the watch, or None while it spans under 50 ms."""
        if self.first is None or self.newest is None:
            return None
        (s0, t0), (s1, t1) = self.first, self.newest
        return (s1 - s0) / ts / (t1 - t0) if t1 - t0 >= _RATE_SPAN_S and s1 > s0 else None


def _spin_until(node: Node, done: Any, what: str, timeout: float) -> None:
    """Spin ``node`` until ``done()`` is true, or raise ParamToolError after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            raise ParamToolError(f"{what} within {timeout} s")
        rclpy.spin_once(node, executor=node.executor, timeout_sec=0.02)


def _axis_changes(node: Node, target: str, law: str, sets: Sequence[tuple[str, str]],
                  timeout: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """Return (current values of every parameter, typed changes) of one axis node."""
    described = dict(list_parameters(node, target, timeout=timeout))
    problem = unknown_names(target, [name for name, _ in sets], described)
    if problem is not None:
        raise ParamToolError(problem)
    values = get_parameters(node, target, list(described), timeout=timeout)
    _prove_atomic(node, target, timeout)
    try:
        changes = {name: value_for(name, text, int(described[name].type)) for name, text in sets}
    except ParamValueError as error:
        raise ParamToolError(f"{target}: {error}") from error
    return values, {"controller": law, **changes}


def _prove_atomic(node: Node, target: str, timeout: float) -> None:
    """Make sure ``target``'s set_parameters_atomically service answers us before the switch.

    Each parameter service matches its reply path on its own, and a first reply can be lost
    (see :mod:`cnc_tools.params.tool`); an empty atomic call changes nothing on the axis node
    (no handover either), so it is repeated until an answer comes back.
    """
    client = parameter_client(node, target, timeout)
    deadline = time.monotonic() + timeout
    while True:
        future = client.set_parameters_atomically([])
        rclpy.spin_until_future_complete(node, future, executor=node.executor,
                                         timeout_sec=_PROBE_S)
        if future.done():
            return
        if time.monotonic() > deadline:
            raise ParamToolError(f"{target} does not answer set_parameters_atomically within "
                                 f"{timeout} s")


def _commit(node: Node, targets: Mapping[str, str], changes: Mapping[str, dict[str, Any]],
            at_sample: int, timeout: float) -> dict[str, str | None]:
    """Send every axis its atomic change for ``at_sample``; return axis -> refusal or None."""
    futures = {}
    for axis, target in targets.items():
        params = [Parameter(AT_SAMPLE, value=at_sample)]
        params += [Parameter(name, value=value) for name, value in changes[axis].items()]
        futures[axis] = parameter_client(node, target, timeout).set_parameters_atomically(params)
    answers: dict[str, str | None] = {}
    for axis, future in futures.items():
        try:
            result = wait_for(node, future, f"{targets[axis]} switch", timeout).result
        except ParamToolError as error:
            answers[axis] = str(error)
            continue
        answers[axis] = None if result.successful else str(result.reason)
    return answers


def _cancel(node: Node, targets: Mapping[str, str], old: Mapping[str, dict[str, Any]],
            timeout: float) -> list[str]:
    """Cancel the scheduled switch of each axis in ``targets``, restoring ``old`` values."""
    answers = _commit(node, targets, old, NOW, timeout)
    return [axis for axis, problem in answers.items() if problem is None]


def switch_axes(node: Node, law: str, *, axes: Sequence[str] | None = None,
                sets: Sequence[tuple[str, str]] = (), margin: float = DEFAULT_MARGIN_S,
                timeout: float = CLI_TIMEOUT_S, validate: bool = True) -> SwitchOutcome:
    """Switch ``axes`` (default: every axis in joint_states) to ``law`` at one common sample.

    Args:
        node: The calling node.
        law: The law's registry name.
        axes: Axis names (nodes ``/axis_<name>``), or None for every machine axis.
        sets: Law parameters as (name, command-line word), set in the same call.
        margin: Time from the newest sample to k_s, s.
        timeout: Bound of each wait (discovery, each answer), s.
        validate: Check every axis locally before sending (False leaves it to the nodes,
            whose refusal then cancels the others: the path a test exercises).

    Raises:
        ParamToolError: no samples, an unknown axis or parameter, a value of the wrong type.
    """
    executor = node.executor  # held for the whole switch: a node keeps only a weak reference
    if executor is None:
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
    watch = _SampleWatch(node)
    _spin_until(node, lambda: watch.newest is not None, f"no {JOINT_STATES_TOPIC} from the "
                "plant (is the graph running?)", timeout)
    chosen = list(axes) if axes else list(watch.axes)
    missing = [axis for axis in chosen if axis not in watch.axes]
    if missing:
        raise ParamToolError(f"axes {missing} are not machine axes; the plant has {watch.axes}")
    targets = {axis: f"/axis_{axis}" for axis in chosen}
    current: dict[str, dict[str, Any]] = {}
    changes: dict[str, dict[str, Any]] = {}
    for axis, target in targets.items():
        current[axis], changes[axis] = _axis_changes(node, target, law, sets, timeout)
    if validate:
        refused = {axis: problem for axis in chosen
                   if (problem := local_problem(axis, current[axis], changes[axis])) is not None}
        if refused:
            return SwitchOutcome(None, refused)
    ts = float(current[chosen[0]]["ts"])
    for attempt in range(LATE_RETRIES + 1):
        outcome = _commit_at_common_sample(node, watch, targets, current, changes,
                                           ts=ts, margin=margin * 2**attempt, timeout=timeout)
        late = bool(outcome.refused) and all(LATE in r for r in outcome.refused.values())
        if not late or attempt == LATE_RETRIES:
            break
        node.get_logger().warning(f"switch: sample {outcome.at_sample} came too late to "
                                  f"{', '.join(outcome.refused)}; cancelled, sending again "
                                  f"with a margin of {margin * 2 ** (attempt + 1):g} s")
    return outcome


def _commit_at_common_sample(node: Node, watch: _SampleWatch, targets: Mapping[str, str],
                             current: Mapping[str, dict[str, Any]],
                             changes: Mapping[str, dict[str, Any]], *, ts: float, margin: float,
                             timeout: float) -> SwitchOutcome:
    """Step 3 and 4 of the protocol once: commit at k_s ``margin`` s ahead, or cancel."""
    watch.restart()
    _spin_until(node, lambda: watch.rate(ts) is not None, "no sample rate from the plant's "
                f"{JOINT_STATES_TOPIC}", timeout)
    at_sample = switch_sample(watch.sample(ts) or 0, watch.rate(ts) or 0.0, margin)
    answers = _commit(node, targets, changes, at_sample, timeout)
    refused = {axis: problem for axis, problem in answers.items() if problem is not None}
    if not refused:
        _spin_until(node, lambda: (watch.sample(ts) or 0) >= at_sample,
                    f"the plant did not reach sample {at_sample}", timeout)
        return SwitchOutcome(at_sample)
    took = {axis: targets[axis] for axis in answers if axis not in refused
            or "no answer" in str(refused[axis])}
    old = {axis: {name: current[axis][name] for name in changes[axis]} for axis in took}
    return SwitchOutcome(at_sample, refused, _cancel(node, took, old, timeout))


def parse_sets(words: Sequence[str]) -> list[tuple[str, str]]:
    """Split ``NAME=VALUE`` words into (name, value word) pairs.

    Raises:
        ParamToolError: a word without ``=``.
    """
    pairs = []
    for word in words:
        name, sep, value = word.partition("=")
        if not sep or not name:
            raise ParamToolError(f"--set {word!r} must be NAME=VALUE, e.g. tseec.gain=0.9")
        pairs.append((name, value))
    return pairs


def report(outcome: SwitchOutcome, law: str) -> tuple[int, str]:
    """Return (exit code, message) of a switch outcome."""
    if outcome.switched:
        return 0, f"switched to {law} at sample {outcome.at_sample}"
    lines = [f"refused, no axis switched: {_named(axis, reason)}"
             for axis, reason in outcome.refused.items()]
    if outcome.cancelled:
        lines.append(f"cancelled the switch at sample {outcome.at_sample} on axes "
                     f"{', '.join(outcome.cancelled)}")
    return 1, "\n".join(lines)


def _named(axis: str, reason: str) -> str:
    """Return ``reason`` starting with the axis it concerns."""
    return reason if reason.startswith(f"axis {axis}") else f"axis {axis}: {reason}"


def main(laws: str | Sequence[str], *, axes: Sequence[str] | None = None,
         sets: Sequence[str] = (), margin: float = DEFAULT_MARGIN_S,
         timeout: float = CLI_TIMEOUT_S, every: float = 1.0) -> int:
    """``cnc switch LAW [LAW ...] [--axes ...] [--set NAME=VALUE ...] [--every S]``.

    Each law of a sequence switches ``every`` s of samples after the one before it (the plant's
    sample clock, not this process's), from one node, so that the graph is discovered once; a
    refused switch ends the sequence. Returns the exit code.
    """
    sequence = [laws] if isinstance(laws, str) else list(laws)
    for name, value in (("--margin", margin), ("--timeout", timeout), ("--every", every)):
        if not math.isfinite(value) or value <= 0.0:
            print(f"error: {name}={value} s must be positive and finite", file=sys.stderr)
            return 2
    rclpy.init(args=[])
    node = rclpy.create_node("cnc_switch")
    try:
        return switch_sequence(node, sequence, axes=axes, sets=parse_sets(sets),
                                margin=margin, timeout=timeout, every=every)
    except ParamToolError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        try_shutdown()


def switch_sequence(node: Node, sequence: Sequence[str], *, axes: Sequence[str] | None,
                     sets: Sequence[tuple[str, str]], margin: float, timeout: float,
                     every: float) -> int:
    """Switch to each law of ``sequence`` in turn, ``every`` s of samples apart; exit code."""
    executor = node.executor  # held for the whole sequence: a node keeps only a weak reference
    if executor is None:
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
    watch = _SampleWatch(node)  # one reader of the plant's samples for the whole sequence
    ts = _sample_time(node, watch, timeout) if len(sequence) > 1 else 0.0
    previous: int | None = None
    for law in sequence:
        if previous is not None:
            target = previous + round((every - margin) / ts)
            _spin_until(node, lambda at=target: (watch.sample(ts) or 0) >= at,
                        f"the plant did not reach sample {target}", timeout + every)
        outcome = switch_axes(node, law, axes=axes, sets=sets, margin=margin, timeout=timeout)
        code, message = report(outcome, law)
        print(message, file=sys.stdout if code == 0 else sys.stderr, flush=True)
        if code != 0:
            return code
        previous = outcome.at_sample or 0
    return 0


def _sample_time(node: Node, watch: _SampleWatch, timeout: float) -> float:
    """Return the plant's sample time from the first axis node's ``ts`` parameter, s."""
    _spin_until(node, lambda: watch.newest is not None, f"no {JOINT_STATES_TOPIC}", timeout)
    return float(get_parameters(node, f"/axis_{watch.axes[0]}", ["ts"], timeout=timeout)["ts"])
