"""Entry point of the ``cnc`` console script."""

from __future__ import annotations

import os
import sys

from cnc_tools.cli.parser import build_parser
from cnc_tools.launching.workspace import local_dds_environment

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the sub-command; return its exit code."""
    os.environ.update(local_dds_environment(os.environ))  # before any participant exists
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ValueError as error:  # scenario, program, gain and HAL errors: one line, no traceback
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
