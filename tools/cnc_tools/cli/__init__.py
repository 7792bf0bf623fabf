"""The ``cnc`` command line: argparse only, each sub-command a thin call of a typed function."""
