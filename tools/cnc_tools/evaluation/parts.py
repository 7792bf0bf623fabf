"""The control laws judged on real parts: G-code programs through the look-ahead planner.

``cnc evaluate`` runs, next to the thesis's matrix (:mod:`cnc_tools.evaluation.evaluate`,
unchanged), every law on the G-code parts of ``config/parts``:

* ``test_part``: the thesis's test part (45 deg line, R10 circle) written in G-code;
* ``corner_arcs``: a profile with tangent R4 corner arcs and sharp blended corners;
* ``pocket``: two offset passes of a slot outline as ~400 CAM-style short G1 chords;
* ``freeform``: a closed free-form curve of 1200 short segments, G64 P0.002;

each blended and planned by :func:`cnc_interpolator.part_program.plan_part` with the default
machine limits, under conditions (a) (linear Table A.2 plant, exact model) and (c) (physical
drive, friction, 1 µm encoder, +-10 V). Figures per part and law: cycle time (s), max and RMS
contour error against the commanded path (µm), and the blend's own deviation from the
programmed path (µm). The per-sample contour error and G-code line are kept for the plots.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cnc_axis_control.closed_loop import simulate
from cnc_axis_control.registry import build_law
from cnc_interpolator.contour import contour_error
from cnc_interpolator.gcode import load_gcode
from cnc_interpolator.part_program import PlannedPart, plan_part
from cnc_tools.evaluation.evaluate import (
    CONDITIONS,
    PREVIEW,
    TS,
    VARIANT_ROWS,
    Condition,
    machine_for,
    row_labels,
)
from cnc_tools.launching.workspace import ROOT

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping, Sequence

    from cnc_axis_control.laws.base import LawContext

__all__ = ["PART_CONDITIONS", "PART_FILES", "PartResult", "evaluate_parts", "run_part"]

PART_FILES = tuple(ROOT / "config" / "parts" / f"{name}.ngc"
                   for name in ("test_part", "corner_arcs", "pocket", "freeform"))
PART_CONDITIONS = tuple(c for c in CONDITIONS if c.name in ("a", "c"))


@dataclass(frozen=True)
class PartResult:
    """Figures of one law on one part under one condition (µm, s)."""

    law: str
    part: str
    condition: str
    cycle_time_s: float
    max_um: float
    rms_um: float
    blend_deviation_um: float
    time_s: np.ndarray
    contour_um: np.ndarray
    line: np.ndarray

    def row(self) -> dict[str, Any]:
        """The scalar figures, for tables and JSON."""
        return {k: v for k, v in dataclasses.asdict(self).items()
                if not isinstance(v, np.ndarray)}


def run_part(law: str, name: str, part: PlannedPart, condition: Condition,
             contexts: Mapping[str, LawContext]) -> PartResult:
    """Simulate one law on one planned part and compute its figures."""
    laws = {a: build_law(VARIANT_ROWS.get(law, law), c) for a, c in contexts.items()}
    run = simulate(laws, machine_for(condition),
                   np.stack([part.position, part.velocity, part.acceleration]), preview=PREVIEW)
    error_um = contour_error(part.commanded.segments, run.measured) * 1e3
    moving = np.flatnonzero(part.line > 0)
    cycle = float((moving[-1] + 1) * TS) if moving.size else 0.0
    return PartResult(law, name, condition.name, cycle, float(error_um.max()),
                      float(np.sqrt(np.mean(error_um**2))), part.blend_deviation_mm * 1e3,
                      np.arange(part.n_samples) * TS, error_um, part.line.copy())


def evaluate_parts(contexts: Mapping[str, Mapping[str, LawContext]], default: Mapping[
        str, LawContext], *, laws: tuple[str, ...] | None = None,
        files: Sequence[Path] = PART_FILES,
        progress: Callable[[int, int], None] | None = None) -> list[PartResult]:
    """Run every law (rows of :func:`row_labels`) on every part under (a) and (c).

    Args:
        contexts: Law contexts of the variant rows, by row label.
        default: Law contexts of every other row.
        laws: Laws to run (default every registered law).
        files: The G-code parts.
        progress: Called with (done, total) after each run.
    """
    parts = {Path(f).stem: plan_part(load_gcode(f), ts=TS) for f in files}
    todo = [(c, name, label) for c in PART_CONDITIONS for name in parts
            for label in row_labels(laws)]
    results = []
    for i, (condition, name, label) in enumerate(todo):
        results.append(run_part(label, name, parts[name], condition,
                                contexts.get(label, default)))
        if progress is not None:
            progress(i + 1, len(todo))
    return results
