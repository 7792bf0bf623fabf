"""Run a recorded contour again: the recorded reference stream into a fresh lockstep graph.

``cnc rerun BAG [--controller LAW]`` reassembles the reference samples of the recorded run
(/cnc/reference, with the geometry from /cnc/program), streams them unchanged through the
interpolator (``reference_file``) into a new graph under the same or another law, records that
run and reports it. With the same law and machine settings the new joint_states equal the
recorded ones bit for bit, since lockstep runs are deterministic.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from cnc_interpolator.program_format import program_to_dict
from cnc_interpolator.program_io import parse_run
from cnc_tools.bags.read import BagError, read_reference
from cnc_tools.jobs.job import run_scenario
from cnc_tools.launching.scenario import scenario_from_dict

if TYPE_CHECKING:
    from collections.abc import Mapping
    from pathlib import Path

__all__ = ["rerun"]


def rerun(bag: Path, out: Path, *, controller: str = "p", machine: Mapping[str, Any] | None = None,
          execution: str | None = None) -> tuple[int, Path]:
    """Re-run the contour recorded in ``bag`` into ``out``; return (exit code, run folder).

    Raises:
        BagError: the bag holds no complete reference stream or no program geometry.
    """
    recorded = read_reference(bag)
    program, _, axes, _ = parse_run(recorded.program_text)
    if program is None:
        raise BagError(f"bag {bag}: the recorded run has no program geometry to re-run against")
    out.mkdir(parents=True, exist_ok=True)
    reference = out / "recorded_reference.npz"
    columns = [recorded.names.index(a) for a in axes]
    np.savez(reference, position=recorded.position[:, columns],
             velocity=recorded.velocity[:, columns],
             acceleration=recorded.acceleration[:, columns])
    scenario = scenario_from_dict({"name": f"rerun-{controller}", "reference": str(reference),
                                   "program": program_to_dict(program), "controller": controller,
                                   "machine": dict(machine or {}), "record": True})
    return run_scenario(scenario, out=out, execution=execution)
