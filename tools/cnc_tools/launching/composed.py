"""Several nodes in one process on one executor.

``python -m cnc_tools.launching.composed GRAPH`` runs them.

GRAPH is a JSON list of ``{"factory": "module:Class", "args": [--ros-args ...]}``; each node gets
its own command-line arguments (name remap, params files), as in its own process.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cnc_common.ros_interface import run_nodes

if TYPE_CHECKING:
    from collections.abc import Callable

__all__ = ["main"]


def _factory(entry: dict[str, Any]) -> Callable[[], Any]:
    module_name, class_name = str(entry["factory"]).split(":")
    cls = getattr(importlib.import_module(module_name), class_name)
    args = list(entry["args"])
    return lambda: cls(cli_args=args, use_global_arguments=False)


def main(argv: list[str] | None = None) -> int:
    """Build every node of the graph file and spin them together; return the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m cnc_tools.launching.composed GRAPH.json", file=sys.stderr)
        return 2
    entries = json.loads(Path(argv[0]).read_text())
    return run_nodes([_factory(e) for e in entries], args=[])


if __name__ == "__main__":
    sys.exit(main())
