"""Play a rosbag2 (any version ``rosbags`` reads) back into the graph, without ros2 CLI.

``cnc play BAG [--rate R] [--loop | --loops N] [--start-offset S] [--topics T ...]
[--remap FROM:=TO ...] [--clock] [--wait-for-subscribers N]`` publishes the recorded CDR bytes
as they are (raw publishers of the recorded types), with the bag's receive-time spacing divided
by ``--rate``, relative to the first played message of each pass. The publishers take the
bag's offered QoS (reliable if any recorded publisher was, transient-local likewise) with a deep
history. ``--clock`` publishes ``rosgraph_msgs/Clock`` with the bag time of each played message
and drops a recorded /clock (the plant of this stack publishes /clock itself). Before playing,
the player waits (bounded) until every publisher has N matched subscribers, and at the end
until the reliable ones are acknowledged, so nothing is lost at start or end. Ctrl-C or SIGTERM
stops between messages. Bag problems and unknown topics are one-line :class:`BagError`.
"""

from __future__ import annotations

import argparse
import functools
import signal
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import try_shutdown
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from cnc_tools.bags.options import add_play_arguments
from cnc_tools.bags.read import BagError, one_line
from cnc_tools.bags.record import message_class

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Sequence
    from pathlib import Path
    from types import FrameType

__all__ = ["PlayOptions", "PlayerNode", "main", "play", "publisher_qos", "run"]

