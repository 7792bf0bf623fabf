"""Reading programs from files and describing a running program as JSON, free of ROS.

A program file is YAML or JSON holding the dictionary read by
:func:`cnc_interpolator.program_format.program_from_dict` (see that module for the format).

The ``/cnc/program`` message carries ``{"program": <dict>, "ts": <s>, "axes": [...],
"n_samples": N}``: N is the number of samples the run lasts (the program plus its final hold),
so every node knows where the run ends.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cnc_interpolator.errors import PathError
from cnc_interpolator.geometry import Program
from cnc_interpolator.program_format import (
    program_from_dict,
    program_to_dict,
    validate_program,
)

__all__ = ["describe_run", "load_program", "load_reference", "parse_run"]


def load_program(path: str | Path) -> Program:
    """Read and validate the program in ``path`` (YAML or JSON).

    Raises:
        PathError: the file is missing, malformed or holds an invalid program.
    """
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise PathError(f"program file {path}: {error}") from error
    if not isinstance(data, Mapping):
        raise PathError(f"program file {path}: expected a mapping, got {type(data).__name__}")
    program = program_from_dict(data)
    validate_program(program)
    return program


def load_reference(path: str | Path, *, axes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a raw reference: an .npz with ``position``, ``velocity``, ``acceleration`` (N, axes).

    Units mm, mm/s, mm/s^2 at the sample time of the run. Experiments (gain matching, friction
    measurements) stream such references instead of a path program.

    Raises:
        PathError: the file is missing, malformed, of the wrong shape or holds NaN.
    """
    try:
        with np.load(path) as data:
            arrays = tuple(np.array(data[k], dtype=float)
                           for k in ("position", "velocity", "acceleration"))
    except (OSError, KeyError, ValueError) as error:
        raise PathError(f"reference file {path}: {error}") from error
    for name, array in zip(("position", "velocity", "acceleration"), arrays, strict=True):
        if array.ndim != 2 or array.shape[1] != axes or array.shape[0] < 1:
            raise PathError(f"reference file {path}: {name} has shape {array.shape}, "
                            f"expected (N >= 1, {axes})")
        if not np.isfinite(array).all():
            raise PathError(f"reference file {path}: {name} holds NaN or inf")
    if len({a.shape for a in arrays}) != 1:
        raise PathError(f"reference file {path}: arrays differ in shape")
    return arrays[0], arrays[1], arrays[2]


def describe_run(program: Program | None, *, ts: float, axes: list[str], n_samples: int) -> str:
    """Return the JSON text of the ``/cnc/program`` message (program None: a raw reference)."""
    path = None if program is None else program_to_dict(program)
    return json.dumps({"program": path, "ts": ts, "axes": axes, "n_samples": n_samples})


def parse_run(text: str) -> tuple[Program | None, float, list[str], int]:
    """Return (program, ts, axes, n_samples) of a ``/cnc/program`` message.

    The program is None for runs of a raw reference (experiments), which have no geometry.

    Raises:
        PathError: the text is not a valid run description.
    """
    try:
        data: Any = json.loads(text)
        program = None if data["program"] is None else program_from_dict(data["program"])
        return program, float(data["ts"]), [str(a) for a in data["axes"]], int(data["n_samples"])
    except (ValueError, KeyError, TypeError) as error:
        raise PathError(f"malformed run description: {error!r}") from error
