"""A minimal ping-pong over ROS 2: the round-trip ceiling the closed loop is compared with.

One JointState of two joints goes out on /bench/ping, the pong node echoes it on /bench/pong,
and the next ping leaves when the echo arrives (one message in flight, RELIABLE), the same
pattern as one lockstep sample. ``python -m cnc_tools.benchmark.pingpong pong``
runs the echo process.
"""

from __future__ import annotations

import subprocess
import sys
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.utilities import ok, try_shutdown
from sensor_msgs.msg import JointState

from cnc_common.ros_interface import make_executor

__all__ = ["PingNode", "PongNode", "measure_round_trips"]

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class PongNode(Node):
    """Echoes every ping."""

    def __init__(self, *, context: Context | None = None) -> None:
        """Create the echo."""
        super().__init__("bench_pong", context=context)
        self._pub = self.create_publisher(JointState, "/bench/pong", QOS)
        self.create_subscription(JointState, "/bench/ping", self._pub.publish, QOS)


class PingNode(Node):
    """Sends ``count`` pings, one at a time, and times them."""

    def __init__(self, count: int, *, context: Context | None = None) -> None:
        """Prepare ``count`` round trips."""
        super().__init__("bench_ping", context=context)
        self.count = count
        self.sent = 0
        self.done: Future = Future()
        self.start = 0.0
        self._pub = self.create_publisher(JointState, "/bench/ping", QOS)
        self.create_subscription(JointState, "/bench/pong", self._on_pong, QOS)

    def connected(self) -> bool:
        """True once the echo node subscribes to the pings."""
        return self._pub.get_subscription_count() > 0

    def ping(self) -> None:
        """Send the next ping."""
        self.sent += 1
        self._pub.publish(JointState(name=["x", "y"], position=[float(self.sent), 0.0],
                                     velocity=[0.0, 0.0]))

    def _on_pong(self, msg: JointState) -> None:
        if int(msg.position[0]) != self.sent:
            return
        if self.sent == 1:
            self.start = time.perf_counter()  # the first trip includes discovery: not timed
        if self.sent > self.count:
            self.done.set_result(self.count / (time.perf_counter() - self.start))
            return
        self.ping()


def measure_round_trips(count: int, *, in_process: bool) -> float:
    """Return round trips per second, with the pong in this process or in another one."""
    context = Context()
    rclpy.init(context=context, args=[])
    pong_process = None
    try:
        executor = make_executor(context=context)
        ping = PingNode(count, context=context)
        executor.add_node(ping)
        if in_process:
            executor.add_node(PongNode(context=context))
        else:
            pong_process = subprocess.Popen(
                [sys.executable, "-m", "cnc_tools.benchmark.pingpong", "pong"])
        while not ping.connected():
            executor.spin_once(timeout_sec=0.05)
        ping.ping()
        last = time.monotonic()
        while not ping.done.done():
            executor.spin_once(timeout_sec=0.1)
            if ping.sent == 1 and time.monotonic() - last > 0.2:  # echo path not matched yet
                ping.sent, last = 0, time.monotonic()
                ping.ping()
        return float(ping.done.result())
    finally:
        if pong_process is not None:
            pong_process.terminate()
            pong_process.wait()
        try_shutdown(context=context)


def main() -> int:
    """Run the echo side until interrupted."""
    rclpy.init(args=[])
    executor = make_executor()
    executor.add_node(PongNode())
    try:
        while ok():  # SIGINT and SIGTERM shut the context down
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