CLOCK_TOPIC = "/clock"
PUBLISHER_DEPTH = 10000  # messages a publisher keeps for slow readers (the stack's stream depth)
SLEEP_SLICE_S = 0.05  # longest sleep between two checks of the stop flag, s
PROGRESS_PERIOD_S = 1.0  # progress line period, s
ACK_TIMEOUT_S = 5.0  # bound of the wait for the last reliable messages to be acknowledged, s
_NS_PER_S = 1_000_000_000
_RELIABLE = int(ReliabilityPolicy.RELIABLE)
_TRANSIENT_LOCAL = int(DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class PlayOptions:
    """What to play and how.

    Attributes:
        rate: Playback speed factor (2.0 plays twice as fast), > 0.
        loops: Passes over the bag; 0 repeats until stopped.
        start_offset_s: Skip the messages earlier than the bag start + this, s.
        topics: Topics to play (empty: every topic of the bag).
        remap: Bag topic -> published topic.
        clock: Publish /clock with the bag time of each played message.
        wait_for_subscribers: Matched subscribers every publisher waits for before playing.
        wait_timeout_s: Bound of that wait, s (then the player plays anyway, with a warning).
    """

    rate: float = 1.0
    loops: int = 1
    start_offset_s: float = 0.0
    topics: tuple[str, ...] = ()
    remap: dict[str, str] = field(default_factory=dict)
    clock: bool = False
    wait_for_subscribers: int = 0
    wait_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        """Check the numbers.

        Raises:
            ValueError: rate <= 0, loops < 0, start offset < 0 or subscribers < 0.
        """
        if not self.rate > 0.0:
            raise ValueError(f"--rate {self.rate} must be > 0")
        if self.loops < 0 or self.wait_for_subscribers < 0:
            raise ValueError("--loops and --wait-for-subscribers must be >= 0")
        if self.start_offset_s < 0.0:
            raise ValueError(f"--start-offset {self.start_offset_s} must be >= 0 s")


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else f"/{topic}"


def parse_remap(rules: Sequence[str]) -> dict[str, str]:
    """Return ``{FROM: TO}`` of ``FROM:=TO`` rules (topics made absolute).

    Raises:
        ValueError: a rule is not of the form FROM:=TO.
    """
    remap = {}
    for rule in rules:
        source, sep, target = rule.partition(":=")
        if not sep or not source or not target:
            raise ValueError(f"--remap {rule!r} is not of the form FROM:=TO")
        remap[_absolute(source)] = _absolute(target)
    return remap


def publisher_qos(offered: Sequence[Any]) -> QoSProfile:
    """Return the publisher QoS of a topic recorded with the ``offered`` (rosbags) profiles.

    A reliable, transient-local writer matches every reader, so either is taken if any recorded
    publisher offered it; reliable without recorded profiles. The history is deep.
    """
    reliable = not offered or any(int(q.reliability.value) == _RELIABLE for q in offered)
    latched = any(int(q.durability.value) == _TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=PUBLISHER_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class Track:
    """One topic to play.

    Attributes:
        topic: Topic in the bag.
        target: Topic to publish on (after remapping).
        msgtype: ``pkg/msg/Name``.
        qos: Publisher QoS.
        connections: The bag's connections of the topic.
    """

    topic: str
    target: str
    msgtype: str
    qos: QoSProfile
    connections: tuple[Any, ...]


def _bag_topics(reader: Any) -> dict[str, list[Any]]:
    topics: dict[str, list[Any]] = {}
    for conn in reader.connections:
        topics.setdefault(conn.topic, []).append(conn)
    return topics


def _check_names(path: Path, have: dict[str, list[Any]], options: PlayOptions) -> None:
    listing = ", ".join(sorted(have)) or "none"
    for topic in (*options.topics, *options.remap):
        if _absolute(topic) not in have:
            raise BagError(f"bag {path}: topic {_absolute(topic)} not found (topics: {listing})")


def _wanted(have: dict[str, list[Any]], options: PlayOptions) -> list[str]:
    chosen = [_absolute(t) for t in options.topics] or sorted(have)
    return [t for t in dict.fromkeys(chosen) if not (options.clock and t == CLOCK_TOPIC)]


def select_tracks(reader: Any, path: Path, options: PlayOptions) -> list[Track]:
    """Return the tracks to play (types checked; unknown types skipped unless selected).

    Raises:
        BagError: a selected or remapped topic is not in the bag, a selected topic's type is not
            installed, or nothing is left to play.
    """
    have = _bag_topics(reader)
    _check_names(path, have, options)
    tracks = []
    for topic in _wanted(have, options):
        conns = have[topic]
        msgtype = conns[0].msgtype
        try:
            message_class(msgtype)
        except ValueError as error:
            if options.topics:
                raise BagError(f"bag {path}: topic {topic}: {error}") from error
            print(f"play: skipping {topic}: {error}", flush=True)
            continue
        offered = [q for c in conns for q in getattr(c.ext, "offered_qos_profiles", [])]
        tracks.append(Track(topic, options.remap.get(topic, topic), msgtype,
                            publisher_qos(offered), tuple(conns)))
    if not tracks:
        raise BagError(f"bag {path}: nothing to play (topics: {', '.join(sorted(have))})")
    return tracks


class PlayerNode(Node):
    """One raw publisher per track, plus /clock if asked."""

    def __init__(self, tracks: Sequence[Track], clock: bool, **kwargs: Any) -> None:
        """Create the publishers of ``tracks`` (and of /clock if ``clock``)."""
        super().__init__("bag_player", **kwargs)
        self.publishers_by_topic = {
            t.topic: self.create_publisher(message_class(t.msgtype), t.target, t.qos)
            for t in tracks}
        self.clock_publisher = self.create_publisher(
            Clock, CLOCK_TOPIC, QoSProfile(depth=PUBLISHER_DEPTH)) if clock else None

    def all_publishers(self) -> list[Any]:
        """Return every publisher of the player."""
        extra = [] if self.clock_publisher is None else [self.clock_publisher]
        return [*self.publishers_by_topic.values(), *extra]

    def unmatched(self, count: int) -> list[str]:
        """Return the topics whose publisher has fewer than ``count`` matched subscribers."""
        return [p.topic_name for p in self.all_publishers() if p.get_subscription_count() < count]

    def publish(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Publish /clock (if enabled) at ``stamp_ns`` (bag time, ns), then the raw message."""
        if self.clock_publisher is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, _NS_PER_S)
            self.clock_publisher.publish(msg)
        self.publishers_by_topic[topic].publish(data)

    def wait_for_acks(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` s per publisher until its messages are acknowledged."""
        timeout = Duration(nanoseconds=int(timeout_s * _NS_PER_S))
        return all(p.wait_for_all_acked(timeout) for p in self.all_publishers())


class _Stop:
    """Set by SIGINT/SIGTERM; the player checks it between messages and while sleeping."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        del signum, frame
        self.requested = True


def _sleep_until(deadline: float, stop: _Stop) -> None:
    """Sleep until ``deadline`` (time.monotonic(), s) unless a stop is requested."""
    while not stop.requested:
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return
        time.sleep(min(remaining, SLEEP_SLICE_S))


def _wait_for_subscribers(node: PlayerNode, options: PlayOptions, stop: _Stop) -> None:
    if options.wait_for_subscribers <= 0:
        return
    print(f"play: waiting for {options.wait_for_subscribers} subscriber(s) per topic", flush=True)
    deadline = time.monotonic() + options.wait_timeout_s
    while node.unmatched(options.wait_for_subscribers) and not stop.requested:
        if time.monotonic() > deadline:
            missing = ", ".join(node.unmatched(options.wait_for_subscribers))
            print(f"play: warning: no subscribers on {missing} after "
                  f"{options.wait_timeout_s:g} s; playing anyway", flush=True)
            return
        time.sleep(0.01)


def _messages(reader: Any, path: Path, tracks: Sequence[Track],
              start_ns: int) -> Iterator[tuple[str, int, bytes]]:
    """Yield (bag topic, receive time ns, CDR bytes) from ``start_ns`` on, in time order.

    Raises:
        BagError: the bag cannot be read (truncated, corrupt).
    """
    conns = [c for t in tracks for c in t.connections]
    try:
        for conn, stamp_ns, raw in reader.messages(connections=conns, start=start_ns):
            yield conn.topic, int(stamp_ns), bytes(raw)
    except Exception as error:  # a damaged file fails in many ways
        raise BagError(f"bag {path}: unreadable ({one_line(error)})") from error


@dataclass
class _Progress:
    """Counts the played messages and prints a line every PROGRESS_PERIOD_S."""

    total: int
    played: int = 0
    _next: float = 0.0

    def tick(self, loop: int) -> None:
        """Count one message of pass ``loop``; print if due."""
        self.played += 1
        now = time.monotonic()
        if now >= self._next:
            self._next = now + PROGRESS_PERIOD_S
            print(f"play: pass {loop}: {self.played} messages played "
                  f"({self.total} per pass)", flush=True)


def _play_pass(node: PlayerNode, messages: Iterator[tuple[str, int, bytes]],
               rate: float, stop: _Stop, tick: Callable[[], None]) -> None:
    """Publish one pass with the bag spacing / ``rate``, relative to its first message."""
    wall0, bag0 = time.monotonic(), None
    for topic, stamp_ns, data in messages:
        if bag0 is None:
            bag0 = stamp_ns
        _sleep_until(wall0 + (stamp_ns - bag0) / _NS_PER_S / rate, stop)
        if stop.requested:
            return
        node.publish(topic, stamp_ns, data)
        tick()


def _open(path: Path) -> Any:
    if not path.is_dir():
        raise BagError(f"bag {path}: not a directory (a rosbag2 is a folder with metadata.yaml)")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as error:  # a foreign/corrupt file fails in many ways
        raise BagError(f"bag {path}: unreadable ({one_line(error)})") from error
    return reader


def _playback(reader: Any, path: Path, tracks: list[Track], options: PlayOptions,
              stop: _Stop) -> int:
    start_ns = int(reader.start_time) + round(options.start_offset_s * _NS_PER_S)
    per_pass = sum(c.msgcount for t in tracks for c in t.connections)
    context = Context()
    rclpy.init(context=context, args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = PlayerNode(tracks, options.clock, context=context)
        _wait_for_subscribers(node, options, stop)
        names = ", ".join(f"{t.topic}->{t.target}" if t.target != t.topic else t.topic
                          for t in tracks)
        print(f"play: playing {path} at rate {options.rate:g}: {names}", flush=True)
        progress = _Progress(per_pass)
        loop = 0
        while not stop.requested and (options.loops == 0 or loop < options.loops):
            loop += 1
            _play_pass(node, _messages(reader, path, tracks, start_ns), options.rate, stop,
                       functools.partial(progress.tick, loop))
        if not node.wait_for_acks(ACK_TIMEOUT_S):
            print("play: warning: some messages were not acknowledged", flush=True)
        node.destroy_node()
    finally:
        try_shutdown(context=context)
    return progress.played


def play(path: Path, options: PlayOptions) -> int:
    """Play the bag at ``path`` until done or SIGINT/SIGTERM; return the messages published.

    Raises:
        BagError: the bag is missing, corrupt or foreign, or a topic is unknown.
    """
    reader = _open(path)
    stop = _Stop()
    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        tracks = select_tracks(reader, path, options)
        return _playback(reader, path, tracks, options, stop)
    finally:
        reader.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def options_from(args: argparse.Namespace) -> PlayOptions:
    """Return the play options of parsed ``args``.

    Raises:
        ValueError: a number is out of range or a remap rule is malformed.
    """
    loops = 0 if args.loop else (1 if args.loops is None else args.loops)
    if args.loops is not None and args.loops < 1:
        raise ValueError(f"--loops {args.loops} must be >= 1 (use --loop to repeat forever)")
    return PlayOptions(rate=args.rate, loops=loops, start_offset_s=args.start_offset,
                       topics=tuple(args.topics), remap=parse_remap(args.remap),
                       clock=args.clock, wait_for_subscribers=args.wait_for_subscribers,
                       wait_timeout_s=args.wait_timeout)


def run(args: argparse.Namespace) -> int:
    """Play as ``args`` says; return the exit code."""
    played = play(args.bag, options_from(args))
    print(f"play: done, {played} messages published", flush=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``cnc play``; errors are one line on stderr and exit code 2."""
    parser = argparse.ArgumentParser(prog="cnc play", description=__doc__.split("\n")[0])
    add_play_arguments(parser)
    try:
        return run(parser.parse_args(argv))
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
