"""Record topics of the running graph into a rosbag2 (v9, mcap or sqlite3), without ros2 CLI.

``cnc record --out BAG [--topics T ...] [--storage mcap|sqlite3]`` subscribes (raw: the CDR
bytes go straight into the bag) to the named topics, or to every topic of the graph, as their
publishers appear; discovery is re-checked every ``DISCOVERY_PERIOD_S``. The subscriber mirrors
the publishers' reliability and durability (reliable only if every publisher is reliable,
transient-local only if every publisher is), and the publishers' offered QoS go into the bag's
metadata. Each message is stamped with its receive time (ns since the epoch). Ctrl-C or SIGTERM
stops the recording: the messages received so far are written and the bag is closed, so it
opens with the ``rosbags`` reader (or ``ros2 bag info``).
"""

from __future__ import annotations

import argparse
import functools
import importlib
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import rclpy
import rclpy.executors
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import try_shutdown
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

from cnc_tools.bags.options import STORAGE_NAMES, add_record_arguments

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence
    from types import FrameType

__all__ = ["BagSink", "RecorderNode", "drain_received", "main", "subscriber_qos", "to_bag_qos"]

PROGRESS_EVERY_S = 10.0  # s between progress lines of a long recording
DRAIN_QUIET_S = 0.25  # s: after a stop, the queue counts as drained once nothing came this long
DRAIN_MAX_S = 5.0  # s: the longest a stop keeps writing (a stop during a live run still ends)

DISCOVERY_PERIOD_S = 0.1
SUBSCRIBER_DEPTH = 10000  # messages the subscriber may queue (the stack's stream depth)
BAG_VERSION: Literal[9] = 9
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
assert tuple(STORAGES) == STORAGE_NAMES  # the options offer what the writer knows
_NS_PER_S = 1_000_000_000


def _qos_time(duration: Any) -> QosTime:
    sec, nsec = divmod(int(duration.nanoseconds), _NS_PER_S)
    return QosTime(sec=sec, nsec=nsec)


def to_bag_qos(profile: QoSProfile) -> Qos:
    """Return the rosbags form of an rclpy QoS profile (the enum values are the rmw ones)."""
    return Qos(
        history=QosHistory(int(profile.history)), depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def subscriber_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """Return a subscriber QoS compatible with every offered publisher QoS.

    Reliable only if every publisher is reliable (a reliable reader does not match a
    best-effort writer); transient-local only if every publisher is (same rule for durability).
    """
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIBER_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def message_class(msgtype: str) -> Any:
    """Return the Python class of ``pkg/msg/Name``.

    Raises:
        ValueError: the type is malformed or its package is not installed.
    """
    parts = msgtype.split("/")
    if len(parts) != 3:
        raise ValueError(f"message type {msgtype!r} is not of the form pkg/msg/Name")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError) as error:
        raise ValueError(f"message type {msgtype!r} is not installed: {error}") from error


