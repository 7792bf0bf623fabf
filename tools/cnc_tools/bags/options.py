"""The command-line options of ``record``, ``report`` and ``play`` (argparse only).

Kept apart from the bag modules, which import rclpy and rosbags, so the ``cnc`` command builds
its help without loading them; each bag module's own ``main`` uses the same definitions.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import argparse

__all__ = ["STORAGE_NAMES", "add_play_arguments", "add_record_arguments",
           "add_report_arguments"]

STORAGE_NAMES = ("mcap", "sqlite3")  # rosbag2 storage plugins the recorder writes


def add_record_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``record`` options to ``parser``."""
    parser.add_argument("--out", type=Path, required=True, help="bag directory (must not exist)")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                        help="topics to record (default: every topic)")
    parser.add_argument("--storage", choices=STORAGE_NAMES, default="mcap",
                        help="bag storage format (default mcap; sqlite3 for older ros2 bag)")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")


def add_report_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``report`` options to ``parser``."""
    parser.add_argument("bag", type=Path, help="rosbag2 directory")
    parser.add_argument("--out", type=Path, help="report folder (default <bag>-report)")
    parser.add_argument("--settle-time", type=float, default=0.2, metavar="S",
                        help="s into a cruise phase before samples count as steady")
    parser.add_argument("--approach-deg", type=float, metavar="DEG",
                        help="travel after each arc's start left out of its circular figures, "
                             "deg (default: cnc_tools.bags.ballbar.APPROACH_DEG, 10)")


def add_play_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``play`` options to ``parser``."""
    parser.add_argument("bag", type=Path, help="bag directory (with metadata.yaml)")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    repeat = parser.add_mutually_exclusive_group()
    repeat.add_argument("--loop", action="store_true", help="repeat until stopped")
    repeat.add_argument("--loops", type=int, metavar="N", help="play the bag N times")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                        help="skip the first S seconds of the bag")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                        help="topics to play (default: every topic)")
    parser.add_argument("--remap", action="append", default=[], metavar="FROM:=TO",
                        help="publish bag topic FROM on TO (repeatable)")
    parser.add_argument("--clock", action="store_true",
                        help="publish /clock with the bag time (a recorded /clock is skipped)")
    parser.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="before playing, wait until every topic has N subscribers")
    parser.add_argument("--wait-timeout", type=float, default=10.0, metavar="S",
                        help="bound of that wait, s (default 10)")
