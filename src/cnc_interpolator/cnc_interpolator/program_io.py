"""Reading programs from files and describing a running program as JSON, free of ROS.

A program file is G-code (suffix .ngc, .nc, .gcode or .tap; see :mod:`cnc_interpolator.gcode`)
or YAML/JSON holding the dictionary read by
:func:`cnc_interpolator.program_format.program_from_dict` (see that module for the format).

The ``/cnc/program`` message carries ``{"program": <dict>, "ts": <s>, "axes": [...],
"n_samples": N}``: N is the number of samples the run lasts (the program plus its final hold),
so every node knows where the run ends. For a G-code part, ``program`` is the commanded path
(programmed moves with their blend arcs, so the contour error is measured against what was
commanded) and ``part`` adds ``{"source": <file>, "blend_deviation_mm": <largest distance of
the commanded from the programmed path>, "cycle_time_s": <s>, "line_marks": [[k, line], ...]}``
where each mark is the first sample ``k`` of G-code ``line``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from cnc_common import yaml_io
from cnc_interpolator.errors import PathError
from cnc_interpolator.gcode import GcodeError, is_gcode_path, iter_gcode_file
from cnc_interpolator.part_program import PlannedPart, plan_part
from cnc_interpolator.planner import DEFAULT_WINDOW
from cnc_interpolator.program_format import (
    program_from_dict,
    program_to_dict,
    validate_program,
)

if TYPE_CHECKING:
    from cnc_interpolator.geometry import Program
    from cnc_interpolator.limits import MachineLimits

__all__ = [
    "describe_run",
    "is_gcode_file",
    "load_part",
    "load_program",
    "load_reference",
    "parse_part",
    "parse_run",
    "part_info",
]


def load_program(path: str | Path) -> Program:
    """Read and validate the program in ``path`` (YAML or JSON).

    Raises:
        PathError: the file is missing, malformed or holds an invalid program, or is G-code
            (read that with :func:`load_part`).
    """
    if is_gcode_path(path):
        raise PathError(f"program file {path} is G-code: it is planned with load_part, not "
                        "read as a YAML/JSON program")
    try:
        data = yaml_io.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise PathError(f"program file {path}: {error}") from error
    if not isinstance(data, Mapping):
        raise PathError(f"program file {path}: expected a mapping, got {type(data).__name__}")
    program = program_from_dict(data)
    validate_program(program)
    return program


def is_gcode_file(path: str | Path) -> bool:
    """Return ``True`` if ``path`` names a G-code file (by its suffix)."""
    return is_gcode_path(path)


def load_part(path: str | Path, *, ts: float, limits: MachineLimits | None = None,
              ignore_axes: tuple[str, ...] = (), window: int = DEFAULT_WINDOW) -> PlannedPart:
    """Read, blend, plan and sample a G-code file.

    Raises:
        GcodeError: the file is missing or holds a malformed or unsupported word (the message
            names the line, the word and the reason).
        PathError: the program has no moves.
    """
    blocks = iter_gcode_file(path, ignore_axes=ignore_axes)
    try:
        return plan_part(blocks, ts=ts, limits=limits, window=window)
    except GcodeError:
        raise
    except ValueError as error:
        raise PathError(f"program file {path}: {error}") from error


def part_info(part: PlannedPart, *, source: str) -> dict[str, Any]:
    """Return the ``part`` entry of the run description (see the module docstring)."""
    changes = np.flatnonzero(np.diff(part.line, prepend=-1))
    moving = np.flatnonzero(part.line > 0)
    cycle = float((moving[-1] + 1) * part.ts) if moving.size else 0.0
    return {"source": source, "blend_deviation_mm": float(part.blend_deviation_mm),
            "cycle_time_s": cycle,
            "line_marks": [[int(k), int(part.line[k])] for k in changes]}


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


def describe_run(program: Program | None, *, ts: float, axes: list[str], n_samples: int,
                 part: Mapping[str, Any] | None = None) -> str:
    """Return the JSON text of the ``/cnc/program`` message (program None: a raw reference).

    ``part`` is the G-code entry of :func:`part_info`, if the program came from G-code.
    """
    path = None if program is None else program_to_dict(program)
    data: dict[str, Any] = {"program": path, "ts": ts, "axes": axes, "n_samples": n_samples}
    if part is not None:
        data["part"] = dict(part)
    return json.dumps(data)


def parse_part(text: str) -> dict[str, Any] | None:
    """Return the ``part`` entry of a ``/cnc/program`` message, None if not a G-code run.

    Raises:
        PathError: the text is not valid JSON or the entry is not a mapping.
    """
    try:
        part = json.loads(text).get("part")
    except (ValueError, AttributeError) as error:
        raise PathError(f"malformed run description: {error!r}") from error
    if part is not None and not isinstance(part, dict):
        raise PathError(f"malformed run description: part is {type(part).__name__}")
    return part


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