@dataclass
class BagSink:
    """The open bag: one connection per topic, exact message counts.

    Attributes:
        path: Bag directory (must not exist yet).
        storage: ``mcap`` or ``sqlite3``.
    """

    path: Path
    storage: str = "mcap"
    typestore: Any = field(default_factory=lambda: get_typestore(Stores.ROS2_JAZZY))
    counts: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Create and open the bag.

        Raises:
            ValueError: the storage is unknown or the bag cannot be created.
        """
        if self.storage not in STORAGES:
            raise ValueError(f"storage {self.storage!r} is not one of {', '.join(STORAGES)}")
        try:
            self._writer = Writer(self.path, version=BAG_VERSION,
                                  storage_plugin=STORAGES[self.storage])
            self._writer.open()
        except (WriterError, OSError) as error:
            raise ValueError(f"bag {self.path}: {error}") from error
        self._connections: dict[str, Connection] = {}
        self._open = True

    def knows(self, msgtype: str) -> bool:
        """Return whether the typestore can describe ``msgtype`` (needed for the metadata)."""
        return msgtype in self.typestore.fielddefs

    def add_topic(self, topic: str, msgtype: str, offered: Sequence[Qos]) -> None:
        """Register ``topic`` of ``msgtype`` with the publishers' offered QoS."""
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(offered))
        self.counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Write one serialized message received at ``stamp_ns`` (ns since the epoch)."""
        if self._open:
            self._writer.write(self._connections[topic], stamp_ns, data)
            self.counts[topic] += 1

    def close(self) -> None:
        """Write the metadata and close the bag (idempotent)."""
        if self._open:
            self._open = False
            self._writer.close()


class RecorderNode(Node):
    """Subscribes raw to the chosen (or all) topics as they appear and writes them to a sink."""

    def __init__(self, sink: BagSink, topics: Sequence[str] = (), **kwargs: Any) -> None:
        """Record ``topics`` (empty: every topic) into ``sink``."""
        super().__init__("bag_recorder", **kwargs)
        self.sink = sink
        self.wanted = {self._absolute(t) for t in topics}
        self._subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self.cutoff_ns: int | None = None  # after a stop: write only what arrived before it
        self.discover()
        self.create_timer(DISCOVERY_PERIOD_S, self.discover)

    def _absolute(self, topic: str) -> str:
        return topic if topic.startswith("/") else f"/{topic}"

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and no subscription yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped:
                continue
            if self.wanted and topic not in self.wanted:
                continue
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            if offered:
                self._subscribe(topic, types[0], offered)

    def _subscribe(self, topic: str, msgtype: str, offered: list[QoSProfile]) -> None:
        if not self.sink.knows(msgtype):
            self._skipped.add(topic)
            self.get_logger().warning(f"record: skipping {topic}: type {msgtype} unknown to "
                                      "the Jazzy typestore")
            return
        self.sink.add_topic(topic, msgtype, [to_bag_qos(p) for p in offered])
        self._subs[topic] = self.create_subscription(
            message_class(msgtype), topic, functools.partial(self._on_message, topic),
            subscriber_qos(offered), raw=True)
        self.get_logger().info(f"record: subscribed to {topic} [{msgtype}]")

    def _on_message(self, topic: str, data: bytes, info: Mapping[str, int]) -> None:
        """Write a message stamped with its time of arrival (the middleware's, ns)."""
        received = int(info.get("received_timestamp") or time.time_ns())
        if self.cutoff_ns is None or received <= self.cutoff_ns:
            self.sink.write(topic, received, data)

    def stop_at(self, cutoff_ns: int) -> None:
        """From now on write only messages that arrived before ``cutoff_ns`` (system time)."""
        self.cutoff_ns = cutoff_ns


class _Stop:
    """Set by SIGINT/SIGTERM; the spin loop checks it between callbacks."""

    def __init__(self) -> None:
        self.requested = False
        self.at_ns = 0  # system time of the request, ns

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        del signum, frame
        self.requested = True
        self.at_ns = time.time_ns()


def drain_received(executor: rclpy.executors.Executor, sink: BagSink, *,
                   quiet: float = DRAIN_QUIET_S, longest: float = DRAIN_MAX_S) -> None:
    """After a stop, write what had already arrived: until nothing is written for ``quiet`` s.

    A recorder that fell behind a fast loop still has messages in its DDS reader's queue that
    crossed the network before the stop (a pulled cable, Ctrl-C after a fault); stopping at
    once lost them. The node writes only messages that arrived before the stop
    (:meth:`RecorderNode.stop_at`), so a stop during a live run ends once the backlog is
    written; ``longest`` s bound it anyway.
    """
    start = time.monotonic()
    before = count = sum(sink.counts.values())
    changed = start
    while time.monotonic() - changed < quiet and time.monotonic() - start < longest:
        executor.spin_once(timeout_sec=0.02)
        now = sum(sink.counts.values())
        if now != count:
            count, changed = now, time.monotonic()
    if count > before:
        print(f"record: stopping: wrote {count - before} messages that had already arrived",
              flush=True)


def record(out: Path, topics: Sequence[str] = (), *, storage: str = "mcap",
           duration: float | None = None) -> dict[str, int]:
    """Record until SIGINT/SIGTERM (or ``duration`` s); return the message count per topic.

    Raises:
        ValueError: the bag cannot be created or the storage is unknown.
    """
    stop = _Stop()
    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    sink = BagSink(out, storage)
    context = Context()
    rclpy.init(context=context, args=[], signal_handler_options=SignalHandlerOptions.NO)
    end = None if duration is None else time.monotonic() + duration
    try:
        node = RecorderNode(sink, topics, context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        print(f"record: recording to {out} ({storage})", flush=True)
        next_report = time.monotonic() + PROGRESS_EVERY_S
        while not stop.requested and (end is None or time.monotonic() < end):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > next_report:  # long recordings show progress
                print(f"record: {sum(sink.counts.values())} messages so far", flush=True)
                next_report += PROGRESS_EVERY_S
        if stop.requested:
            node.stop_at(stop.at_ns)
            drain_received(executor, sink)
    finally:
        sink.close()  # first: whatever was received is in the bag even if shutdown fails
        try_shutdown(context=context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return dict(sink.counts)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``cnc record``; prints the count per topic at the end."""
    parser = argparse.ArgumentParser(prog="cnc record", description=__doc__.split("\n")[0])
    add_record_arguments(parser)
    return run(parser.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    """Record as ``args`` says; return the exit code."""
    counts = record(args.out, args.topics, storage=args.storage, duration=args.duration)
    total = sum(counts.values())
    detail = ", ".join(f"{t}: {n}" for t, n in sorted(counts.items())) or "no topics"
    print(f"record: closed {args.out}: {total} messages ({detail})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
